"""``htjax rollout``: simulate N unicycles from random free poses to a goal pose; JSON summary and figure."""

import sys
import time

from htjax.cli import emit_json, goal_pose

SUMMARY_KEYS = ("n", "reached", "collisions", "final_pos_err_median", "final_pos_err_max",
                "final_heading_err_median", "final_heading_err_max", "path_length_median",
                "oscillation_median", "robot_steps_per_s", "wall_s")


def add_parser(sub) -> None:
    """Register the ``rollout`` verb."""
    p = sub.add_parser(
        "rollout",
        help="simulate unicycles from random free poses under the oriented-field controller",
        description="N random free initial poses (uniform in free space, uniform headings) tracked to a goal "
                    "pose with the controller of SPEC §7 in the fully known world.",
    )
    p.add_argument("scenario", help="built-in name (see `htjax scenarios`) or a YAML file")
    p.add_argument("--goal", nargs=3, type=float, metavar=("X", "Y", "THETA"),
                   help="goal pose; default: the first region's centre and heading")
    p.add_argument("--n", type=int, default=64, help="number of robots (default 64)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the initial poses (default 0)")
    p.add_argument("--steps", type=int, default=4000, help="steps of dt = 0.05 s (default 4000 = 200 s)")
    p.add_argument("--dt", type=float, default=0.05, help="time step [s] (default 0.05)")
    p.add_argument("--K", type=float, default=None,
                   help="the harmonic potential's K > N (default: the scenario file's rollout.K, else its K, "
                        "N + 1; office sets 30: one potential over a walled world needs a larger K than the "
                        "missions' tree segments, see htjax.scenario.Scenario.rollout_world)")
    p.add_argument("--alignment", type=float, default=None,
                   help="α ∈ [0, 1] of the controller's safety factor (default: the scenario file's "
                        "rollout.robot.alignment, else 1; office sets 0.95 with its barrier: α < 1 is safe "
                        "with the barrier, which keeps a clearance: see htjax.controller)")
    p.add_argument("--barrier", type=float, default=None,
                   help="rate γ [1/s] of the step guard's clearance barrier (default: the scenario file's "
                        "rollout.robot.barrier_rate, else 0, off; office sets 4, which keeps every robot "
                        "≥ 2 mm from the boundaries, or no nearer than its start, and turns a field that "
                        "meets a face head-on along it: see htjax.controller)")
    p.add_argument("--json", default=None, help="write the JSON summary here (it is printed too)")
    p.add_argument("--out", default=None, help="PNG figure path (default: rollout_<scenario>.png)")
    p.set_defaults(func=run_rollout)


def random_free_poses(world, n: int, seed: int):
    """n poses uniform in free space (rejection sampling in the workspace's box), headings uniform in
    (−π, π]."""
    import numpy as np

    rng = np.random.default_rng(seed)
    ws = world.workspace()
    lo = np.asarray(ws.center) - np.abs(np.asarray(ws.half)).max()
    hi = np.asarray(ws.center) + np.abs(np.asarray(ws.half)).max()
    pts = np.zeros((0, 2))
    for _ in range(1000):
        cand = rng.uniform(lo, hi, (4 * n + 16, 2))
        pts = np.concatenate([pts, cand[world.is_free_np(cand)]])
        if len(pts) >= n:
            break
    else:
        raise ValueError("could not sample free initial poses: is there free space?")
    return np.concatenate([pts[:n], rng.uniform(-np.pi, np.pi, (n, 1))], axis=1)


def summarize(res) -> dict:
    """The JSON summary of a :class:`htjax.rollouts.RolloutResult` (keys: :data:`SUMMARY_KEYS`)."""
    import numpy as np

    m = res.metrics
    f = lambda x: float(x)  # noqa: E731
    return dict(
        n=int(len(m["reached"])),
        reached=int(m["reached"].sum()),
        collisions=int(m["collided"].sum()),
        final_pos_err_median=f(np.median(m["final_pos_err"])),
        final_pos_err_max=f(np.max(m["final_pos_err"])),
        final_heading_err_median=f(np.median(m["final_heading_err"])),
        final_heading_err_max=f(np.max(m["final_heading_err"])),
        path_length_median=f(np.median(m["path_length"])),
        oscillation_median=f(np.median(m["oscillation"])),
        robot_steps_per_s=f(res.robot_steps / res.wall_s),
        wall_s=f(res.wall_s),
    )


