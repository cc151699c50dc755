"""An upper bound for issue #2's plain descents: the harmonic function of the *true* free space.

The engine's φ_T is harmonic in the model space, and the chain Φ_T is not conformal, so in the workspace its
gradient follows valleys that the chain squeezes (SPEC §2, walls). What would a navigation function that is
harmonic in the workspace itself give? This script solves Laplace's equation on a grid of the free space,

    Δv = 0 on F minus a disk of radius r₀ about the goal,  v = 1 on that disk,  v = 0 on ∂F,

(r₀ = 1 cm, and at least the grid point nearest the goal; v is the harmonic measure of the disk: no interior
extremum, so −ln v has its minimum on the disk and rises to +∞ at every boundary), and runs the tests' plain
normalised descent, q ← q + h ∇v/‖∇v‖ (h capped by the distance to the goal, halved only to stay free), on the
bilinear interpolant, from the tests' random starts. Optionally the engine's plain descents (htjax.descent)
from the same starts, for comparison.

v decays exponentially into rooms behind doors (office, 1 cm grid: ~1e-14 in the far rooms). It is solved for
v itself, which keeps its relative precision there (solving for u = 1 − v rounds u to 1 and stalled 13% of
the descents to p1), and each point's interpolant is formed from exp(ln v − the largest of its cell's four
corners), so that nothing underflows.

    python benchmarks/harmonic_oracle.py office --region p1 d3 --engine
    python benchmarks/harmonic_oracle.py benchmarks/scenarios/two_walls.yaml --h 0.02 0.005

Measured 2026-12-24 (200 starts, seed 5, 3,000 steps of 2 cm, 1 cm grid): see the table in
tests/test_descent.py (plain descents).
"""

import argparse
import json
import os
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from htjax.descent import free_starts
from htjax.scenario import load_scenario

RESULTS = os.path.join(os.path.dirname(__file__), "results")
NEIGHBOURS = ((1, 0), (-1, 0), (0, 1), (0, -1))


def _dirichlet_solve(region, known):
    """Solve the 5-point Laplacian on the cells ``region`` (bool grid) with Dirichlet values ``known`` (grid;
    0 where a neighbour is neither in the region nor given)."""
    ny, nx = region.shape
    idx = -np.ones(region.shape, int)
    idx[region] = np.arange(region.sum())
    i, j = np.nonzero(region)
    k = idx[i, j]
    rows, cols, vals = [k], [k], [np.full(len(k), 4.0)]
    b = np.zeros(len(k))
    for di, dj in NEIGHBOURS:
        i2, j2 = np.clip(i + di, 0, ny - 1), np.clip(j + dj, 0, nx - 1)
        inside = region[i2, j2]
        rows.append(k[inside])
        cols.append(idx[i2, j2][inside])
        vals.append(-np.ones(inside.sum()))
        np.add.at(b, k[~inside], known[i2, j2][~inside])
    coo = (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols)))
    a = sp.csc_matrix(coo, shape=(len(k),) * 2)
    return spl.spsolve(a, b)


def harmonic_log_measure(free, goal):
    """ln v on the grid (−∞ off free space and on free cells cut off from ``goal``): v = 1 on ``goal``, 0 off
    ``free``, harmonic between, by one sparse LU solve for v itself. Solving for u = 1 − v instead rounds u
    to 1 in office's far rooms (v ~ 1e-14 there at a 1 cm grid, 1e-18 at 2 cm), where the descents then stall;
    v keeps its relative precision (the 5-point residual relative to v is ~1e-14 at every cell: the system is
    an M-matrix, its LU has no cancellation)."""
    log_v = np.full(free.shape, -np.inf)
    log_v[goal] = 0.0
    region = free & ~goal
    known = np.where(goal, 1.0, 0.0)
    vals = np.zeros(free.shape)
    vals[region] = _dirichlet_solve(region, known)
    reached = region & (vals > 0)  # exactly 0: no path to the goal (a cut-off pocket)
    log_v[reached] = np.log(vals[reached])
    return log_v


