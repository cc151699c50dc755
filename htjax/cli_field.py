"""``htjax field`` and ``htjax scenarios``: evaluate φ and ∇φ on a grid, plot, save, time."""

import json
import sys
import time

from htjax.cli import goal_pose


def add_parser(sub) -> None:
    """Register the ``field`` and ``scenarios`` verbs."""
    p = sub.add_parser(
        "field",
        help="evaluate the navigation function and its gradient on a grid over a scenario",
        description="φ and ∇φ (autodiff) on a grid over the workspace; a figure, an .npz and points/s.",
    )
    p.add_argument("scenario", help="built-in name (see `htjax scenarios`) or a YAML file")
    p.add_argument("--goal", nargs=3, type=float, metavar=("X", "Y", "THETA"),
                   help="goal pose; default: the first region")
    p.add_argument("--resolution", type=float, default=0.02, help="grid spacing [m] (default 0.02)")
    p.add_argument("--out", default=None, help="PNG figure path (default: field_<scenario>.png)")
    p.add_argument("--npz", default=None, help="save x, y, phi, grad, free to this .npz")
    p.add_argument("--json", default=None, help="write a JSON summary (points/s, NaN counts) here")
    p.add_argument("--probe-roots", action="store_true",
                   help="root each tree where plain descents to the goal reach it most often "
                        "(htjax.probe_roots: ~0.5 s per obstacle of a tree, after compiling); the default "
                        "root is each tree's largest obstacle")
    p.set_defaults(func=run_field)
    s = sub.add_parser("scenarios", help="list the built-in scenarios",
                       description="List the built-in scenarios.")
    s.set_defaults(func=run_scenarios)


def run_scenarios(args) -> int:
    """Print the built-in scenarios."""
    from htjax.scenario import list_scenarios, load_scenario

    for name, desc in list_scenarios().items():
        sc = load_scenario(name)
        print(f"{name:10s} {desc}  [regions: {', '.join(sc.regions)}; task: {sc.task}]")
    return 0


def run_field(args) -> int:
    """Evaluate φ, ∇φ on a grid; write the figure / npz; print throughput."""
    import numpy as np

    from htjax.api import _goal, potential_and_gradient
    from htjax.scenario import load_scenario

    if not args.resolution > 0:
        raise ValueError(f"--resolution must be > 0, got {args.resolution}")
    sc = load_scenario(args.scenario)
    world = sc.world
    goal = goal_pose(sc, args.goal)
    _goal(world, goal[:2])  # the API's check (free space), before the grid and its header line
    roots = None
    if args.probe_roots:
        from htjax.rooting import probe_roots

        t0 = time.perf_counter()
        probe = probe_roots(sc.workspace, sc.obstacles, sc.robot_radius, goals=[goal[:2]],
                            progress=sys.stderr.isatty(), **sc.params)
        roots = probe.roots
        moved = {d: r for d, r in zip(probe.default, probe.roots, strict=True) if d != r}
        print(f"probe roots ({time.perf_counter() - t0:.1f} s): "
              + (", ".join(f"tree of {d} rooted at {r}" for d, r in moved.items()) or "the default roots win")
              + f"; reach per candidate root {({k: round(v, 3) for k, v in probe.rates.items()})}")
        if moved:
            world = sc.build_world(roots=roots)
    ws = world.raw_workspace().boundary(400)
    lo, hi = ws.min(axis=0), ws.max(axis=0)
    x = np.arange(lo[0] + args.resolution / 2, hi[0], args.resolution)
    y = np.arange(lo[1] + args.resolution / 2, hi[1], args.resolution)
    if x.size * y.size > 4_000_000:
        raise ValueError(f"--resolution {args.resolution} gives {x.size * y.size} points; use a coarser grid")
    X, Y = np.meshgrid(x, y)
    pts = np.stack([X, Y], axis=-1)
    free = world.is_free_np(pts)
    print(f"{sc.name}: {world.n_obstacles} obstacles, {world.n_trees} trees, depth {world.max_depth}; "
          f"grid {x.size} x {y.size}; goal {goal}")
    t0 = time.perf_counter()
    phi, grad = potential_and_gradient(world, goal[:2], pts)
    phi.block_until_ready()
    t1 = time.perf_counter()
    phi, grad = potential_and_gradient(world, goal[:2], pts)
    phi.block_until_ready()
    t2 = time.perf_counter()
    phi = np.where(free, np.asarray(phi), np.nan)
    grad = np.where(free[..., None], np.asarray(grad), np.nan)
    n = pts.shape[0] * pts.shape[1]
    rate = n / (t2 - t1)
    n_nan = int(np.sum(~np.isfinite(phi[free])) + np.sum(~np.isfinite(grad[free])))
    print(f"phi+grad: first call (compile + run) {t1 - t0:.2f} s, then {t2 - t1:.3f} s = "
          f"{rate:,.0f} points/s")
    print(f"free points {int(free.sum())}, phi in [{np.nanmin(phi):.3g}, {np.nanmax(phi):.6f}], "
          f"non-finite: {n_nan}")
    out = args.out or f"field_{sc.name}.png"
    from htjax.plotting import plot_field

    plot_field(out, world, x, y, phi, grad, goal, sc.regions, title=f"{sc.name}: φ and −∇φ, goal {goal[:2]}")
    print(f"figure: {out}")
    if args.npz:
        np.savez(args.npz, x=x, y=y, phi=phi, grad=grad, free=free)
        print(f"arrays: {args.npz}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"scenario": sc.name, "points": n, "points_per_s": rate,
                       "compile_s": t1 - t0 - (t2 - t1), "non_finite": n_nan, "roots": roots}, f, indent=2)
    return 0
