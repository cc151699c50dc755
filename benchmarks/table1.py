"""The paper's Table 1 (§5.2): HT against the OHPF, NF and non-holonomic RRT* baselines, side by side.

Usage: python benchmarks/table1.py [--quick] [--scenarios cluttered office] [--methods ht ohpf nf rrtstar]
       [--seeds 0 1 2] [--mode oracle] [--max-time S] [--no-straight-fallback] [--jobs N] [--json FILE]
       [--md FILE] [--fig PNG]

Every method runs the same online mission (:func:`htjax.run_mission`): it starts knowing only the workspace
boundary and the regions, discovers obstacles with the same lidar perception, and is tracked by the same
controller; only the navigator (``ht``: harmonic trees, ``ohpf``: straight to each region, ``rrtstar``: OMPL
RRT*) and the adaptation (``nf`` executes its initial plan) differ (:data:`htjax.mission.METHODS`). Seeds
jitter the start pose (and seed the lidar noise and RRT*). A mission that raises (e.g. no initial plan, OMPL
missing) is a row with ``task_satisfied = false`` and its ``failure`` text.

Columns, per run (the JSON rows) and as mean ± std over seeds (the Markdown table): ``planning_s`` (wall clock
of the initial synthesis and of every adaptation), ``execution_s`` (simulated), ``distance_m``,
``adaptation`` (whether the method revises its task plan online: a property of the method, with ``replans``
the number it made), ``oscillation`` (sign changes of ω above 0.2 rad/s per metre travelled),
``collisions`` (entries into the true inflated obstacles) and ``task_satisfied`` (the trace checked by the
LTL evaluator); the table adds ``region visits`` (the trace's length: a method that re-plans late may
execute more than one suffix turn, since each plan is followed for its prefix and one turn). The figure
overlays the final trajectories of all methods per scenario (paper Fig. 14a–e) and plots each world/plan
update's computation time against the number of known obstacles (Fig. 14f).

``--quick`` (one seed, ``cluttered``) writes ``benchmarks/results/table1_quick.{json,md,png}`` unless
``--json``/``--md``/``--fig`` say otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ALL_METHODS = ("ht", "ohpf", "nf", "rrtstar")
#: whether each method revises its task plan online (the paper's "Adaptation" column)
ADAPTS = {"ht": True, "ohpf": True, "nf": False, "rrtstar": True}
COLORS = {"ht": "tab:red", "ohpf": "tab:green", "nf": "tab:blue", "rrtstar": "tab:orange"}
ROW_KEYS = ("method", "scenario", "seed", "planning_s", "execution_s", "distance_m", "adaptation",
            "oscillation", "collisions", "task_satisfied", "finished", "replans", "min_clearance_m",
            "known_obstacles", "update_ms_median", "wall_s", "trace", "failure")
#: simulated time limits per mission [s]: HT needs ~105 s and RRT* ~235 s for cluttered's task (prefix and one
#: suffix turn); 300 s keeps `--quick` (2 processes) under 10 minutes on 2 busy cores
QUICK_MAX_TIME, FULL_MAX_TIME = 300.0, 600.0
STAT_KEYS = ("planning_s", "execution_s", "distance_m", "oscillation", "collisions")


def row_from_metrics(method: str, scenario: str, seed: int, metrics: dict | None, wall_s: float,
                     failure: str | None = None) -> dict:
    """One JSON row of the table from a mission's ``metrics`` (None: the mission raised ``failure``)."""
    if metrics is None:
        return dict(method=method, scenario=scenario, seed=seed, planning_s=None, execution_s=None,
                    distance_m=None, adaptation=ADAPTS.get(method, False), oscillation=None, collisions=None,
                    task_satisfied=False, finished=False, replans=None, min_clearance_m=None,
                    known_obstacles=None, update_ms_median=None, wall_s=wall_s, trace=[], failure=failure)
    row = {k: metrics.get(k) for k in ROW_KEYS if k in metrics}
    row.update(method=method, scenario=scenario, seed=seed, adaptation=ADAPTS.get(method, False),
               wall_s=wall_s, failure=metrics.get("failure") if failure is None else failure)
    return {k: row.get(k) for k in ROW_KEYS}


def _mean_std(vals) -> str:
    v = [x for x in vals if x is not None and math.isfinite(x)]
    if not v:
        return "–"
    if len(v) == 1:
        return f"{v[0]:.2f}"
    return f"{np.mean(v):.2f} ± {np.std(v):.2f}"


