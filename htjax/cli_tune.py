"""``htjax tune``: tune λ, ξ, η_s, k_v, k_ω or w by gradient descent on rollout costs; JSON summary and
figure."""

import time

from htjax.cli import emit_json, goal_pose


def add_parser(sub) -> None:
    """Register the ``tune`` verb."""
    p = sub.add_parser(
        "tune",
        help="tune navigation-function and controller parameters by gradient descent on rollout costs",
        description="Adam (optax) on the mean cost of differentiable fixed-horizon rollouts from random free "
                    "training poses (htjax.tuning); the cost before and after is measured on held-out poses "
                    "(a different seed), never used in tuning.",
    )
    p.add_argument("scenario", help="built-in name (see `htjax scenarios`) or a YAML file")
    p.add_argument("--params", default="lambda,xi,kw",
                   help="comma-separated parameters to tune: lambda, xi, eta_s, kv, kw, w "
                        "(default lambda,xi,kw)")
    p.add_argument("--steps", type=int, default=20, help="optimiser steps (default 20)")
    p.add_argument("--goal", nargs=3, type=float, metavar=("X", "Y", "THETA"),
                   help="goal pose; default: the first region's centre and heading")
    p.add_argument("--n", type=int, default=4, help="training poses (default 4)")
    p.add_argument("--heldout", type=int, default=4, help="held-out poses (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the training poses; held-out use seed + 1000")
    p.add_argument("--horizon", type=int, default=100, help="rollout steps of dt (default 100)")
    p.add_argument("--dt", type=float, default=0.05, help="time step [s] (default 0.05)")
    p.add_argument("--lr", type=float, default=0.05,
                   help="Adam learning rate in log coordinates (default 0.05)")
    p.add_argument("--json", default=None, help="write the JSON summary here (it is printed too)")
    p.add_argument("--out", default=None, help="PNG figure path (default: tune_<scenario>.png)")
    p.set_defaults(func=run_tune)


def run_tune(args) -> int:
    """Validate, sample, tune, evaluate on held-out poses, summarise, plot."""
    import numpy as np

    from htjax.cli_rollout import random_free_poses
    from htjax.scenario import load_scenario
    from htjax.tuning import (
        TUNING_CAPACITY,
        evaluate,
        make_cost_weights,
        make_problem,
        params_dict,
        parse_param_names,
        scenario_world,
        tune,
    )

    names = parse_param_names(args.params)
    for flag in ("steps", "n", "heldout", "horizon"):
        if getattr(args, flag) < 1:
            raise ValueError(f"--{flag} must be ≥ 1, got {getattr(args, flag)}")
    sc = load_scenario(args.scenario)
    # the shared capacity: every scenario of ≤ TUNING_CAPACITY obstacles reuses one compiled kernel
    world = scenario_world(sc, max(TUNING_CAPACITY, len(sc.obstacles)))
    goal = np.asarray(goal_pose(sc, args.goal))
    train = random_free_poses(world, args.n, args.seed)
    held = random_free_poses(world, args.heldout, args.seed + 1000)
    t0 = time.perf_counter()
    # w enters the cost through the edge model
    weights = make_cost_weights(model=1.0 if "w" in names else 0.0)
    res = tune(world, goal, train, params=names, steps=args.steps, learning_rate=args.lr,
               horizon=args.horizon, dt=args.dt, weights=weights)
    problem = make_problem(world, goal, horizon=args.horizon, dt=args.dt, weights=weights, batch=args.n)
    before = evaluate(problem, res.params_before, held)
    after = evaluate(problem, res.params_after, held)
    summary = dict(
        scenario=sc.name,
        tuned=list(names),
        steps=args.steps,
        params_before=params_dict(res.params_before),
        params_after=params_dict(res.params_after),
        best_step=res.best_step,
        cost_before_train=float(res.history["cost"][0]),
        cost_after_train=float(res.history["cost"][res.best_step]),
        cost_before_heldout=before["cost"],
        cost_after_heldout=after["cost"],
        collisions_before=int(before["collided"].sum()),
        collisions_after=int(after["collided"].sum()),
        n_train=len(train),
        n_heldout=len(held),
        horizon_s=args.horizon * args.dt,
        wall_s=time.perf_counter() - t0,
    )
    emit_json(summary, args.json)
    out = args.out or f"tune_{sc.name}.png"
    plot_tuning(out, sc, problem, res, held)
    print(f"figure: {out}")
    return 0


def plot_tuning(path, sc, problem, res, heldout) -> None:
    """Cost vs iteration (left) and the held-out trajectories before (dashed) and after (solid) (right)."""
    import numpy as np

    from htjax.plotting import draw_world, plt
    from htjax.tuning import trajectories

    before = trajectories(problem, res.params_before, heldout)
    after = trajectories(problem, res.params_after, heldout)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw=dict(width_ratios=[1, 1.3]))
    h = res.history
    ax.plot(h["cost"], "k.-", label="training cost (total)")
    for t, v in h["terms"].items():
        part = float(getattr(problem.weights, t)) * v  # the term's contribution to the total
        if np.all(part > 0):
            ax.plot(part, lw=0.8, label=f"{t} (weighted)")
    ax.axvline(res.best_step, color="0.6", ls=":", label="best iterate")
    ax.set_xlabel("Adam step")
    ax.set_ylabel("batch-mean cost")
    ax.set_yscale("log")
    ax.set_title(f"{sc.name}: tuning {', '.join(res.tuned)}")
    ax.legend(fontsize=7)
    draw_world(bx, problem.world, sc.regions)
    for i in range(len(heldout)):
        (line,) = bx.plot(after[i, :, 0], after[i, :, 1], lw=1.2)
        bx.plot(before[i, :, 0], before[i, :, 1], ls="--", lw=0.9, color=line.get_color())
        bx.plot(*heldout[i, :2], marker="*", color=line.get_color(), ms=8)
    g = np.asarray(problem.goal)
    bx.annotate("", xy=g[:2] + 0.3 * np.array([np.cos(g[2]), np.sin(g[2])]), xytext=g[:2],
                arrowprops=dict(arrowstyle="->", color="r", lw=2))
    bx.set_title("held-out poses: before (dashed), after (solid)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
