"""Which stage of the chain Φ_T makes plain descents hard? A diagnostic for issue #2, not a speed goal.

On the free points of a grid (spacing ``--res``) it takes each stage's Jacobian by autodiff, for
Φ_T = Ψ ∘ Φ_{M→P̄} ∘ Φ_{S→M} ∘ Φ_{F→S} (eq. [9]), and reports per stage:

* the condition number σ₁/σ₂ of the stage's Jacobian J_k (median, 90th and 99th percentiles, share > 10);
* its *tilt*: the angle between J_kᵀ u and J_k⁻¹ u, where u is the gradient of φ_P ∘ (the later stages) at the
  stage's output. Plain descent moves along the first, the model-space flow along the second; a stage whose
  anisotropy lines up with the potential's gradient (Ψ's radial stretch under a radial far field) tilts
  nothing however large its condition number.

For the whole chain: its condition number and the angle between the plain direction −∇φ_T and the model
flow −J⁻¹∇φ_P; with ``--oracle``, also the angle of each to the descent direction of a function harmonic in
the workspace itself (benchmarks/harmonic_oracle.py), which reaches every built-in goal from 100% of starts.

    python benchmarks/chain_conditioning.py office --region p1 --oracle
    python benchmarks/chain_conditioning.py cluttered --K 30

Measured 2026-12-24 (2 cm grid, no override): office p1: purge cond median 1.0, p90 20, p99 533, tilt > 45°
on 26% of the free points; Ψ cond 3.0 / 24 / 527, tilt > 45° on 35%; star→sphere 1.5 / 4.5 / 19, 9%; the
chain 8.5 / 480 / 34,782; plain vs model median 60°; model vs oracle 96°, plain vs oracle 116°. cluttered
d1: purge 1.0 / 2.6 / 18 (8%), Ψ 2.6 / 11 / 105 (37%).
"""

import argparse
import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from htjax.fields import goal_frame, goal_star, harmonic_log_potential
from htjax.scenario import load_scenario
from htjax.transforms import forest_to_star, point_to_unbounded
from htjax.transforms.sphere_to_point import sphere_to_point_stars_only
from htjax.transforms.star_to_sphere import star_to_sphere_stars_only

RESULTS = os.path.join(os.path.dirname(__file__), "results")
STAGES = ("purge", "star→sphere", "sphere→point", "Ψ")


def stage_maps(world, q_goal):
    """The four stages of Φ_T for one point (the goal's frame fixed), and φ_P's (P_G, α)."""
    g_star = goal_star(world, q_goal)
    x_goal, alpha = goal_frame(world, q_goal, g_star)
    maps = (
        lambda q: forest_to_star(world, q),
        lambda q: star_to_sphere_stars_only(world, q, g_star),
        lambda q: sphere_to_point_stars_only(world, q),
        lambda q: point_to_unbounded(world, q, alpha),
    )
    return maps, x_goal, alpha


def _angle(a, b):
    c = jnp.dot(a, b) / jnp.maximum(jnp.linalg.norm(a) * jnp.linalg.norm(b), 1e-300)
    return jnp.degrees(jnp.arccos(jnp.clip(c, -1.0, 1.0)))


def _cond(J):
    s = jnp.linalg.svd(J, compute_uv=False)
    return s[0] / jnp.maximum(s[1], 1e-300)


def point_report(world, q_goal, q):
    """(per-stage condition numbers (4,), per-stage tilts (4,) [deg], the chain's condition number, the plain
    direction (2,), the model flow's direction (2,), the chain's Jacobian and the product of the stages')."""
    maps, x_goal, alpha = stage_maps(world, q_goal)

    def potential_after(k):
        def f(p):
            return harmonic_log_potential(world, compose(maps[k:], p), x_goal, alpha)

        return f

    conds, tilts, Js = [], [], []
    p = q
    for k, m in enumerate(maps):
        J = jax.jacfwd(m)(p)
        p_next = m(p)
        u = jax.grad(potential_after(k + 1))(p_next)
        conds.append(_cond(J))
        tilts.append(_angle(J.T @ u, jnp.linalg.solve(J, u)))
        Js.append(J)
        p = p_next
    J_chain = jax.jacfwd(lambda r: compose(maps, r))(q)
    u = jax.grad(potential_after(4))(p)
    product = Js[3] @ Js[2] @ Js[1] @ Js[0]
    return (jnp.stack(conds), jnp.stack(tilts), _cond(J_chain), -(J_chain.T @ u),
            -jnp.linalg.solve(J_chain, u), J_chain, product)


def compose(maps, q):
    """The stages applied in turn: Φ_T(q)."""
    for m in maps:
        q = m(q)
    return q


