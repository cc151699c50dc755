"""A prototype, not the engine: spread the workspace boundary round each wall's base *before* the wall is
purged (issue #2's well-conditioned walls). Measures plain descents with and without it.

The engine's purge maps a wall's whole perimeter (2.6 m in ``one_wall``) onto the 0.4 m arc where the wall
crosses the boundary, and the neighbourhood of its faces into a narrow fan above that arc: along a face the
map is compressed ~10x against its stretch across, and plain descents stall in valleys beside the faces.
Here the world is first mapped by a diffeomorphism Ξ of the plane that slides the boundary along itself,

    Ξ: (ϑ, g) ↦ (ϑ + w(g) u(ϑ), g)        (ϑ, g: angle and gauge about the workspace's centre),

w = 1 on and outside the boundary (g ≥ 1), fading to 0 at g = g₁ (C^∞ switch of eq. [1]); u (M harmonics)
makes the boundary's length in Ξ's coordinates proportional to the free boundary's length it stands for (the
correspondence is read from the engine's own purge: free boundary samples, mapped to the star world, sorted
by angle). A wall then becomes a tent whose base is about as long as its perimeter, and its radial purge
(eqs. [17]-[19], β_i evaluated at Ξ⁻¹(q), by Newton on ϑ) squeezes nothing much. The star world is Ξ's image
of the workspace, which Ξ maps onto itself.

Limits (why it is not in the engine): it replaces ``htjax.fields.forest_to_star`` in this process; it takes
only worlds whose obstacles are all walls of depth 1 (their parent, the workspace's outside, is the same set
in Ξ's coordinates); Ξ moves every point of the layer g > g₁, so roots there would need β∘Ξ⁻¹ in the
star→sphere map too; and it works as intended only where a wall is about radial about the workspace's centre
(ϑ then labels a wall's points from base to tip alike). Measured 2026-12-24 (500 starts, seed 5, 3,000 steps
of 2 cm, the tests' protocol):

    one_wall (benchmarks/scenarios): low 45.8% → 100%, high 100% → 100% (g₁ = 0.1 or 0.25; g₁ = 0.6,
                                     where the layer stops below the wall's tip: 45.8%)
    one_wall, other goals (200 starts): (0.4, 0.4) 46.0% → 100%, (1.5, 0.8) next to the wall's left face
                                     46.0% → 47.5% (none from beyond the wall), (0.6, 1.2) 100% → 100%
    two walls, 6 m x 3 m, up from the bottom at x = 2 and down from the top at x = 4 (neither radial about
    the centre): goal (1.0, 0.5) 30.6% → 44.4%, goal (5.3, 2.6) 33.4% → 46.0% (g₁ = 0.1)

Not yet exact, and the gain may lean on that: at full strength the spread slides the bottom side's points
next to the wall (x 1.34-1.78 m in one_wall) round the corner, where rays from p_i do not enter the
workspace, and the wall's purge maps them up to 1.6 cm inside (tests/test_descent.py holds this as a strict
xfail); at 0.5 or 0.75 of u the boundary stays exact to 1e-10 but "low" falls back to 47.5% (200 starts),
and shrinking the wall's support (D = 0.4 or 0.25 m, default 0.8) to keep it off the corner gives 48.5 /
49.5%. Nor does the base's spread alone give the gain: a spread confined to the bottom side (the identity
beyond x = 0.6 and 3.4 m, the 0.4 m base spread to 1.7 or 2.1 m, the boundary exact to 1e-15) leaves "low"
at 47.5%, none from beyond the wall (200 starts). Which part of the full spread does it (the goal's room
squeezed into the corner, the sides moved, or the defect) is the next question.

On one_wall's free points of a 1 cm grid (97,330) the prototype's Φ_{F→S} has no fold and no NaN; the
condition number of its Jacobian is 1.8 / 94 at the median / 99th percentile (the engine's purge: 1.0 /
117): it does not condition the faces' neighbourhood better; what it changes is where the star world's flow
runs. Its descents cost ~13x the engine's (Ξ⁻¹ by 10 Newton steps on 64 harmonics in every purge step).

Read the one_wall figures with care: they were measured at h = 2 cm, where the engine's own failures there are
mostly the step (2-cycles where the valley along the right face turns round the tip's sharp corners). At
h = 5 mm (12,000 steps, the same 60 m of path, 200 starts) the engine alone reaches "low" from 100% and (1.5,
0.8) from 100%; (0.4, 0.4) stays at 47%. In two_walls (benchmarks/scenarios/two_walls.yaml, 100 starts, 5 mm)
the prototype reaches "low" / "far" from 49% / 42%, the engine from 30% / 31% (the same at 2 cm).

    python benchmarks/prespread_prototype.py benchmarks/scenarios/one_wall.yaml --g1 0.1
"""