def summarise(rows: list[dict]) -> list[dict]:
    """Per (scenario, method): seeds, successes, mean ± std of the metrics over the runs that completed."""
    out = []
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        for m in dict.fromkeys(r["method"] for r in rows if r["scenario"] == sc):
            rs = [r for r in rows if r["scenario"] == sc and r["method"] == m]
            ran = [r for r in rs if r["distance_m"] is not None]
            s = dict(scenario=sc, method=m, runs=len(rs),
                     satisfied=sum(bool(r["task_satisfied"]) for r in rs),
                     adaptation="yes" if ADAPTS.get(m, False) else "no",
                     replans=_mean_std([r["replans"] for r in ran]))
            for k in STAT_KEYS:
                s[k] = _mean_std([r[k] for r in ran])
            s["visits"] = _mean_std([len(r.get("trace") or []) for r in ran])
            s["collisions_total"] = sum(r["collisions"] or 0 for r in ran)
            s["failures"] = sorted({str(r["failure"]) for r in rs if r["failure"]})
            out.append(s)
    return out


def markdown(summary: list[dict]) -> str:
    """The Markdown table (one line per scenario and method)."""
    head = ("| scenario | method | planning [s] | execution [s] | distance [m] | adaptation "
            "| oscillation [1/m] | re-plans | region visits | collisions | satisfied |")
    lines = [head, "|" + "---|" * 11]
    for s in summary:
        lines.append(f"| {s['scenario']} | {s['method']} | {s['planning_s']} | {s['execution_s']} "
                     f"| {s['distance_m']} | {s['adaptation']} | {s['oscillation']} | {s['replans']} "
                     f"| {s['visits']} | {s['collisions_total']} | {s['satisfied']}/{s['runs']} |")
    return "\n".join(lines)


def _join(vals) -> str:
    return "/".join(f"{v:.2f}" for v in vals)


def ht_versus(rows: list[dict]) -> list[str]:
    """Per scenario and baseline: HT's distance and oscillation against the baseline's, seed by seed (runs
    where both satisfied the task), and where HT does not win."""
    notes = []
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        ht = {r["seed"]: r for r in rows if r["scenario"] == sc and r["method"] == "ht"}
        for m in dict.fromkeys(r["method"] for r in rows if r["scenario"] == sc and r["method"] != "ht"):
            base = {r["seed"]: r for r in rows if r["scenario"] == sc and r["method"] == m}
            pairs = [(ht[s], base[s]) for s in sorted(set(ht) & set(base))
                     if ht[s]["task_satisfied"] and base[s]["task_satisfied"]]
            lost = [s for s in sorted(set(ht) & set(base))
                    if base[s]["task_satisfied"] and not ht[s]["task_satisfied"]]
            won = [s for s in sorted(set(ht) & set(base))
                   if ht[s]["task_satisfied"] and not base[s]["task_satisfied"]]
            text = f"{sc}, HT vs {m}:"
            if pairs:
                dd = [a["distance_m"] - b["distance_m"] for a, b in pairs]
                do = [a["oscillation"] - b["oscillation"] for a, b in pairs]
                text += (f" distance {_join(a['distance_m'] for a, _ in pairs)} vs "
                         f"{_join(b['distance_m'] for _, b in pairs)} m (mean Δ {np.mean(dd):+.2f} m),"
                         f" oscillation {_join(a['oscillation'] for a, _ in pairs)} vs "
                         f"{_join(b['oscillation'] for _, b in pairs)} /m (mean Δ {np.mean(do):+.2f})"
                         f" over seeds {[a['seed'] for a, _ in pairs]}")
                if np.mean(dd) > 0:
                    text += "; HT travels FARTHER"
                if np.mean(do) > 0:
                    text += "; HT oscillates MORE"
            else:
                text += " no seed where both satisfied the task"
            if lost:
                text += f"; HT failed where {m} succeeded (seeds {lost})"
            if won:
                text += f"; {m} failed where HT succeeded (seeds {won})"
            notes.append(text)
    return notes


def report(rows: list[dict], title: str) -> str:
    """The title, the Markdown table, the HT-vs-baseline notes and the failures."""
    summary = summarise(rows)
    text = f"{title}\n\n{markdown(summary)}\n\n" + "\n".join(f"- {n}" for n in ht_versus(rows))
    fails = [f"- {s['scenario']} {s['method']}: {'; '.join(s['failures'])}" for s in summary if s["failures"]]
    if fails:
        text += "\n\nFailures:\n" + "\n".join(fails)
    return text