def harmonic_oracle():
    """benchmarks/harmonic_oracle.py as a module (loaded by path: this script runs from anywhere)."""
    import importlib.util

    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "harmonic_oracle.py")
    spec = importlib.util.spec_from_file_location("harmonic_oracle", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def free_grid(world, q_goal, res):
    """The free cell centres of a grid of spacing res, less those within 2 res of the goal
    (harmonic_oracle.cell_centres)."""
    _, _, pts, free = harmonic_oracle().cell_centres(world, q_goal, res)
    return pts[free]


def report(world, q_goal, pts, oracle=None):
    """The summary dict over the points pts (n, 2) (see the module docstring)."""
    g = jnp.asarray(q_goal)
    f = jax.jit(lambda q: point_report(world, g, q)[:5])
    rows = jax.lax.map(f, jnp.asarray(pts), batch_size=256)
    conds, tilts, chain, plain, model = (np.asarray(a) for a in rows)
    pct = lambda a: [float(v) for v in np.nanpercentile(a, [50, 90, 99])]  # noqa: E731
    unit = lambda d: d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)  # noqa: E731
    ang = lambda a, b: np.degrees(np.arccos(np.clip(np.sum(unit(a) * unit(b), 1), -1, 1)))  # noqa: E731
    out = {"points": len(pts), "stages": {}}
    for k, name in enumerate(STAGES):
        c, t = conds[:, k], tilts[:, k]
        out["stages"][name] = dict(cond=pct(c), cond_share_over_10=float(np.mean(c > 10)),
                                   tilt_deg=pct(t), tilt_share_over_45=float(np.mean(t > 45)))
    out["chain_cond"] = pct(chain)
    out["plain_vs_model_deg"] = pct(ang(plain, model))
    if oracle is not None:
        d = oracle.ascent_direction(pts)
        out["model_vs_oracle_deg"] = pct(ang(model, d))
        out["plain_vs_oracle_deg"] = pct(ang(plain, d))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", help="a built-in scenario's name or a scenario file")
    ap.add_argument("--region", default=None, help="the goal region (default: the first)")
    ap.add_argument("--res", type=float, default=0.02, help="grid spacing [m] (default 0.02)")
    ap.add_argument("--K", type=float, default=None, help="override the world's K")
    ap.add_argument("--recentre", action="store_true", help="World.build(recentre=True)")
    ap.add_argument("--oracle", action="store_true", help="also compare with benchmarks/harmonic_oracle.py")
    ap.add_argument("--out", default=os.path.join(RESULTS, "chain_conditioning.json"))
    args = ap.parse_args(argv)
    if args.res <= 0:
        ap.error(f"--res must be > 0, got {args.res}")
    sc = load_scenario(args.scenario)
    region = args.region or next(iter(sc.regions))
    if region not in sc.regions:
        ap.error(f"--region {region!r} is not a region of {sc.name} ({', '.join(sc.regions)})")
    overrides = {k: v for k, v in (("K", args.K), ("recentre", args.recentre or None)) if v is not None}
    world = sc.build_world(**overrides)
    goal = np.asarray(sc.regions[region].center)
    oracle = None
    if args.oracle:
        oracle = harmonic_oracle().Oracle(world, goal)
    res = report(world, goal, free_grid(world, goal, args.res), oracle)
    res.update(scenario=sc.name, region=region, res=args.res, K=float(world.K), recentre=bool(world.recentre))
    print(f"{sc.name}, goal {region}, K = {float(world.K):g}, {res['points']} free points ({args.res} m)")
    header = ("stage", "cond p50", "p90", "p99", ">10", "tilt p50", "p90", ">45°")
    print("{:<14} {:>9} {:>8} {:>9} {:>6} {:>9} {:>6} {:>6}".format(*header))
    for name, s in res["stages"].items():
        c, t = s["cond"], s["tilt_deg"]
        print(f"{name:<14} {c[0]:>9.2f} {c[1]:>8.1f} {c[2]:>9.0f} {s['cond_share_over_10']:>6.2f} "
              f"{t[0]:>9.1f} {t[1]:>6.1f} {s['tilt_share_over_45']:>6.2f}")
    c = res["chain_cond"]
    print(f"{'chain':<14} {c[0]:>9.2f} {c[1]:>8.1f} {c[2]:>9.0f}")
    print(f"plain vs model flow: median {res['plain_vs_model_deg'][0]:.1f}°")
    if oracle is not None:
        print(f"model vs oracle: median {res['model_vs_oracle_deg'][0]:.1f}°; "
              f"plain vs oracle: median {res['plain_vs_oracle_deg'][0]:.1f}°")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
