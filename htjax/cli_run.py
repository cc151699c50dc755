"""``htjax run``: the hybrid online mission (an LTL task in an unknown world); metrics JSON, figure, GIF."""

import json

METRIC_KEYS = ("task_satisfied", "trace", "distance_m", "execution_s", "planning_s", "replans", "collisions",
               "min_clearance_m", "oscillation")


def add_parser(sub) -> None:
    """Register the ``run`` verb."""
    p = sub.add_parser(
        "run",
        help="execute the scenario's LTL task in an unknown world (lidar discovery, re-planning)",
        description="The robot starts knowing only the workspace boundary and the regions, discovers "
                    "obstacles with a lidar, updates its world, trees and plan, and tracks the plan with the "
                    "oriented-field controller. Prints the metrics JSON; writes a figure (and a GIF).",
    )
    p.add_argument("scenario", help="built-in name (see `htjax scenarios`) or a YAML file")
    p.add_argument("--task", default=None, help="LTL task over the region names (default: the scenario's)")
    p.add_argument("--method", choices=("ht", "ohpf", "nf", "rrtstar"), default="ht",
                   help="ht: harmonic trees (default); ohpf: oriented fields, no trees; nf: navigation "
                        "function, no adaptation; rrtstar: non-holonomic RRT* (needs htjax[baselines])")
    p.add_argument("--mode", choices=("oracle", "estimate"), default="oracle",
                   help="perception: exact obstacles once hit (oracle) or fitted squircles (estimate)")
    p.add_argument("--seed", type=int, default=0, help="seed of the lidar noise (default 0)")
    p.add_argument("--noise", type=float, default=0.0, help="lidar range noise σ [m] (default 0)")
    p.add_argument("--cycles", type=int, default=1,
                   help="suffix turns to execute after the prefix (default 1)")
    p.add_argument("--max-time", type=float, default=900.0, help="simulated time limit [s] (default 900)")
    p.add_argument("--json", default=None,
                   help="metrics JSON path (default: run_<scenario>.json; printed too)")
    p.add_argument("--out", default=None, help="PNG figure path (default: run_<scenario>.png)")
    p.add_argument("--animate", default=None, metavar="GIF", help="also write an animation of the run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run_run)


def run_run(args) -> int:
    """Run the mission, print and save the metrics, draw the figure."""
    from htjax.mission import MissionConfig, run_mission

    cfg = MissionConfig(method=args.method, mode=args.mode, seed=args.seed, noise=args.noise,
                        cycles=args.cycles, max_time=args.max_time)
    res = run_mission(args.scenario, task=args.task, config=cfg, progress=not args.quiet)
    text = json.dumps(res.metrics, indent=2, default=float)
    print(text)
    path = args.json or f"run_{res.scenario.name}.json"
    with open(path, "w") as fh:
        fh.write(text + "\n")
    print(f"metrics: {path}")
    out = args.out or f"run_{res.scenario.name}.png"
    plot_mission(out, res)
    print(f"figure: {out}")
    if args.animate:
        animate_mission(args.animate, res)
        print(f"animation: {args.animate}")
    return 0 if res.metrics["task_satisfied"] else 1


def _draw_known(ax, res, sc):
    from matplotlib.patches import Polygon

    for o in res.known_obstacles:
        ax.add_patch(Polygon(o.boundary(120), closed=True, fc="none", ec="tab:orange", lw=1.4))


def plot_mission(path, res) -> None:
    """True obstacles (grey), discovered ones (orange outlines), regions, trajectory, the last path."""
    import numpy as np

    from htjax.plotting import draw_world, plt

    sc = res.scenario
    ws = sc.workspace
    aspect = ws.size[1] / ws.size[0]
    fig, ax = plt.subplots(figsize=(10, 10 * aspect + 0.8))
    draw_world(ax, sc.world, sc.regions)
    _draw_known(ax, res, sc)
    xy = res.poses[:, :2]
    ax.plot(xy[:, 0], xy[:, 1], color="tab:red", lw=1.2, label="trajectory")
    for p in res.final_paths:
        p = np.asarray(p)
        ax.plot(p[:, 0], p[:, 1], "o--", color="tab:green", ms=3, lw=0.8, label="last tree path")
    for t, name in res.visits:
        i = int(np.searchsorted(res.times, t))
        ax.annotate(f"{name} @ {t:.0f}s", xy[min(i, len(xy) - 1)], fontsize=7, color="tab:red")
    ax.plot(*sc.start[:2], "ks", ms=6, label="start")
    m = res.metrics
    ax.set_title(f"htjax run {sc.name} ({m['mode']}): satisfied={m['task_satisfied']}, "
                 f"{m['distance_m']:.1f} m, {m['execution_s']:.0f} s, {m['replans']} re-plans, "
                 f"{m['collisions']} collisions", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def animate_mission(path, res, frames: int = 120) -> None:
    """A GIF of the run: the robot, its trail, the lidar range and the obstacles known at each time."""
    import numpy as np
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Circle, Polygon

    from htjax.plotting import draw_world, plt

    sc = res.scenario
    fig, ax = plt.subplots(figsize=(7, 7 * sc.workspace.size[1] / sc.workspace.size[0] + 0.5))
    draw_world(ax, sc.world, sc.regions)
    known_t = [u["time"] for u in res.updates]
    counts = [u["known"] for u in res.updates]
    patches = [Polygon(o.boundary(80), closed=True, fc="none", ec="tab:orange", lw=1.3, visible=False)
               for o in res.known_obstacles]
    for pt in patches:
        ax.add_patch(pt)
    (trail,) = ax.plot([], [], color="tab:red", lw=1.0)
    lidar = Circle((0, 0), res.config.lidar_range, fc=(1, 0.6, 0, 0.08), ec="tab:orange", lw=0.5)
    ax.add_patch(lidar)
    (robot,) = ax.plot([], [], "o", color="tab:red", ms=5)
    title = ax.set_title("")
    idx = np.linspace(0, len(res.times) - 1, frames).astype(int)

    def draw(k):
        i = idx[k]
        t = res.times[i]
        trail.set_data(res.poses[: i + 1, 0], res.poses[: i + 1, 1])
        robot.set_data([res.poses[i, 0]], [res.poses[i, 1]])
        lidar.center = tuple(res.poses[i, :2])
        n = counts[int(np.searchsorted(known_t, t, side="right")) - 1] if known_t and t >= known_t[0] else 0
        for j, pt in enumerate(patches):
            pt.set_visible(j < n)
        title.set_text(f"t = {t:.1f} s, {n} obstacles known")
        return [trail, robot, lidar, title, *patches]

    FuncAnimation(fig, draw, frames=frames, blit=False).save(path, writer=PillowWriter(fps=12))
    plt.close(fig)
