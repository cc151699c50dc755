"""Roots chosen by probe descents (htjax.rooting.probe_roots) in the 20 random forests of the descent tests.

A diagnostic for issue #2's conditioning, not a speed goal. For each forest (``random_forest(100 + s, 8, 2,
(4, 4), gap=0.3)``, s = 0..19, as ``tests/test_descent.py``) it chooses the roots by probe descents to random
goals (not the test's; with ``--known-goal`` to the test's goal, from other starts), then runs the test's
plain descents (its goal and 100 starts, ``--path`` metres of path per start: 800 steps of 2 cm by default)
with the default roots and with the probed ones, for each step ``--h``, and prints the reach rates and the
probe's time.

    python benchmarks/probe_roots.py                      # all 20 forests, h = 2 cm and 5 mm
    python benchmarks/probe_roots.py --forests 11 16 --h 0.02

Measured 2026-12-24: see the notes of tests/test_descent.py::test_plain_descent_in_random_forests.
"""

import argparse
import json
import os
import time

import jax
import numpy as np

from htjax.descent import free_starts, reach_rate
from htjax.generate import random_forest
from htjax.rooting import probe_roots
from htjax.world import World

RESULTS = os.path.join(os.path.dirname(__file__), "results")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--forests", type=int, nargs="+", default=list(range(20)), help="forest seeds s (0..19)")
    ap.add_argument("--h", type=float, nargs="+", default=[0.02, 0.005], help="step lengths [m]")
    ap.add_argument("--path", type=float, default=16.0, help="path length per descent [m] (steps = path / h)")
    ap.add_argument("--goals", type=int, default=6, help="probe goals per candidate root")
    ap.add_argument("--starts", type=int, default=40, help="probe starts per goal")
    ap.add_argument("--known-goal", action="store_true",
                    help="probe with the test's goal itself (its own random starts, not the test's)")
    ap.add_argument("--out", default=os.path.join(RESULTS, "probe_roots.json"))
    args = ap.parse_args(argv)
    if min(args.h) <= 0 or args.path <= 0:
        ap.error(f"--h and --path must be > 0, got --h {args.h} --path {args.path}")
    print(f"device: {jax.devices()[0].device_kind} x{jax.device_count()}")
    cols = "".join(f"{f'h={h:g}: default':>18} {'probed':>7}" for h in args.h)
    print(f"{'forest':>6} {'default roots':>16} {'probed roots':>16} {'probe [s]':>9}{cols}")
    rows = []
    for s in args.forests:
        ws, obs = random_forest(100 + s, 8, 2, (4.0, 4.0), gap=0.3)
        w0 = World.build(ws, obs)
        goal, starts = free_starts(w0, 1, s)[0], free_starts(w0, 100, s + 1)
        t0 = time.perf_counter()
        known = dict(goals=goal[None]) if args.known_goal else {}
        seed = 1000 + s if args.known_goal else 0  # known goal: probe starts apart from the test's
        probe = probe_roots(ws, obs, n_goals=args.goals, n_starts=args.starts, seed=seed, **known)
        dt = time.perf_counter() - t0
        w1 = World.build(ws, obs, roots=probe.roots)
        row = dict(forest=s, default_roots=probe.default, probed_roots=probe.roots, probe_s=dt,
                   rates=probe.rates, reach={})
        cells = ""
        for h in args.h:
            n = int(round(args.path / h))
            a, b = reach_rate(w0, goal, starts, n, h), reach_rate(w1, goal, starts, n, h)
            row["reach"][str(h)] = dict(steps=n, default=a, probed=b)
            cells += f"{a:>18.0%} {b:>7.0%}"
        rows.append(row)
        print(f"{s:>6} {str(probe.default):>16} {str(probe.roots):>16} {dt:>9.1f}{cells}", flush=True)
    means = ""
    for h in args.h:
        a = np.mean([r["reach"][str(h)]["default"] for r in rows])
        b = np.mean([r["reach"][str(h)]["probed"] for r in rows])
        means += f"{a:>18.2%} {b:>7.2%}"
    print(f"{'mean':>6} {'':>16} {'':>16} {'':>9}{means}")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"device": str(jax.devices()[0]), "rows": rows}, f, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
