"""Rollout throughput: robot-steps/s for batches of 1 to 4096 in each scenario (fixed horizon, no early stop).

Usage: python benchmarks/bench_rollout.py [--quick] [--scenarios office hardware] [--steps 100] [--devices N]
[--barrier 0 4] (``--barrier``: the clearance barrier's rates γ to time, htjax.controller; default: the
scenario's rollout robot, what htjax rollout runs: office has the barrier, γ = 4, and α = 0.95, the others
neither)
``--devices N`` splits the CPU into N XLA host devices (``--xla_force_host_platform_device_count``, set
before JAX starts) and the robots are sharded over them, as on a multi-GPU host. Without it, one CPU
device runs the batch in one slice per core from a thread pool (measured 2026-12-17, office, 1,024 robots
x 100 steps: 8.9k robot-steps/s; 5.3k with HTJAX_THREADS=1; 7.6k with --devices 2; on 2026-12-18, after the
engine's layout changes, 32.5k; with the compact purge switch, 44.8k; in a later run, with exact implicit
derivatives of the purge's ray lengths, 50.1k, where the previous code gave 49.1k). Prints a table and
writes benchmarks/results/rollout.json. Compilation is timed apart (first call); the rate is
robots × steps / the best of repeated runs. Each step evaluates φ, ∇φ, Υ and J_Υ Θ (SPEC §7).
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

if "--devices" in sys.argv[:-1]:  # before JAX starts: XLA reads the host device count once
    _n = sys.argv[sys.argv.index("--devices") + 1]
    os.environ["XLA_FLAGS"] = (f"{os.environ.get('XLA_FLAGS', '')} "
                               f"--xla_force_host_platform_device_count={_n}").strip()

import jax  # noqa: E402
import numpy as np  # noqa: E402

import htjax  # noqa: E402
from htjax.cli_rollout import random_free_poses  # noqa: E402
from htjax.controller import make_robot  # noqa: E402
from htjax.rollouts import rollout  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="hardware only, batches 1 and 64, 20 steps")
    ap.add_argument("--scenarios", nargs="*", default=["hardware", "cluttered", "office"])
    ap.add_argument("--batches", nargs="*", type=int, default=[1, 16, 256, 1024, 4096])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--devices", type=int, default=None,
                    help="XLA host devices to shard the robots over on a CPU (default: what JAX finds)")
    ap.add_argument("--barrier", nargs="*", type=float, default=None,
                    help="barrier rates γ [1/s] to time, each on the scenario's rollout robot (default: that "
                         "robot's own, as htjax rollout; e.g. 0 4)")
    args = ap.parse_args()
    if args.quick:
        args.scenarios, args.batches, args.steps, args.repeat = ["hardware"], [1, 64], 20, 1
    dev = jax.devices()[0]
    print(f"device: {dev.platform} {dev.device_kind} x{len(jax.local_devices())}")
    rows = []
    print(f"{'scenario':10s} {'batch':>6s} {'barrier':>8s} {'compile+1st [s]':>16s} {'run [s]':>9s} "
          f"{'robot-steps/s':>14s}")
    for name in args.scenarios:
        sc = htjax.load_scenario(name)
        world = sc.rollout_world  # what htjax rollout runs (office: K = 30, office.yaml's rollout section)
        reg = next(iter(sc.regions.values()))
        goal = np.array([*reg.center, reg.theta])
        own = sc.rollout_robot_params
        rates = args.barrier if args.barrier is not None else [own.get("barrier_rate", 0.0)]
        for b, gamma in ((b, g) for b in args.batches for g in rates):
            poses = random_free_poses(sc.world, b, 0)
            robot = make_robot(**{**own, "barrier_rate": gamma})
            kw = dict(steps=args.steps, chunk=args.steps, stop_at_goal=False, record=False, compact=False,
                      robot=robot)
            t0 = time.perf_counter()
            rollout(world, goal, poses, **kw)
            first = time.perf_counter() - t0
            best = min(_timed(lambda w=world, g=goal, p=poses, k=kw: rollout(w, g, p, **k))
                       for _ in range(args.repeat))
            rate = b * args.steps / best
            rows.append(dict(scenario=name, batch=b, steps=args.steps, barrier_rate=gamma, K=float(world.K),
                             alignment=float(robot.alignment),
                             compile_and_first_s=first, run_s=best, robot_steps_per_s=rate,
                             device=f"{dev.platform}:{dev.device_kind}", devices=len(jax.local_devices())))
            print(f"{name:10s} {b:6d} {gamma:8g} {first:16.2f} {best:9.3f} {rate:14,.0f}")
    out = Path(__file__).parent / "results" / ("rollout_quick.json" if args.quick else "rollout.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=2) + "\n")
    print(f"results: {out}")
    return 0


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    raise SystemExit(main())
