"""Benchmark of the online mission (issue 8): planning time and the cold/warm wall time of ``htjax run``.

Part 1, per scenario (oracle perception, harmonic trees, seed 0): the mission's planning time — initial
synthesis plus every adaptation (world update, tree revision, re-costing, re-planning, path queries) — split
into its stages from the mission's update log, with execution time, distance and re-plans. The issue's goal:
planning ≤ 2 s in ``cluttered`` (the paper: 4.28 s for its method, 97.7 s for RRT*).

Part 2 (``--cold-warm``): ``htjax run SCENARIO`` as a fresh process, wall clock including compilation, first
with an empty persistent compilation cache (cold), then with the cache it filled (warm).

Prints tables and writes JSON (default ``benchmarks/results/mission.json``).

Usage::

    python benchmarks/bench_mission.py [--quick] [--scenarios ...] [--cold-warm [SCENARIO]] [--out FILE]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def bench(name: str) -> dict:
    from htjax.mission import MissionConfig, run_mission

    t0 = time.perf_counter()
    res = run_mission(name, config=MissionConfig(mode="oracle", method="ht"))
    wall = time.perf_counter() - t0
    m, ups = res.metrics, res.updates
    first = [c["seconds"] for c in res.plan_changes if c["reason"] == "initial synthesis"]
    initial = first[0] if first else float("nan")
    return dict(
        scenario=name,
        satisfied=bool(m["task_satisfied"]),
        planning_s=float(m["planning_s"]),
        initial_s=float(initial),
        revisions=len(ups),
        world_s=float(sum(u["world_s"] for u in ups)),
        trees_s=float(sum(u["trees_s"] for u in ups)),
        plan_s=float(sum(u["plan_s"] for u in ups)),
        replans=int(m["replans"]),
        execution_s=float(m["execution_s"]),
        distance_m=float(m["distance_m"]),
        collisions=int(m["collisions"]),
        wall_s=wall,
    )


def cold_warm(name: str) -> dict:
    """Wall time of ``htjax run NAME`` in a fresh process, with an empty and then a filled cache."""
    out = {"scenario": name}
    with tempfile.TemporaryDirectory() as tmp:
        env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
        env["HTJAX_CACHE_DIR"] = os.path.join(tmp, "cache")
        for kind in ("cold", "warm"):
            cmd = [sys.executable, "-m", "htjax", "run", name, "--json", os.path.join(tmp, f"{kind}.json"),
                   "--out", os.path.join(tmp, f"{kind}.png")]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
            out[f"{kind}_s"] = time.perf_counter() - t0
            if proc.returncode not in (0, 1):  # 1: the task was not satisfied (still a timing)
                raise RuntimeError(f"htjax run {name} failed ({proc.returncode}): {proc.stderr[-2000:]}")
        out["cache_mb"] = sum(
            os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(env["HTJAX_CACHE_DIR"]) for f in fs
        ) / 2**20
    return out


def _table(rows: list[dict], keys: list[str]) -> None:
    print(" ".join(f"{k:>12}" for k in keys))
    for r in rows:
        print(" ".join(f"{r[k]:>12.4g}" if isinstance(r[k], float) else f"{r[k]!s:>12}" for k in keys))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="hardware only")
    ap.add_argument("--scenarios", nargs="*", default=None, help="default: cluttered office hardware")
    ap.add_argument("--cold-warm", nargs="?", const="office", default=None, metavar="SCENARIO",
                    help="also time `htjax run SCENARIO` cold and warm (default office)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "mission.json"))
    args = ap.parse_args()
    names = args.scenarios or (["hardware"] if args.quick else ["cluttered", "office", "hardware"])
    import jax

    device = f"{jax.devices()[0]}; {os.cpu_count()} CPUs"
    print(f"device: {device}")
    rows = [bench(n) for n in names]
    _table(rows, ["scenario", "satisfied", "planning_s", "initial_s", "revisions", "world_s", "trees_s",
                  "plan_s", "replans", "execution_s", "distance_m", "wall_s"])
    result = dict(device=device, rows=rows)
    if args.cold_warm:
        cw = cold_warm(args.cold_warm)
        _table([cw], ["scenario", "cold_s", "warm_s", "cache_mb"])
        result["cold_warm"] = cw
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(result, fh, indent=2)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
