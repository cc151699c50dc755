"""Throughput of φ and φ+∇φ over grids: built-in scenarios and random forests of 5–50 obstacles.

Prints a table and writes benchmarks/results/field.json. ``--quick`` runs a small grid (CI smoke run).
Throughput is measured through the public API (chunked batches; the ``jax.grad`` column is reverse mode point
by point, for comparison with the API's forward mode); compile time (``.lower().compile()`` of
one chunk-sized kernel) is timed apart; run times are the min of repeated runs.
"""

import argparse
import json
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import htjax
from htjax._config import cpu_workers
from htjax.api import CHUNK, _potential_batch, _value_and_gradient_batch, run_batched
from htjax.fields import navigation_function
from htjax.generate import random_forest
from htjax.world import World


def grid(world, n):
    ws = world.workspace()
    lo = np.asarray(ws.center) - np.asarray(ws.half)
    hi = np.asarray(ws.center) + np.asarray(ws.half)
    x, y = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    return jnp.asarray(np.stack(np.meshgrid(x, y), -1).reshape(-1, 2))


@eqx.filter_jit
def _reverse_gradient_batch(world, g, qs):
    """∇φ point by point by reverse mode (vmap of jax.grad): what htjax.gradient's forward mode replaces."""
    return jax.vmap(jax.grad(navigation_function, argnums=1), in_axes=(None, 0, None))(world, qs, g)


def best_of(fn, repeats):
    jax.block_until_ready(fn())
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def compile_time(kernel, world, g):
    """Seconds to lower and compile one chunk-sized kernel (what the first call of the API pays)."""
    chunk = jnp.zeros((CHUNK, 2)) + g
    t0 = time.perf_counter()
    kernel.lower(world, g, chunk).compile()
    return time.perf_counter() - t0


def _compiled(seconds: float) -> str:
    """A compile time for the table: 'cached' when XLA reused a program compiled for an earlier world."""
    return "cached" if seconds < 0.05 else f"{seconds:.2f}s"


def bench_world(label, world, goal, n, repeats):
    pts = grid(world, n)
    g = jnp.asarray(goal)
    # before any call; cached if an earlier world had these shapes
    c1 = compile_time(_potential_batch, world, g)
    c2 = compile_time(_value_and_gradient_batch, world, g)
    t1 = best_of(lambda: htjax.potential(world, g, pts), repeats)
    t2 = best_of(lambda: htjax.potential_and_gradient(world, g, pts), repeats)
    t3 = best_of(lambda: run_batched(_reverse_gradient_batch, world, g, pts), repeats)
    return {
        "world": label, "obstacles": world.n_obstacles, "depth": world.max_depth, "points": int(pts.shape[0]),
        "phi_points_per_s": pts.shape[0] / t1, "phi_grad_points_per_s": pts.shape[0] / t2,
        "grad_reverse_points_per_s": pts.shape[0] / t3,
        "compile_phi_s": c1,
        "compile_phi_grad_s": c2,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="small grid, few worlds (smoke run)")
    ap.add_argument("--out", default="benchmarks/results/field.json")
    args = ap.parse_args(argv)
    n, repeats = (40, 1) if args.quick else (200, 3)
    rows = []
    for name in ["office", "cluttered", "hardware"]:
        sc = htjax.load_scenario(name)
        rows.append(bench_world(name, sc.world, next(iter(sc.regions.values())).center, n, repeats))
        print(rows[-1])
    sizes = [5, 10] if args.quick else [5, 10, 20, 30, 50]
    for k in sizes:
        try:
            ws, obs = random_forest(7, k, 2, (8.0, 8.0) if k > 20 else (5.0, 5.0), gap=0.25)
        except ValueError:
            continue
        w = World.build(ws, obs)
        goal = w.workspace().center
        goal = next(q for q in np.random.default_rng(0).uniform(0.5, 4.5, (100, 2)) if w.is_free_np(q))
        rows.append(bench_world(f"random-{k}", w, goal, n, repeats))
        print(rows[-1])
    print(f"\ndevice: {jax.devices()[0].device_kind} x{jax.device_count()}, {cpu_workers()} threads, "
          f"grid {n}x{n}")
    print(f"{'world':12s} {'obst':>5s} {'depth':>5s} {'phi pts/s':>12s} {'phi+grad pts/s':>15s}"
          f" {'jax.grad':>11s} {'compile phi':>12s} {'compile +grad':>14s}")
    for r in rows:
        print(f"{r['world']:12s} {r['obstacles']:5d} {r['depth']:5d} {r['phi_points_per_s']:12,.0f}"
              f" {r['phi_grad_points_per_s']:15,.0f} {r['grad_reverse_points_per_s']:11,.0f}"
              f" {_compiled(r['compile_phi_s']):>12s} {_compiled(r['compile_phi_grad_s']):>14s}")
    print("cached: a world of the same capacity came before (the same programs: no recompilation)")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"device": str(jax.devices()[0]), "grid": n, "rows": rows}, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