def plot(path: Path, results: dict, scenarios: list[str], methods: list[str]) -> None:
    """Final trajectories per scenario (Fig. 14a–e) and update time vs known obstacles (Fig. 14f).

    ``results`` maps (scenario, method) to the first seed's :class:`Run` and (scenario, method, seed) to every
    run's."""
    from matplotlib.patches import Polygon

    import htjax
    from htjax.plotting import draw_world, plt

    n = len(scenarios)
    fig, axes = plt.subplots(1, n + 1, figsize=(6 * (n + 1), 6))
    for ax, name in zip(axes[:-1], scenarios, strict=True):
        sc = htjax.load_scenario(name)
        draw_world(ax, sc.world, sc.regions)
        known = set()
        for m in methods:
            res = results.get((name, m))
            if res is None:
                continue
            for o in res.known_obstacles:  # discovered by any method: outlined
                if o not in known:
                    known.add(o)
                    ax.add_patch(Polygon(o.boundary(120), closed=True, fc="none", ec="tab:blue", lw=0.8,
                                         alpha=0.6))
            xy = res.poses[:, :2]
            ok = res.metrics["task_satisfied"]
            ax.plot(xy[:, 0], xy[:, 1], color=COLORS.get(m, "k"), lw=1.3, ls="-" if ok else ":",
                    label=f"{m}: {res.metrics['distance_m']:.1f} m{'' if ok else ' (failed)'}")
        ax.plot(*sc.start[:2], "ks", ms=6)
        ax.set_title(f"{name}: final trajectories (first seed); outlined: discovered", fontsize=10)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.04), ncol=2, fontsize=7)
    ax = axes[-1]
    for m in methods:
        pts = []
        for key, res in results.items():
            if len(key) == 3 and key[1] == m:  # every seed
                pts += [(u["known"], (u["world_s"] + u["trees_s"] + u["plan_s"]) * 1e3) for u in res.updates]
                if res.plan_changes:
                    pts.append((0, res.plan_changes[0]["seconds"] * 1e3))
        if not pts:
            continue
        x, y = np.array(pts).T
        ax.scatter(x, y, s=8, color=COLORS.get(m, "k"), alpha=0.5)
        ks = np.unique(x)
        ax.plot(ks, [np.median(y[x == k]) for k in ks], color=COLORS.get(m, "k"), lw=1.5,
                label=f"{m} (median)")
    ax.set_yscale("log")
    ax.set_xlabel("known obstacles")
    ax.set_ylabel("update time: world + navigator + plan [ms]")
    ax.set_title("computation time vs obstacles (Fig. 14f)", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one seed, cluttered only")
    ap.add_argument("--scenarios", nargs="*", default=["cluttered", "office"])
    ap.add_argument("--methods", nargs="*", default=list(ALL_METHODS), choices=ALL_METHODS)
    ap.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2])
    ap.add_argument("--mode", default="oracle", choices=("oracle", "estimate"))
    ap.add_argument("--max-time", type=float, default=None,
                    help=f"simulated time limit per mission [s] (default {FULL_MAX_TIME:g}, "
                         f"--quick {QUICK_MAX_TIME:g})")
    ap.add_argument("--no-straight-fallback", action="store_true",
                    help="turn off the mission's straight-segment fallback at a second stall (MissionConfig)")
    ap.add_argument("--jobs", type=int, default=2, help="missions run in parallel processes (default 2)")
    ap.add_argument("--json", default=None, help="rows JSON (default benchmarks/results/table1[_quick].json)")
    ap.add_argument("--md", default=None, help="Markdown table (default next to the JSON)")
    ap.add_argument("--fig", default=None, help="figure PNG (default next to the JSON)")
    ap.add_argument("--rows", nargs="*", default=None, metavar="JSON",
                    help="run nothing: summarise the rows of earlier runs' JSON files (Markdown only)")
    args = ap.parse_args(argv)
    if args.rows:
        rows = [r for f in args.rows for r in json.loads(Path(f).read_text())]
        print(report(rows, f"Table 1 from {', '.join(args.rows)}"))
        if args.md:
            Path(args.md).write_text(report(rows, f"Table 1 from {', '.join(args.rows)}") + "\n")
        return 0
    if args.quick:
        args.scenarios, args.seeds = ["cluttered"], args.seeds[:1]
    if args.max_time is None:
        args.max_time = QUICK_MAX_TIME if args.quick else FULL_MAX_TIME
    results_dir = Path(__file__).parent / "results"
    stem = "table1_quick" if args.quick else "table1"
    json_path = Path(args.json) if args.json else results_dir / f"{stem}.json"
    md_path = Path(args.md) if args.md else json_path.with_suffix(".md")
    fig_path = Path(args.fig) if args.fig else json_path.with_suffix(".png")
    for p in (json_path, md_path, fig_path):
        p.parent.mkdir(parents=True, exist_ok=True)

    import jax
    from tqdm import tqdm

    cache = str(results_dir / "jax_cache")
    _setup_jax(cache)
    dev = jax.devices()[0]
    commit = _commit()
    print(f"device: {dev.platform} {dev.device_kind}; commit {commit}", file=sys.stderr)
    rows, results = [], {}
    fb = not args.no_straight_fallback
    jobs = [(s, m, k, args.mode, args.max_time, fb)
            for s in args.scenarios for k in args.seeds for m in args.methods]
    if args.jobs > 1:  # missions in parallel processes (each compiles once; the persistent cache helps)
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("spawn"), initializer=_setup_jax,
                                 initargs=(cache,)) as pool:
            done = list(tqdm(pool.map(run_one, jobs), total=len(jobs), desc="table1", unit="mission",
                             file=sys.stderr))
    else:
        done = [run_one(j) for j in tqdm(jobs, desc="table1", unit="mission", file=sys.stderr)]
    for (name, m, seed, *_), (row, res) in zip(jobs, done, strict=True):
        rows.append(row)
        if res is not None:
            results[(name, m, seed)] = res
            if seed == args.seeds[0]:
                results[(name, m)] = res
        r = row
        if r["distance_m"] is None:
            print(f"{name} {m} seed {seed}: FAILED: {r['failure']}", file=sys.stderr)
        else:
            print(f"{name} {m} seed {seed}: satisfied={r['task_satisfied']} {r['distance_m']:.2f} m "
                  f"{r['execution_s']:.1f} s planning {r['planning_s']:.2f} s collisions {r['collisions']} "
                  f"(wall {r['wall_s']:.0f} s)", file=sys.stderr)
    text = report(rows, f"Table 1 as measured: mode {args.mode}, seeds {args.seeds}, "
                        f"max_time {args.max_time:g} s, straight-segment fallback {'on' if fb else 'off'}, "
                        f"{dev.platform} {dev.device_kind}, commit {commit}")
    print(text)
    md_path.write_text(text + "\n")
    json_path.write_text(json.dumps(rows, indent=2, default=float) + "\n")
    plot(fig_path, results, args.scenarios, args.methods)
    print(f"rows: {json_path}\ntable: {md_path}\nfigure: {fig_path}")
    return 0