class Oracle:
    """The grid harmonic measure of a scenario's goal disk and its plain descents."""

    def __init__(self, world, goal, res=0.01, goal_radius=0.01):
        self.world, self.goal, self.res = world, np.asarray(goal, float), res
        ws = world.workspace()
        self.lo = np.asarray(ws.center) - np.asarray(ws.half)
        hi = np.asarray(ws.center) + np.asarray(ws.half)
        xs = np.arange(self.lo[0], hi[0] + res / 2, res)
        ys = np.arange(self.lo[1], hi[1] + res / 2, res)
        x, y = np.meshgrid(xs, ys)
        free = world.is_free_np(np.stack([x.ravel(), y.ravel()], 1)).reshape(x.shape)
        d2 = (x - goal[0]) ** 2 + (y - goal[1]) ** 2
        goal_disk = (d2 < goal_radius**2) | (d2 == d2.min())  # at least the goal's nearest grid point
        t0 = time.perf_counter()
        self.log_v = harmonic_log_measure(free, goal_disk)
        self.solve_s = time.perf_counter() - t0
        self.free, self.free_cells = free, int(free.sum())

    def ascent_direction(self, q):
        """∇v/‖∇v‖ of the bilinear interpolant of v·exp(−ln v_max) over each point's cell (B, 2)."""
        ny, nx = self.log_v.shape
        fx, fy = (q[:, 0] - self.lo[0]) / self.res, (q[:, 1] - self.lo[1]) / self.res
        j = np.clip(np.floor(fx).astype(int), 0, nx - 2)
        i = np.clip(np.floor(fy).astype(int), 0, ny - 2)
        tx, ty = fx - j, fy - i
        lv = self.log_v
        corners = np.stack([lv[i, j], lv[i, j + 1], lv[i + 1, j], lv[i + 1, j + 1]])
        ref = np.max(corners, axis=0)
        v00, v10, v01, v11 = np.exp(corners - np.where(np.isfinite(ref), ref, 0.0))
        gx = (v10 - v00) * (1 - ty) + (v11 - v01) * ty
        gy = (v01 - v00) * (1 - tx) + (v11 - v10) * tx
        g = np.stack([gx, gy], 1)
        return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-300)

    def descend(self, starts, n_steps=3000, h=0.02):
        q = np.array(starts, float)
        for _ in range(n_steps):
            d = self.ascent_direction(q)
            step = np.minimum(h, np.linalg.norm(q - self.goal, axis=1, keepdims=True))
            moved = np.zeros(len(q), bool)
            for _ in range(30):  # halve only while the step would leave free space (htjax.descent)
                cand = q + step * d
                ok = self.world.is_free_np(cand) & ~moved
                q = np.where(ok[:, None], cand, q)
                moved |= ok
                if moved.all():
                    break
                step = np.where(moved[:, None], step, step / 2)
        return q


def cell_centres(world, q_goal, res):
    """((lo, hi), (x, y), pts, free) of a grid of spacing res over the workspace's box: its corners, its axes,
    its cell centres pts (ny·nx, 2) and which of them are free and more than 2 res from the goal."""
    ws = world.workspace()
    lo, hi = np.asarray(ws.center) - np.asarray(ws.half), np.asarray(ws.center) + np.asarray(ws.half)
    x, y = np.arange(lo[0] + res / 2, hi[0], res), np.arange(lo[1] + res / 2, hi[1], res)
    pts = np.stack(np.meshgrid(x, y), -1).reshape(-1, 2)
    return (lo, hi), (x, y), pts, world.is_free_np(pts) & (np.linalg.norm(pts - q_goal, axis=1) > 2 * res)