import argparse
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import htjax.fields as fields
from htjax.descent import descend, free_starts
from htjax.forest import WORKSPACE
from htjax.numerics import safe_unit, smooth_switch
from htjax.scenario import load_scenario
from htjax.squircles import beta_rot, gauge_rot, unrotate
from htjax.transforms._betas import workspace_beta
from htjax.transforms.forest_to_star import (
    forest_to_star,
    kappa_tilde,
    purge_margin,
    purge_switch,
    ray_root,
    slab_distance,
)

RESULTS = os.path.join(os.path.dirname(__file__), "results")


def _rot(rot, v):
    return jnp.stack([rot[0] * v[0] - rot[1] * v[1], rot[1] * v[0] + rot[0] * v[1]])


def _angle_gauge(w, q):
    z = unrotate(w.ws_rot, q - w.ws_center)
    return jnp.arctan2(z[1], z[0]), gauge_rot(q, w.ws_center, w.ws_half, w.ws_rot, w.ws_kappa)


def _point(w, th, g):
    v = jnp.stack([jnp.cos(th), jnp.sin(th)])
    g1 = gauge_rot(w.ws_center + _rot(w.ws_rot, v), w.ws_center, w.ws_half, w.ws_rot, w.ws_kappa)
    return w.ws_center + _rot(w.ws_rot, v * g / g1)


def _boundary(w, center, half, rot, kappa, n):
    ang = jnp.linspace(0.0, 2 * jnp.pi, n, endpoint=False)
    d = jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1)
    g = jax.vmap(lambda v: gauge_rot(center + _rot(rot, v), center, half, rot, kappa))(d)
    pts = center + jax.vmap(lambda v: _rot(rot, v))(d / g[:, None])
    return np.asarray(pts)


def spread_harmonics(w, M: int):
    """u's cosine and sine coefficients (M each), the harmonics' numbers, and the range of Ξ's boundary
    stretch 1 + u' (the free boundary's length per star-world length, read through the engine's purge)."""
    act = np.flatnonzero(np.asarray(w.active))
    def beta_j(q, j):
        return beta_rot(q, w.centers[j], w.half[j], w.rot[j], w.kappa[j])

    beta = jax.jit(jax.vmap(beta_j, (0, None)))

    def outside(P, skip=-1):
        return np.all([np.asarray(beta(jnp.asarray(P), j)) > 0 for j in act if j != skip], axis=0)

    pts, ds = [], []
    B = _boundary(w, w.ws_center, w.ws_half, w.ws_rot, w.ws_kappa, 20000)
    seg = np.linalg.norm(np.roll(B, -1, 0) - B, axis=1)
    keep = outside(B)
    pts.append(B[keep]), ds.append(seg[keep])
    for i in act:
        B = _boundary(w, w.centers[i], w.half[i], w.rot[i], w.kappa[i], 6000)
        seg = np.linalg.norm(np.roll(B, -1, 0) - B, axis=1)
        inside_ws = np.asarray(jax.vmap(lambda q: workspace_beta(w, q))(jnp.asarray(B))) > 0
        keep = inside_ws & outside(B, skip=i)
        pts.append(B[keep]), ds.append(seg[keep])
    P, ds = np.concatenate(pts), np.concatenate(ds)
    S = jax.jit(jax.vmap(lambda q: forest_to_star(w, q)))(jnp.asarray(P))
    th = np.asarray(jax.vmap(lambda q: _angle_gauge(w, q)[0])(S))
    o = np.argsort(th)
    th, ds = th[o], ds[o]
    s = (np.cumsum(ds) - 0.5 * ds) / ds.sum()
    grid = np.linspace(-np.pi, np.pi, 20001)
    Bg = np.asarray(jax.vmap(lambda t: _point(w, t, 1.0))(jnp.asarray(grid)))
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Bg, axis=0), axis=1))])
    u = np.interp(s, arc / arc[-1], grid) - th
    u -= u.mean()
    ug = np.linspace(0.0, 2 * np.pi, 4096, endpoint=False)
    uu = np.interp(ug, np.concatenate([th - 2 * np.pi, th, th + 2 * np.pi]), np.tile(u, 3))
    c = np.fft.rfft(uu)[: M + 1] / len(ug) * np.cos(0.5 * np.pi * np.arange(M + 1) / (M + 1)) ** 2
    k = np.arange(1, M + 1)
    a, b = 2 * c.real[1:], -2 * c.imag[1:]
    tt = np.linspace(-np.pi, np.pi, 20000)
    du = (-a * k * np.sin(k * tt[:, None]) + b * k * np.cos(k * tt[:, None])).sum(1)
    return jnp.asarray(a), jnp.asarray(b), jnp.asarray(k, dtype=float), (1 + du.min(), 1 + du.max())


