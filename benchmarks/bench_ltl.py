"""Benchmark of the LTL planning layer (issue 4; SPEC §9).

Translation time and automaton size (general and disjoint alphabet) for a suite of robotics formulas —
the issue's reference formulas (with LTL2BA's state counts), coverage of 4–6 regions, sequencing of 5,
recurrence with responses — and product + plan time for region layouts shaped like the three built-in
scenarios. Prints a table and writes JSON (default ``benchmarks/results/ltl.json``).

Targets (issue 4): the office formula translated in < 1 s; product + plan < 0.5 s.

Usage::

    python benchmarks/bench_ltl.py [--quick] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from htjax.planning.buchi import translate  # noqa: E402
from htjax.planning.ltl_eval import satisfies  # noqa: E402
from htjax.planning.product import Planner  # noqa: E402

OFFICE_TASK = "F((p1 | p2) & F d1) & F((p1 | p2) & F d2) & F((p1 | p2) & F d3)"

#: (name, formula, LTL2BA state count or None)
FORMULAS = [
    ("sequence-2", "F(p1 & F d1)", 3),
    ("response", "G(u1 -> F d1)", 2),
    ("pick-any+cover-3", "F(p1|p2) & F d1 & F d2 & F d3", 16),
    ("office", OFFICE_TASK, 40),
    ("hardware", "F(p1 & F d1) & F(p1 & F d2) & F(p1 & F d3)", None),
    ("recurrence-4", "G F d1 & G F d2 & G F d3 & G F d4", None),
    ("coverage-4", "F r1 & F r2 & F r3 & F r4", None),
    ("coverage-5", "F r1 & F r2 & F r3 & F r4 & F r5", None),
    ("coverage-6", "F r1 & F r2 & F r3 & F r4 & F r5 & F r6", None),
    ("sequence-5", "F(r1 & F(r2 & F(r3 & F(r4 & F r5))))", None),
    ("recurrence+responses", "G F d1 & G F d2 & G(u1 -> F d1) & G(u2 -> F d2)", None),
    ("patrol+avoid", "G F r1 & G F r2 & G F r3 & G !o1", None),
    ("ordered-visit", "!r2 U r1 & !r3 U r2 & F r3", None),
    ("office+contingent", OFFICE_TASK + " & F u1", None),
]
QUICK_SKIP = {"coverage-6", "office+contingent"}

#: Region layouts of our own, shaped like the built-in scenarios (centres in metres), with start poses.
SCENARIOS = {
    "office": (
        OFFICE_TASK,
        {
            "p1": (1.0, 4.0), "p2": (5.0, 4.5), "d1": (0.5, 0.5),
            "d2": (3.0, 0.8), "d3": (6.0, 1.0), "u1": (3.0, 3.0),
        },
        (3.2, 0.4, math.pi),
    ),
    "cluttered": (
        "G F d1 & G F d2 & G F d3 & G F d4",
        {"d1": (1.0, 1.0), "d2": (5.0, 1.0), "d3": (5.0, 5.0), "d4": (1.0, 5.0)},
        (3.0, 3.0, math.pi / 2),
    ),
    "hardware": (
        "F(p1 & F d1) & F(p1 & F d2) & F(p1 & F d3)",
        {"p1": (0.0, 2.0), "d1": (2.0, 0.0), "d2": (2.5, 2.0), "d3": (2.0, 4.0)},
        (1.0, 1.0, 0.0),
    ),
}


def _best_time(fn, repeats: int) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_translation(quick: bool) -> list[dict]:
    """Translation time (best of several runs) and sizes, general and disjoint alphabets."""
    rows = []
    repeats = 2 if quick else 5
    for name, formula, ltl2ba in FORMULAS:
        if quick and name in QUICK_SKIP:
            continue
        row = {"name": name, "formula": formula, "ltl2ba_states": ltl2ba}
        for mode, disjoint in (("general", False), ("disjoint", True)):
            seconds, aut = _best_time(lambda f=formula, d=disjoint: translate(f, disjoint=d), repeats)
            row[mode] = {"states": aut.n_states, "edges": aut.n_edges, "seconds": seconds}
        rows.append(row)
    return rows


def bench_planning(quick: bool) -> list[dict]:
    """Translation, product construction and nested-Dijkstra time per scenario layout (8 orientations)."""
    rows = []
    repeats = 1 if quick else 3
    for name, (task, regions, start) in SCENARIOS.items():
        best = None
        for _ in range(repeats):
            t0 = time.perf_counter()
            planner = Planner(regions, task, start=start)
            plan = planner.plan()
            total = time.perf_counter() - t0
            if best is None or total < best[0]:
                best = (total, planner, plan)
        total, planner, plan = best
        u, v = plan.trace()
        g = planner.product.graph
        rows.append(
            {
                "scenario": name,
                "task": task,
                "automaton": {"states": planner.automaton.n_states, "edges": planner.automaton.n_edges},
                "navigation_map": {
                    "nodes": planner.nav.graph.number_of_nodes(),
                    "edges": planner.nav.graph.number_of_edges(),
                },
                "product": {"states": g.number_of_nodes(), "edges": g.number_of_edges()},
                "seconds": {
                    "translate": planner.translate_seconds,
                    "product": planner.product_seconds,
                    "search": plan.seconds,
                    "product_plus_plan": planner.product_seconds + plan.seconds,
                    "total": total,
                },
                "plan_cost": plan.cost,
                "plan_satisfies_task": satisfies(task, u, v),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, skip the largest formulas")
    default_out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "ltl.json")
    parser.add_argument("--out", default=default_out, help=f"JSON output file (default {default_out})")
    args = parser.parse_args(argv)

    trans = bench_translation(args.quick)
    print(f"{'formula':22s} {'LTL2BA':>6s} {'states':>7s} {'edges':>6s} {'ms':>8s}   "
          f"{'disj.st':>7s} {'edges':>6s} {'ms':>8s}")
    for r in trans:
        g, d = r["general"], r["disjoint"]
        ref = "-" if r["ltl2ba_states"] is None else str(r["ltl2ba_states"])
        print(f"{r['name']:22s} {ref:>6s} {g['states']:7d} {g['edges']:6d} {g['seconds'] * 1e3:8.2f}   "
              f"{d['states']:7d} {d['edges']:6d} {d['seconds'] * 1e3:8.2f}")
    plans = bench_planning(args.quick)
    print()
    print(f"{'scenario':10s} {'NBA':>5s} {'product st':>10s} {'edges':>7s} {'translate s':>11s} "
          f"{'product s':>9s} {'search s':>8s} {'prod+plan s':>11s} {'cost':>7s} ok")
    for r in plans:
        s = r["seconds"]
        print(f"{r['scenario']:10s} {r['automaton']['states']:5d} {r['product']['states']:10d} "
              f"{r['product']['edges']:7d} {s['translate']:11.4f} {s['product']:9.4f} {s['search']:8.4f} "
              f"{s['product_plus_plan']:11.4f} {r['plan_cost']:7.3f} {r['plan_satisfies_task']}")
    office_t = next((r["general"]["seconds"] for r in trans if r["name"] == "office"), None)
    worst = max(r["seconds"]["product_plus_plan"] for r in plans)
    print()
    print(f"targets: office translation {office_t:.4f} s (< 1 s: {office_t < 1.0}); "
          f"product + plan worst {worst:.4f} s (< 0.5 s: {worst < 0.5})")
    out = {
        "quick": args.quick,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "translation": trans,
        "planning": plans,
        "targets": {"office_translation_s": office_t, "worst_product_plus_plan_s": worst},
    }
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w", encoding="utf-8") as fh:
        json.dump(out, fh, indent=2)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
