"""``htjax tree``: the harmonic tree between two regions, executed with and without its waypoints."""

import time

from htjax.cli import emit_json


def add_parser(sub) -> None:
    """Register the ``tree`` verb."""
    p = sub.add_parser(
        "tree",
        help="harmonic tree between two regions: visibility graph, A* path, runs with/without waypoints",
        description="Builds the visibility graph (safety buffer around the inflated obstacles and the "
        "workspace boundary), costs its oriented arcs by eq. (26) with θ_Υ from the oriented field, "
        "finds the A* path from one region's pose to another's, and drives unicycles from a few starts near "
        "the first region along the tree's waypoints and, for comparison, with one potential "
        "straight to the far region. Prints a JSON summary; draws the graph, path and trajectories.",
    )
    p.add_argument("scenario", help="built-in name (see `htjax scenarios`) or a YAML file")
    p.add_argument("--from", dest="src", required=True, metavar="REGION", help="start region")
    p.add_argument("--to", dest="dst", required=True, metavar="REGION", help="goal region")
    p.add_argument("--starts", type=int, default=4, help="start poses near the start region (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start poses (default 0)")
    p.add_argument("--steps", type=int, default=600, help="steps of dt = 0.1 s per execution (default 600)")
    p.add_argument("--buffer", type=float, default=0.15, help="safety buffer [m] (default 0.15, the paper's)")
    p.add_argument(
        "--learn",
        action="store_true",
        help="measure the path's edges by rollouts, refit w by least squares, report R², re-plan",
    )
    p.add_argument("--json", default=None, help="write the JSON summary here (it is printed too)")
    p.add_argument("--out", default=None, help="PNG figure path (default: tree_<scenario>_<from>_<to>.png)")
    p.set_defaults(func=run_tree)


def run_tree(args) -> int:
    """Validate, build, search, execute, summarise, plot."""
    import numpy as np

    from htjax import harmonic_trees as H
    from htjax.planning import trees as T
    from htjax.scenario import load_scenario

    if args.starts < 1:
        raise ValueError(f"--starts must be ≥ 1, got {args.starts}")
    if args.steps < 1:
        raise ValueError(f"--steps must be ≥ 1, got {args.steps}")
    sc = load_scenario(args.scenario)
    for flag, name in (("--from", args.src), ("--to", args.dst)):
        if name not in sc.regions:
            raise ValueError(
                f"{flag} {name!r}: no such region in {sc.name} (regions: {', '.join(sc.regions)})"
            )
    if args.src == args.dst:
        raise ValueError(f"--from and --to must differ, got {args.src!r} twice")
    t0 = time.perf_counter()
    ht = H.build_harmonic_trees(sc.world, sc.regions, buffer=args.buffer, progress=True)
    summary = dict(scenario=sc.name, **{"from": args.src, "to": args.dst})
    fit = None
    if args.learn:
        paths = [ht.path(a, b) for a in sc.regions for b in sc.regions if a != b][:12]
        arcs = H.tree_arcs(ht, paths)[:64]
        meas = H.measure_edges(ht, arcs)
        fit = H.learn_weights(ht, meas)
        summary.update(
            w_lstsq=fit.w_lstsq.tolist(),
            w=fit.w.tolist(),
            r2_initial=fit.r2_initial,
            r2_fitted=fit.r2_fitted,
            edges_measured=fit.n_measured,
            edges_driven=fit.n_edges,
        )
    path = ht.path(args.src, args.dst)
    if path is None:
        raise ValueError(
            f"no tree path from {args.src} to {args.dst}: the pair is infeasible "
            f"(infeasible pairs: {ht.trees.infeasible_regions()})"
        )
    a = sc.regions[args.src]
    starts = H.start_poses(a.center, a.theta, args.starts, seed=args.seed)
    cmp = H.compare_with_direct(ht, args.src, args.dst, starts, steps=args.steps)
    segs = np.stack([path.poses[:-1, :2], path.poses[1:, :2]], axis=1)
    clearance = float(T.segment_clearance(ht.free_space, segs[:, 0], segs[:, 1]).min())
    summary.update(
        path=path.poses.tolist(),
        cost=path.cost,
        tree_length=path.length,
        min_clearance_m=clearance,
        buffer_m=args.buffer,
        n_vertices=int(len(ht.graph.points)),
        n_edges=int(len(ht.graph.edges)),
        n_arcs=int(ht.oriented.n_arcs),
        w_used=ht.oriented.w.tolist(),
        starts=starts.tolist(),
    )
    for k in ("length", "oscillation", "reached", "collided", "min_clearance"):
        for mode in ("with_tree", "direct"):
            key = f"{k}_{mode}"
            summary[key if k != "min_clearance" else f"min_clearance_executed_{mode}"] = cmp[key]
    summary.update(timings={**ht.timings, "total_s": time.perf_counter() - t0})
    emit_json(summary, args.json)
    out = args.out or f"tree_{sc.name}_{args.src}_{args.dst}.png"
    plot_tree(out, sc, ht, cmp)
    print(f"figure: {out}")
    return 0


def plot_tree(path_png, sc, ht, cmp) -> None:
    """The visibility graph (grey), the tree path with its oriented waypoints (red), and the executions with
    the waypoints (green) and with one potential straight to the goal (orange)."""
    import numpy as np

    from htjax.plotting import draw_world, plt

    fig, ax = plt.subplots(figsize=(11, 7))
    draw_world(ax, ht.world, sc.regions)
    vg = ht.graph
    for i, j in vg.edges:
        ax.plot(*vg.points[[i, j]].T, color="0.75", lw=0.3, zorder=1)
    ax.plot(*vg.points.T, ".", color="0.4", ms=3, zorder=2)
    p = cmp["path"].poses
    ax.plot(
        p[:, 0],
        p[:, 1],
        "--",
        color="tab:red",
        lw=1.5,
        zorder=4,
        label=f"tree path (cost {cmp['path'].cost:.2f})",
    )
    ax.quiver(
        p[:, 0], p[:, 1], np.cos(p[:, 2]), np.sin(p[:, 2]), color="tab:red", scale=25, width=0.004, zorder=5
    )
    res, n = cmp["result"], cmp["n"]
    for i in range(2 * n):
        tr = res.poses[i]
        k = int(res.metrics["steps_run"][i]) + 1
        color = "tab:green" if i < n else "tab:orange"
        ax.plot(
            tr[:k, 0],
            tr[:k, 1],
            color=color,
            lw=0.9,
            zorder=3,
            label=("with tree" if i < n else "direct") if i in (0, n) else None,
        )
        ax.plot(*tr[0, :2], marker="*", color=color, ms=7, zorder=6)
    ax.set_title(
        f"{sc.name}: tree reached {cmp['reached_with_tree']}/{n}, osc {cmp['oscillation_with_tree']:.2f}/m, "
        f"length {cmp['length_with_tree']:.2f} m | direct reached {cmp['reached_direct']}/{n}, "
        f"osc {cmp['oscillation_direct']:.2f}/m, length {cmp['length_direct']:.2f} m",
        fontsize=9,
    )
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path_png, dpi=120)
    plt.close(fig)