def _setup_jax(cache: str) -> None:
    """JAX's persistent compilation cache under benchmarks/results (a second run skips most compilation)."""
    import jax

    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


@dataclasses.dataclass
class Run:
    """What the table and the figure need of a :class:`htjax.mission.MissionResult` (picklable)."""

    metrics: dict
    poses: np.ndarray
    updates: list
    plan_changes: list
    known_obstacles: list


def run_one(job) -> tuple[dict, Run | None]:
    """One mission: its row, and its :class:`Run` (None when the mission raised)."""
    from htjax.mission import MissionConfig, run_mission

    name, method, seed, mode, max_time, fallback = job
    t0 = time.perf_counter()
    try:
        cfg = MissionConfig(method=method, mode=mode, seed=seed, max_time=max_time,
                            straight_fallback=fallback)
        res = run_mission(name, config=cfg)
    except ValueError as err:  # no plan, OMPL missing, ...: the method reports failure
        return row_from_metrics(method, name, seed, None, time.perf_counter() - t0, failure=str(err)), None
    wall = time.perf_counter() - t0
    run = Run(res.metrics, np.asarray(res.poses), list(res.updates), list(res.plan_changes),
              list(res.known_obstacles))
    return row_from_metrics(method, name, seed, res.metrics, wall), run


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


if __name__ == "__main__":
    sys.exit(main())
