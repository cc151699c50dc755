"""Where do descents of φ_T end? A diagnostic for the engine's conditioning (issue #2).

For a scenario and optional overrides of the world's parameters (K, ρ₀ factor, λ, ξ), runs plain normalised
gradient descents (or the model-space flow) from n random free starts towards the first region and
writes a figure with every descent path and its end point, plus a JSON row with the reach rate and the
share of descents that end within 2 cm of the workspace boundary or of an obstacle (the thin layers where
descents stall). Prints a table when given several values of one parameter.

    python benchmarks/descent_atlas.py office --K 7 14 35
    python benchmarks/descent_atlas.py cluttered --region d4 --lam 3 10 30 --steps 3000
    python benchmarks/descent_atlas.py cluttered --rho0-factor 1.05 3 --out benchmarks/results/atlas.png
    python benchmarks/descent_atlas.py benchmarks/scenarios/one_wall.yaml --h 0.02 0.005 --steps 12000
    python benchmarks/descent_atlas.py benchmarks/scenarios/two_walls.yaml --recentre both --steps 3000

The step matters: a valley narrower than h is 2-cycled across, not followed (one_wall's goal "low": 47.5% at
h = 2 cm, 100% at 5 mm, the same 60 m of path); run a smaller h before reading a low rate as conditioning.
"""

import argparse
import json
import os
import time

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from htjax.cli_rollout import random_free_poses  # noqa: E402
from htjax.descent import descend  # noqa: E402
from htjax.plotting import draw_world  # noqa: E402
from htjax.rollouts import boundary_distance_exact, padded_boundaries  # noqa: E402
from htjax.scenario import load_scenario  # noqa: E402

RESULTS = os.path.join(os.path.dirname(__file__), "results")


def atlas(name: str, params: dict, n: int, steps: int, mode: str, seed: int, ax=None,
          region: str | None = None, h: float = 0.02) -> dict:
    sc = load_scenario(name)
    world = sc.build_world(**params)
    if region is not None and region not in sc.regions:
        raise SystemExit(f"--region {region!r}: {sc.name} has regions {sorted(sc.regions)}")
    region = region if region is not None else next(iter(sc.regions))
    goal = np.asarray(sc.regions[region].center)
    starts = random_free_poses(world, n, seed)[:, :2]
    pieces, q = [starts], jnp.asarray(starts)
    t0 = time.perf_counter()
    for _ in range(16):  # in 16 pieces, to draw the paths
        q = descend(world, jnp.asarray(goal), q, n_steps=max(steps // 16, 1), h=h, mode=mode)
        pieces.append(np.asarray(q))
    wall = time.perf_counter() - t0
    paths = np.stack(pieces, 1)
    end = paths[:, -1]
    travel = np.linalg.norm(np.diff(paths, axis=1), axis=2).sum(1)  # chords of the 16 pieces: ≤ the path
    reached = np.linalg.norm(end - goal, axis=1) < 0.02
    b = padded_boundaries(world)
    clear = np.asarray(jax.vmap(lambda p: boundary_distance_exact(b, p))(jnp.asarray(end)))
    stalled_near = (~reached) & (clear < 0.02)
    if ax is not None:
        draw_world(ax, world)
        for p in paths:
            ax.plot(p[:, 0], p[:, 1], lw=0.4)
        ax.plot(end[~reached, 0], end[~reached, 1], "k.", ms=3)
        ax.plot(*goal, "r*", ms=12)
        ax.set_aspect("equal")
        label = ", ".join(f"{k}={v}" for k, v in {**params, "h": h}.items())
        ax.set_title(f"{sc.name} {mode} ({label}): {reached.mean():.0%} reached", fontsize=9)
    return dict(scenario=sc.name, region=region, goal=goal.tolist(), mode=mode,
                params={k: v if isinstance(v, bool) else float(v) for k, v in params.items()},
                recentre=bool(world.recentre), K=float(world.K), rho0=float(world.rho0),
                n=n, steps=steps, h=h, seed=seed, reached=float(reached.mean()),
                max_travel=float(travel.max()), stalled_within_2cm_of_a_boundary=float(stalled_near.mean()),
                wall_s=wall)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--K", type=float, nargs="*", default=None, help="values of K (default: the world's)")
    ap.add_argument("--rho0-factor", type=float, nargs="*", default=None, help="values of rho0_factor")
    ap.add_argument("--lam", type=float, nargs="*", default=None, help="values of λ (star→sphere switches)")
    ap.add_argument("--xi", type=float, nargs="*", default=None, help="values of ξ (purge switch)")
    ap.add_argument("--delta", type=float, nargs="*", default=None, help="values of δ (sphere→point) [m]")
    ap.add_argument("--recentre", choices=["off", "on", "both"], default=None,
                    help="World.build(recentre=...) (default: the scenario's; both: one run each)")
    ap.add_argument("--mode", choices=["plain", "model"], default="plain")
    ap.add_argument("--h", type=float, nargs="*", default=None,
                    help="values of the step h [m] (default 0.02; the valleys along faces can be narrower)")
    ap.add_argument("--region", default=None, help="the goal region (default: the scenario's first)")
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(RESULTS, "descent_atlas.png"))
    ap.add_argument("--json", default=os.path.join(RESULTS, "descent_atlas.json"))
    args = ap.parse_args(argv)
    variants = [{}]
    if args.K:
        variants = [{**v, "K": k} for v in variants for k in args.K]
    for key in ("rho0_factor", "lam", "xi", "delta"):
        if getattr(args, key):
            variants = [{**v, key: x} for v in variants for x in getattr(args, key)]
    if args.recentre:
        flags = {"off": [False], "on": [True], "both": [False, True]}[args.recentre]
        variants = [{**v, "recentre": f} for v in variants for f in flags]
    variants = [(v, h) for v in variants for h in (args.h or [0.02])]
    fig, axes = plt.subplots(1, len(variants), figsize=(6.5 * len(variants), 4.5), squeeze=False)
    rows = [atlas(args.scenario, v, args.n, args.steps, args.mode, args.seed, ax, args.region, h)
            for (v, h), ax in zip(variants, axes[0], strict=True)]
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    with open(args.json, "w") as f:
        json.dump(rows, f, indent=1)
    print(f"{'scenario':10s} {'mode':6s} {'recentre':>8s} {'K':>6s} {'rho0':>6s} {'h':>6s} {'reached':>8s} "
          f"{'stalled <2cm':>13s} {'wall':>6s}  overrides")
    for r in rows:
        extra = ", ".join(f"{k}={v:g}" for k, v in r["params"].items() if k in ("lam", "xi", "delta"))
        print(f"{r['scenario']:10s} {r['mode']:6s} {str(r['recentre']):>8s} {r['K']:6.1f} {r['rho0']:6.2f} "
              f"{r['h']:6.3f} "
              f"{r['reached']:8.1%} {r['stalled_within_2cm_of_a_boundary']:13.1%} {r['wall_s']:5.0f}s"
              f"  {extra}")
    print(f"figure: {args.out}\njson: {args.json}")


if __name__ == "__main__":
    main()