def spread_purge(w, a, b, k, g1: float):
    """(Ξ, Ξ⁻¹, Φ_{F→S}) of the prototype, each for one point q (2,): Φ_{F→S} = the purges in Ξ's
    coordinates after Ξ."""
    par = np.asarray(w.parent)[np.asarray(w.active)]
    if np.any(par != WORKSPACE):
        raise ValueError("the prototype takes walls of depth 1 only (every obstacle's parent the workspace)")

    def u(th):
        return jnp.sum(a * jnp.cos(k * th) + b * jnp.sin(k * th))

    def weight(g):
        return jnp.where(g >= 1, 1.0, smooth_switch(jnp.clip((g - g1) / (1 - g1), 0.0, 1.0), 1.0))

    def xi(q):
        th, g = _angle_gauge(w, q)
        return _point(w, th + weight(g) * u(th), g)

    def xi_inv(q):
        thp, g = _angle_gauge(w, q)
        wt = weight(g)

        def newton(_, th):
            val, du = jax.jvp(u, (th,), (jnp.ones_like(th),))
            return th - (th + wt * val - thp) / (1 + wt * du)

        return _point(w, jax.lax.fori_loop(0, 10, newton, thp - wt * u(thp)), g)

    def step(world, q, t):
        i = world.order[t]
        q0 = xi_inv(q)
        beta_i = beta_rot(q0, world.centers[i], world.half[i], world.rot[i], world.kappa[i])
        half_sup = world.half[i] + world.support[i]
        beta_sup = beta_rot(q0, world.centers[i], half_sup, world.rot[i], world.kappa[i])
        sigma = purge_switch(world, beta_i, beta_sup, i)
        k_pos = jnp.maximum(kappa_tilde(workspace_beta(world, q), beta_i, purge_margin(world, i)), 0.0)
        p = xi(world.p[i])
        n = safe_unit(q - p)
        t0 = slab_distance(world.ws_center, world.ws_half, world.ws_rot, p, n, True)
        t0 = jax.lax.stop_gradient(jnp.where(jnp.isfinite(t0), t0, 0.0))
        rho = ray_root(t0, p, n, world.ws_center, world.ws_half, world.ws_rot, world.ws_kappa)
        T = p + rho * (1.0 + beta_i * k_pos / (1.0 + k_pos)) * n
        return q + sigma * (T - q)

    def spread_forest_to_star(world, q):
        def body(t, q):
            return jax.lax.cond(world.order_mask[t], lambda q: step(world, q, t), lambda q: q, q)

        return jax.lax.fori_loop(0, world.capacity, body, xi(q))

    return xi, xi_inv, spread_forest_to_star


def install(w, a, b, k, g1: float):
    """Replace ``htjax.fields.forest_to_star`` in this process by the prototype's (returns Ξ and Ξ⁻¹)."""
    xi, xi_inv, f2s = spread_purge(w, a, b, k, g1)
    fields.forest_to_star = f2s
    jax.clear_caches()  # kernels traced with the engine's purge (descend's) must be traced again
    return xi, xi_inv


def reach(world, goal, starts, steps):
    out = descend(world, jnp.asarray(goal), jnp.asarray(starts), n_steps=steps, h=0.02, mode="plain")
    out = np.asarray(out)
    return float(np.mean(np.linalg.norm(out - goal, axis=1) < 0.02))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--g1", type=float, default=0.1, help="the layer's inner gauge (default 0.1)")
    ap.add_argument("--harmonics", type=int, default=64)
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--json", default=os.path.join(RESULTS, "prespread_prototype.json"))
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario)
    w = sc.world
    starts = free_starts(w, args.n, args.seed)
    t0 = time.perf_counter()
    base = {name: reach(w, np.asarray(r.center), starts, args.steps) for name, r in sc.regions.items()}
    a, b, k, (dmin, dmax) = spread_harmonics(w, args.harmonics)
    xi, xi_inv = install(w, a, b, k, args.g1)
    q = jnp.asarray(starts[:64])
    err = float(jnp.max(jnp.abs(jax.vmap(lambda p: xi_inv(xi(p)))(q) - q)))
    spread = {name: reach(w, np.asarray(r.center), starts, args.steps) for name, r in sc.regions.items()}
    rows = [dict(scenario=sc.name, region=n, g1=args.g1, harmonics=args.harmonics, n=args.n, steps=args.steps,
                 seed=args.seed, engine=base[n], prespread=spread[n]) for n in sc.regions]
    wall = time.perf_counter() - t0
    print(f"Ξ's boundary stretch {dmin:.2f}-{dmax:.2f}; |Ξ⁻¹(Ξ(q)) − q| ≤ {err:.1e} m; {wall:.0f} s")
    print(f"{'scenario':10s} {'region':8s} {'engine':>8s} {'prespread':>10s}")
    for r in rows:
        print(f"{r['scenario']:10s} {r['region']:8s} {r['engine']:8.1%} {r['prespread']:10.1%}")
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    with open(args.json, "w") as f:
        json.dump(rows, f, indent=1)
    print(f"json: {args.json}")


if __name__ == "__main__":
    main()
