"""``htjax sense``: one lidar scan of a scenario; clusters, fitted vs true squircles, IoU; a figure."""


from htjax.cli import emit_json


def add_parser(sub) -> None:
    """Register the ``sense`` verb."""
    p = sub.add_parser(
        "sense",
        help="simulate a lidar scan and estimate the obstacles it sees",
        description="Cast a 360° lidar scan (paper eq. 5) from a pose in the true world of a scenario; in "
        "estimate mode cluster the hits and fit squircles (SPEC §11); report fit errors and the "
        "IoU of each estimate with the true obstacle it overlaps most, and draw rays, hits, "
        "clusters and fits.",
    )
    p.add_argument("scenario", help="built-in name (see `htjax scenarios`) or a YAML file")
    p.add_argument(
        "--pose",
        nargs=3,
        type=float,
        metavar=("X", "Y", "THETA"),
        required=True,
        help="sensor pose [m, m, rad]",
    )
    p.add_argument(
        "--mode",
        choices=("oracle", "estimate"),
        default="estimate",
        help="oracle: hit obstacles become known exactly; estimate: fit squircles (default)",
    )
    p.add_argument("--noise", type=float, default=0.0, help="Gaussian range noise σ [m] (default 0)")
    p.add_argument("--range", type=float, default=1.0, dest="max_range", help="sensor range [m] (default 1)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--json", default=None, help="write the JSON summary here (it is printed too)")
    p.add_argument("--out", default=None, help="PNG figure path (default: sense_<scenario>.png)")
    p.set_defaults(func=run_sense)


def run_sense(args) -> int:
    """Validate, scan, perceive, summarise, plot."""
    import jax
    import numpy as np

    from htjax.estimation import iou, perceive
    from htjax.lidar import scan
    from htjax.scenario import load_scenario

    sc = load_scenario(args.scenario)
    world = sc.world
    truth = world.raw_obstacles()
    pose = np.asarray(args.pose, np.float64)
    if not np.all(np.isfinite(pose)):
        raise ValueError(f"--pose must be finite, got {args.pose}")
    inside = [i for i, o in enumerate(truth) if o.beta(pose[:2]) <= 0]
    if inside or world.raw_workspace().beta(pose[:2]) >= 0:
        raise ValueError(
            f"--pose {tuple(pose[:2].tolist())} is not in free space "
            f"({'inside obstacle ' + str(inside[0]) if inside else 'outside the workspace'})"
        )
    if args.noise < 0:
        raise ValueError(f"--noise must be ≥ 0, got {args.noise}")
    s = scan(world, pose, max_range=args.max_range, noise=args.noise, key=jax.random.key(args.seed))
    per = perceive(s, mode=args.mode, truth=truth, workspace=world.raw_workspace())
    idx = np.asarray(s.obstacle)
    summary = dict(
        scenario=sc.name,
        pose=pose.tolist(),
        mode=args.mode,
        noise=args.noise,
        n_rays=int(len(idx)),
        n_hits=int(np.asarray(s.hit).sum()),
        n_obstacle_hits=int((idx >= 0).sum()),
        obstacles_hit=sorted({int(i) for i in idx if i >= 0}),
        n_clusters=len(per.clusters),
        estimates=[],
    )
    for e in per.estimates:
        ious = [iou(e.squircle, t) for t in truth]
        j = int(np.argmax(ious)) if ious else -1
        q = e.squircle
        summary["estimates"].append(
            dict(
                center=list(q.center),
                size=list(q.size),
                theta=q.theta,
                s=q.s,
                rms=e.rms,
                accepted=e.accepted,
                n_points=int(len(e.points)),
                true_obstacle=j,
                iou=ious[j] if ious else 0.0,
            )
        )
    if args.mode == "oracle":
        summary["known"] = [
            dict(center=list(q.center), size=list(q.size), theta=q.theta, s=q.s) for q in per.new
        ]
    emit_json(summary, args.json)
    out = args.out or f"sense_{sc.name}.png"
    plot_sense(out, sc, s, per)
    print(f"figure: {out}")
    return 0


def plot_sense(path, sc, s, per) -> None:
    """True obstacles (grey), rays (light), hits (red: obstacle, black: workspace), clusters and fits."""
    import numpy as np

    from htjax.plotting import plt

    world = sc.world
    fig, ax = plt.subplots(figsize=(7, 7))
    ws = world.raw_workspace().boundary(400)
    ax.plot(*np.vstack([ws, ws[:1]]).T, "k-", lw=1)
    for o in world.raw_obstacles():
        b = o.boundary(200)
        ax.fill(*b.T, color="0.8", zorder=1)
    p = np.asarray(s.pose[:2])
    pts, idx = np.asarray(s.points), np.asarray(s.obstacle)
    for q in pts[::3]:
        ax.plot([p[0], q[0]], [p[1], q[1]], color="0.85", lw=0.3, zorder=0)
    ax.plot(*pts[idx >= 0].T, "r.", ms=2, label="obstacle hits")
    ax.plot(*pts[idx == -1].T, "k.", ms=2, label="workspace hits")
    for k, c in enumerate(per.clusters):
        ax.plot(*c.T, ".", ms=3, color=plt.cm.tab10(k % 10))
    for e in per.estimates:
        b = e.squircle.boundary(200)
        ax.plot(*np.vstack([b, b[:1]]).T, "b--" if e.accepted else "m:", lw=1.2)
    for q in per.new:
        b = q.boundary(200)
        ax.plot(*np.vstack([b, b[:1]]).T, "g-", lw=1.2)
    ax.plot(*p, "b^", ms=8, label="sensor")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(
        f"{sc.name}: {len(per.clusters)} clusters, {len(per.estimates) or len(per.new)} obstacles "
        "(blue dashed: fits, green: oracle)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
