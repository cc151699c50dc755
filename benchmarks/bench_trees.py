"""Benchmark of the harmonic trees (issue 5; SPEC §8).

Per built-in scenario: free space + visibility graph build, oriented graph build, θ_Υ evaluation for every
arc (the JAX part: compile and run timed apart), costing, one A* query, all region-pair trees (one Dijkstra
per departure node, 8 orientations), and a local revision (obstacle added, graph trimmed + regenerated).
The graph side is also timed with the field-free headings (no JAX). Prints a table and writes JSON
(default ``benchmarks/results/trees.json``).

Usage::

    python benchmarks/bench_trees.py [--quick] [--out FILE]
"""

import argparse
import json
import os
import platform
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402


def _timed(fn, *a, **kw):
    t = time.perf_counter()
    out = fn(*a, **kw)
    return out, time.perf_counter() - t


def bench(name: str, jax_part: bool) -> dict:
    import htjax
    from htjax.planning import trees as T
    from htjax.shapes import Squircle

    sc = htjax.load_scenario(name)
    r = sc.robot_radius
    centres = {k: v.center for k, v in sc.regions.items()}
    fs, t_fs = _timed(
        T.free_space_of_squircles, sc.workspace.inflated(-r), [o.inflated(r) for o in sc.obstacles]
    )
    vg, t_vg = _timed(T.build_visibility_graph, fs, centres)
    og, t_og = _timed(T.OrientedGraph, vg, T.nav_thetas(8))
    pts, goals = og.requests()
    row = dict(
        scenario=name,
        vertices=len(vg.points),
        edges=len(vg.edges),
        arcs=og.n_arcs,
        theta_requests=len(pts),
        free_space_s=t_fs,
        visibility_s=t_vg,
        oriented_s=t_og,
    )
    if jax_part:
        from htjax.harmonic_trees import HEADING_CHUNK, oriented_headings

        world = sc.world
        warm = slice(0, HEADING_CHUNK)  # a full chunk: the shape every later call runs in
        _, t_first = _timed(oriented_headings, world, pts[warm], goals[warm])
        heads, t_heads = _timed(oriented_headings, world, pts, goals)
        row.update(theta_ups_first_chunk_s=t_first, theta_ups_s=t_heads, theta_ups_per_s=len(pts) / t_heads)
    else:
        heads = T.straight_headings(pts, goals)
    _, t_cost = _timed(og.set_headings, heads)
    regions = vg.regions
    a, b = regions[0], regions[-1]
    p, t_astar = _timed(T.region_path, og, a, b, sc.regions[a].theta, sc.regions[b].theta)
    rt = T.RegionTrees(og)
    costs, t_all = _timed(rt.costs)
    blocker = Squircle(tuple(np.mean(vg.points[:2], axis=0)), (0.3, 0.3), 0.0, 0.5).inflated(r)
    rev, t_rev = _timed(T.revise, vg, blocker.boundary(256))
    row.update(
        cost_s=t_cost,
        astar_s=t_astar,
        astar_cost=None if p is None else p.cost,
        all_pairs_s=t_all,
        pairs=len(costs),
        infeasible_pairs=int(sum(np.isinf(list(costs.values())))),
        revise_s=t_rev,
        revise_added=int(len(rev.added_vertices)),
        revise_removed_edges=rev.removed_edges,
    )
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="graph side only (no JAX), hardware only")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "trees.json"))
    args = ap.parse_args()
    names = ["hardware"] if args.quick else ["hardware", "cluttered", "office"]
    device = "cpu (graph side only)"
    if not args.quick:
        import jax

        device = str(jax.devices()[0])
    print(f"device: {device}; {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    rows = [bench(n, not args.quick) for n in names]
    keys = [
        "scenario",
        "vertices",
        "edges",
        "arcs",
        "visibility_s",
        "oriented_s",
        "theta_ups_per_s",
        "cost_s",
        "astar_s",
        "all_pairs_s",
        "pairs",
        "revise_s",
    ]
    print(" ".join(f"{k:>14}" for k in keys))
    for r in rows:
        print(
            " ".join(
                f"{r.get(k, float('nan')):>14.4g}" if not isinstance(r.get(k), str) else f"{r[k]:>14}"
                for k in keys
            )
        )
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(dict(device=device, rows=rows), fh, indent=2)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