def run_rollout(args) -> int:
    """Validate, sample, simulate, summarise, plot."""
    import numpy as np

    from htjax.controller import make_robot
    from htjax.rollouts import rollout
    from htjax.scenario import load_scenario

    cli = (("alignment", args.alignment), ("barrier_rate", args.barrier))
    given = {k: v for k, v in cli if v is not None}
    make_robot(**given)  # ValueError naming the parameter, before the scenario is read
    if args.n < 1:
        raise ValueError(f"--n must be ≥ 1, got {args.n}")
    if args.steps < 1:
        raise ValueError(f"--steps must be ≥ 1, got {args.steps}")
    sc = load_scenario(args.scenario)
    world = sc.rollout_world if args.K is None else sc.build_world(K=args.K)
    from_file = args.K is None and "K" in sc.rollout_params
    print(f"K = {float(world.K):g}" + (" (the scenario's rollout.K)" if from_file else ""), file=sys.stderr)
    settings = {**sc.rollout_robot_params, **given}
    robot = sc.rollout_robot  # ValueError naming the file's setting
    if given:
        robot = make_robot(**settings)
    if settings:
        shown = ", ".join(f"{k} = {v:g}" + ("" if k in given else " (the scenario's rollout.robot)")
                          for k, v in settings.items())
        print(f"robot: {shown}", file=sys.stderr)
    goal = np.asarray(goal_pose(sc, args.goal))
    poses = random_free_poses(world, args.n, args.seed)
    t0 = time.perf_counter()
    res = rollout(world, goal, poses, steps=args.steps, dt=args.dt, robot=robot,
                  progress=args.n * args.steps > 2e5 or None)
    summary = summarize(res)
    summary["wall_s"] = time.perf_counter() - t0
    emit_json(summary, args.json)
    out = args.out or f"rollout_{sc.name}.png"
    plot_rollout(out, sc, goal, res, world=world)
    print(f"figure: {out}")
    return 0


def plot_rollout(path, sc, goal, res, grid: int = 40, world=None) -> None:
    """Trajectories over the oriented field (left) and heading vs time converging to θ_G (right);
    ``world``: the world the robots ran in (default the scenario's)."""
    import numpy as np

    from htjax.oriented import oriented_field
    from htjax.plotting import draw_world, plt

    world = sc.world if world is None else world
    ws = world.raw_workspace().boundary(400)
    lo, hi = ws.min(axis=0), ws.max(axis=0)
    x, y = np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid)
    X, Y = np.meshgrid(x, y)
    pts = np.stack([X, Y], -1)
    ups = np.asarray(oriented_field(world, goal, pts))
    norm = np.linalg.norm(ups, axis=-1)
    ok = world.is_free_np(pts) & (norm > 0)
    u = np.where(ok, ups[..., 0] / np.where(ok, norm, 1), 0.0)
    v = np.where(ok, ups[..., 1] / np.where(ok, norm, 1), 0.0)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(14, 6.5), gridspec_kw=dict(width_ratios=[1.1, 1]))
    ax.streamplot(x, y, u, v, color="0.6", density=1.4, linewidth=0.5, arrowsize=0.6)
    draw_world(ax, world, sc.regions)
    m = res.metrics
    show = np.arange(min(len(m["reached"]), 64))
    for i in show:
        tr = res.poses[i]
        color = "tab:green" if m["reached"][i] else ("tab:red" if m["collided"][i] else "tab:orange")
        ax.plot(tr[:, 0], tr[:, 1], color=color, lw=0.8)
        ax.plot(*tr[0, :2], marker="*", color=color, ms=6)
    ax.annotate("", xy=goal[:2] + 0.3 * np.array([np.cos(goal[2]), np.sin(goal[2])]), xytext=goal[:2],
                arrowprops=dict(arrowstyle="->", color="r", lw=2))
    ax.set_title(f"{sc.name}: {int(m['reached'].sum())}/{len(m['reached'])} reached, "
                 f"{int(m['collided'].sum())} collisions (green reached, orange not, red collided)")
    for i in show:
        k = int(m["steps_run"][i]) + 1
        bx.plot(res.times[:k], np.unwrap(res.poses[i, :k, 2]) - 2 * np.pi * np.round(
            (np.unwrap(res.poses[i, :k, 2])[-1] - goal[2]) / (2 * np.pi)), lw=0.7)
    bx.axhline(goal[2], ls="--", color="k", label="θ_G")
    bx.set_xlabel("time [s]")
    bx.set_ylabel("heading θ [rad] (unwrapped, final turn aligned with θ_G)")
    bx.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