def direction_error_figure(path, sc, region, oracle, res=0.02):
    """Where the engine's descent direction −∇φ_T departs from the oracle's ∇v: the angle between them on the
    free points of a grid (degrees), the scenario drawn over it; returns the median and 90th percentile."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import htjax
    from htjax.plotting import draw_world

    (lo, hi), (x, y), pts, free = cell_centres(sc.world, oracle.goal, res)
    grad = np.asarray(htjax.gradient(sc.world, oracle.goal, pts[free]))
    d_eng = -grad / np.maximum(np.linalg.norm(grad, axis=1, keepdims=True), 1e-300)
    cos = np.clip(np.sum(d_eng * oracle.ascent_direction(pts[free]), axis=1), -1.0, 1.0)
    angle = np.full(len(pts), np.nan)
    angle[free] = np.degrees(np.arccos(cos))
    fig, ax = plt.subplots(figsize=(9, 9 * (hi[1] - lo[1]) / (hi[0] - lo[0]) + 0.6))
    im = ax.imshow(angle.reshape(len(y), len(x)), origin="lower", extent=(lo[0], hi[0], lo[1], hi[1]),
                   cmap="magma", vmin=0, vmax=180)
    draw_world(ax, sc.world, sc.regions)
    ax.plot(*oracle.goal, "c*", ms=14)
    fig.colorbar(im, ax=ax, label="angle between −∇φ_T and the harmonic oracle's ∇v [deg]", shrink=0.8)
    ax.set_title(f"{sc.name}, goal {region}: engine vs harmonic oracle descent directions")
    ax.set_aspect("equal")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return float(np.nanmedian(angle)), float(np.nanpercentile(angle, 90))


def engine_ends(world, goal, starts, n_steps, h):
    import jax.numpy as jnp

    from htjax.descent import descend

    ends = descend(world, jnp.asarray(goal), jnp.asarray(starts), n_steps=n_steps, h=h, mode="plain")
    return np.asarray(ends)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", help="a built-in scenario's name or a scenario file")
    ap.add_argument("--region", nargs="+", default=None, help="goal regions (default: the first)")
    ap.add_argument("--n", type=int, default=200, help="random free starts (seed --seed)")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--h", type=float, nargs="+", default=[0.02], help="step lengths [m]")
    ap.add_argument("--steps", type=int, default=3000, help="steps at h = 2 cm (× 0.02/h for other h)")
    ap.add_argument("--res", type=float, default=0.01, help="grid spacing [m]")
    ap.add_argument("--engine", action="store_true", help="also run the engine's plain descents")
    ap.add_argument("--figure", default=None, help="PNG of the engine's direction error (first region)")
    ap.add_argument("--out", default=os.path.join(RESULTS, "harmonic_oracle.json"))
    args = ap.parse_args(argv)
    for name, v in (("n", args.n), ("steps", args.steps)):
        if v < 1:
            ap.error(f"--{name} must be ≥ 1, got {v}")
    if args.res <= 0 or min(args.h) <= 0:
        ap.error(f"--res and --h must be > 0, got --res {args.res} --h {args.h}")
    sc = load_scenario(args.scenario)
    regions = args.region or [next(iter(sc.regions))]
    for r in regions:
        if r not in sc.regions:
            ap.error(f"--region {r!r} is not a region of {sc.name} ({', '.join(sc.regions)})")
    starts = free_starts(sc.world, args.n, args.seed)
    rows = []
    header = ("scenario", "goal", "h [m]", "steps", "oracle", "engine", "solve [s]")
    print("{:<12} {:<6} {:>7} {:>6} {:>8} {:>8} {:>10}".format(*header))
    for r in regions:
        goal = np.asarray(sc.regions[r].center)
        oracle = Oracle(sc.world, goal, res=args.res)
        for h in args.h:
            n_steps = int(round(args.steps * 0.02 / h))
            reach = float(np.mean(np.linalg.norm(oracle.descend(starts, n_steps, h) - goal, axis=1) < 0.02))
            eng = None
            if args.engine:
                ends = engine_ends(sc.world, goal, starts, n_steps, h)
                eng = float(np.mean(np.linalg.norm(ends - goal, axis=1) < 0.02))
            rows.append(dict(scenario=sc.name, region=r, h=h, steps=n_steps, starts=args.n, seed=args.seed,
                             res=args.res, oracle=reach, engine=eng, solve_s=oracle.solve_s,
                             free_cells=oracle.free_cells))
            eng_s = "-" if eng is None else f"{eng:.1%}"
            solve = oracle.solve_s
            cells = (sc.name, r, f"{h:.3f}", n_steps, f"{reach:.1%}", eng_s, f"{solve:.1f}")
            print("{:<12} {:<6} {:>7} {:>6} {:>8} {:>8} {:>10}".format(*cells), flush=True)
        if args.figure and r == regions[0]:
            med, p90 = direction_error_figure(args.figure, sc, r, oracle)
            rows[-1].update(angle_median_deg=med, angle_p90_deg=p90)
            print(f"direction error (engine vs oracle): median {med:.1f}°, 90th percentile {p90:.1f}°")
            print(f"wrote {args.figure}")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(rows, f, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
