"""Each map does what SPEC §2–§4 says: purging takes every leaf boundary onto its tree's root (or the
workspace boundary for walls); star→sphere takes each star boundary onto its disk; det J > 0."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import DEEP_FOREST_SEEDS, SCENARIOS, deep_forest, free_samples, goal_of, two_walls

from htjax.fields import model_map
from htjax.forest import ROOT, WORKSPACE
from htjax.shapes import beta_np
from htjax.transforms import forest_to_star, star_to_sphere
from htjax.transforms.forest_to_star import forest_to_star_batch

_purge = jax.jit(jax.vmap(forest_to_star, in_axes=(None, 0)))
_s2s = jax.jit(jax.vmap(star_to_sphere, in_axes=(None, 0, None)))
_jac = jax.jit(jax.vmap(jax.jacfwd(model_map, argnums=1), in_axes=(None, 0, None)))
_s2s_jac = jax.jit(jax.vmap(jax.jacfwd(star_to_sphere, argnums=1), in_axes=(None, 0, None)))


def _root_of(parent, i):
    while parent[i] >= 0:
        i = parent[i]
    return i


DEEP = [f"deep-{s}" for s in DEEP_FOREST_SEEDS]  # conftest.deep_forest: 31 obstacles, depth 4


def _world(scenarios, name):
    """A built-in scenario's world, or (``deep-SEED``) the world of conftest.deep_forest(SEED)."""
    return deep_forest(int(name[5:]))[0] if name.startswith("deep-") else scenarios[name].world


@pytest.mark.parametrize("name", ["office", "cluttered", *DEEP])
def test_purging_maps_leaf_boundaries_onto_the_root(scenarios, name):
    """Every leaf's free boundary goes onto its root's boundary (the workspace's for a wall tree), to
    β < 1e-9 after all the levels above it: in office, cluttered (depth 4) and two random forests of 31
    obstacles and depth 4."""
    w = _world(scenarios, name)
    parent = np.asarray(w.parent)
    obs = w.obstacles()
    ws = w.workspace()
    checked = 0
    for i in range(w.n_obstacles):
        if parent[i] == ROOT:
            continue
        b = obs[i].boundary(64)
        # free part of the leaf's boundary: outside every other obstacle and inside the workspace
        others = [o for j, o in enumerate(obs) if j != i]
        keep = beta_np(b, ws) < -1e-3
        for o in others:
            keep &= beta_np(b, o) > 1e-3
        if not keep.any():
            continue
        img = np.asarray(_purge(w, jnp.asarray(b[keep])))
        r = _root_of(parent, i)
        if parent[i] == WORKSPACE or parent[r] == WORKSPACE:
            target = np.abs(beta_np(img, ws))
        else:
            target = np.abs(beta_np(img, obs[r]))
        # Every level: the compact switch is exactly 1 on a leaf's boundary and exactly 0 on every boundary
        # purged later, so no residual of a deeper level is left for the next one to amplify.
        assert target.max() < 1e-9, f"leaf {i}: image off the root boundary by β = {target.max():.2e}"
        checked += 1
    assert checked >= 8


@pytest.mark.parametrize("name", SCENARIOS)
def test_star_to_sphere_maps_star_boundaries_onto_disks(scenarios, name):
    sc = scenarios[name]
    w = sc.world
    parent = np.asarray(w.parent)
    obs = w.obstacles()
    g = jnp.asarray(goal_of(sc))
    for i in np.flatnonzero(parent[: w.n_obstacles] == ROOT):
        b = obs[i].boundary(48)
        img = np.asarray(_s2s(w, jnp.asarray(b), g))
        r = np.linalg.norm(img - np.asarray(w.centers)[i], axis=1)
        np.testing.assert_allclose(r, float(np.asarray(w.sphere_radius)[i]), rtol=1e-9)
    wb = w.workspace().boundary(64)
    img = np.asarray(_s2s(w, jnp.asarray(wb), g))
    np.testing.assert_allclose(np.linalg.norm(img - np.asarray(w.ws_center), axis=1), float(w.rho0),
                               rtol=1e-9)


def _near_faces(w, per: int = 100, offsets=(1e-3, 3e-3, 1e-2)) -> np.ndarray:
    """Free points at the given distances off every obstacle's boundary (along the centre ray), where the
    switches of the chain change fastest."""
    pts = []
    for o in w.obstacles():
        b = o.boundary(per)
        n = (b - np.asarray(o.center)) / np.linalg.norm(b - np.asarray(o.center), axis=1, keepdims=True)
        pts += [b + d * n for d in offsets]
    pts = np.concatenate(pts)
    return pts[np.asarray(w.is_free_np(pts))]


# No known folds: the one in cluttered (a band along obstacle 18's boundary for goal d3, det J down to −3.6)
# went with the squared star product in the workspace switch
# (htjax.transforms.star_to_sphere.workspace_logit).
FOLDS: dict[str, str] = {}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(reason=FOLDS[n], strict=True))
                                  if n in FOLDS else n for n in SCENARIOS])
def test_chain_jacobian_has_positive_determinant(scenarios, name):
    """det ∂Φ_T/∂q > 0 at random free points and at points 1 mm–1 cm off every obstacle, for every region as
    the goal (a fold there is a spurious critical region of φ_T)."""
    sc = scenarios[name]
    w = sc.world
    q = jnp.asarray(np.concatenate([free_samples(w, 1000, seed=7), _near_faces(w)]))
    folded = {}
    for r in sc.regions.values():
        det = np.linalg.det(np.asarray(_jac(w, q, jnp.asarray(r.center))))
        assert np.all(np.isfinite(det)), r.name
        folded[r.name] = int(np.sum(det <= 0))
    assert not any(folded.values()), f"folded samples per goal: {folded}"


@pytest.mark.parametrize("seed", DEEP_FOREST_SEEDS)
def test_chain_jacobian_has_positive_determinant_in_deep_forests(seed):
    """det ∂Φ_T/∂q > 0 (and finite) at 1,000 random free points and 1 mm–1 cm off every obstacle of a random
    forest of 31 obstacles and depth 4 (conftest.deep_forest), for its goal."""
    w, g = deep_forest(seed)
    q = jnp.asarray(np.concatenate([free_samples(w, 1000, seed=7), _near_faces(w)]))
    det = np.linalg.det(np.asarray(_jac(w, q, jnp.asarray(g))))
    assert np.all(np.isfinite(det))
    assert np.all(det > 0), f"{int(np.sum(det <= 0))} folded samples, det J down to {det.min():.3g}"


@pytest.mark.parametrize("name", ["office", "cluttered"])
def test_purging_leaves_the_other_boundaries_in_place(scenarios, name):
    """The compact switch is exactly 0 outside each leaf's support, and κ̃ = 0 on the parent's boundary inside
    it: the star obstacles' boundaries and the free part of the workspace boundary do not move (walls purge
    into the workspace boundary, so its points move along it at most by round-off of the Newton ray
    length)."""
    sc = scenarios[name]
    w = sc.world
    parent = np.asarray(w.parent)
    obs = w.obstacles()
    pts = []
    for i in np.flatnonzero(parent[: w.n_obstacles] == ROOT):
        b = obs[i].boundary(128)
        free = np.ones(len(b), bool)
        for j, o in enumerate(obs):
            if j != i:
                free &= beta_np(b, o) > 1e-3
        pts.append(b[free])
    wb = w.workspace().boundary(512)
    free = np.ones(len(wb), bool)
    for o in obs:
        free &= beta_np(wb, o) > 1e-3
    pts.append(wb[free])
    pts = np.concatenate(pts)
    img = np.asarray(_purge(w, jnp.asarray(pts)))
    assert np.abs(img - pts).max() < 1e-9, f"moved by up to {np.abs(img - pts).max():.2e} m"


_purge_jac = jax.jit(jax.vmap(jax.jacfwd(lambda w, q: forest_to_star(w, q), argnums=1), in_axes=(None, 0)))
_purge_hess_dir = jax.jit(jax.vmap(
    lambda w, q, v: jax.jvp(lambda p: jax.jacfwd(lambda r: forest_to_star(w, r))(p), (q,), (v,))[1],
    in_axes=(None, 0, None)))


def test_purge_second_derivatives_match_differences_of_the_jacobian():
    """The controller's J_Υ differentiates ∇φ, so the purge's second derivatives must be right too: the parent
    ray length's derivatives come from the implicit function theorem at the Newton root (ray_root's custom
    JVP). Forward-over-forward mode against central differences of the Jacobian (h = 1e-6) at 256 free office
    points; differentiating through the last Newton step instead was off by up to 3% (2.5 of 77)."""
    import htjax

    w = htjax.load_scenario("office").world
    q = jnp.asarray(free_samples(w, 256, seed=3))
    v = jnp.array([0.6, 0.8])
    h = 1e-6
    fd = (np.asarray(_purge_jac(w, q + h * v)) - np.asarray(_purge_jac(w, q - h * v))) / (2 * h)
    ad = np.asarray(_purge_hess_dir(w, q, v))
    scale = np.maximum(np.abs(fd).reshape(len(q), -1).max(axis=1), 1.0)
    err = np.abs(ad - fd).reshape(len(q), -1).max(axis=1) / scale
    assert np.all(np.isfinite(ad))
    assert err.max() < 1e-4, f"worst relative error {err.max():.2e} at {np.asarray(q)[err.argmax()]}"


_purge_batch = jax.jit(forest_to_star_batch)
_purge_batch_jac = jax.jit(lambda w, q: jax.vmap(lambda v: jax.jvp(lambda p: forest_to_star_batch(w, p),
                                                                   (q,), (v,))[1])(
    jnp.broadcast_to(jnp.eye(2)[:, None, :], (2,) + q.shape)))


@pytest.mark.parametrize("name", ["office", "cluttered"])
def test_batched_purge_equals_the_pointwise_purge(scenarios, name):
    """forest_to_star_batch (whole-batch skips of leaves whose support no point meets) against the
    point-by-point purge: values and Jacobians, on a spatially coherent tile (most leaves skipped) and a
    scattered one (none)."""
    w = scenarios[name].world
    q = free_samples(w, 512, seed=3)
    tight = q[np.argsort(np.linalg.norm(q - q[0], axis=1))[:64]]  # the 64 points nearest one point
    for pts in (jnp.asarray(tight), jnp.asarray(q[:64])):
        np.testing.assert_allclose(np.asarray(_purge_batch(w, pts)), np.asarray(_purge(w, pts)), rtol=0,
                                   atol=1e-12)
        jac = np.moveaxis(np.asarray(_purge_batch_jac(w, pts)), 0, -1)  # (m, 2 outputs, 2 inputs)
        np.testing.assert_allclose(jac, np.asarray(_purge_jac(w, pts)), rtol=1e-10, atol=1e-12)
    # a tile none of whose points lies in a leaf's support: the batched purge is exactly the identity
    from htjax.transforms.forest_to_star import support_beta

    leaves = np.asarray(w.order)[np.asarray(w.order_mask)]
    betas = np.asarray(jax.vmap(lambda p: jax.vmap(lambda i: support_beta(w, p, i))(jnp.asarray(leaves)))(
        jnp.asarray(q)))
    outside = q[np.all(betas >= 0, axis=1)][:16]
    assert len(outside) == 16
    np.testing.assert_array_equal(np.asarray(_purge_batch(w, jnp.asarray(outside))), outside)


def test_support_radius_holds_every_leaf_support(scenarios):
    """forest_to_star_batch skips a leaf's exact support test when the batch's bounding box misses the circle
    of support_radius about c_i: that circle holds the support (dense samples of its boundary, every leaf of
    every built-in scenario), and it is not loose by more than the squircle's rounded corners."""
    from htjax.shapes import Squircle, boundary_points_np
    from htjax.transforms.forest_to_star import support_radius

    for name in SCENARIOS:
        w = scenarios[name].world
        for i in np.asarray(w.order)[np.asarray(w.order_mask)]:
            half = np.asarray(w.half[i]) + float(w.support[i])
            theta = float(np.arctan2(w.rot[i, 1], w.rot[i, 0]))
            sup = Squircle(center=tuple(np.asarray(w.centers[i])), size=tuple(2 * half), theta=theta,
                           s=float(w.kappa[i]))
            far = np.max(np.linalg.norm(boundary_points_np(sup, 4096) - np.asarray(w.centers[i]), axis=1))
            r = float(support_radius(w, int(i)))
            assert far <= r * (1 + 1e-12) and far >= 0.7 * r, (name, int(i), far, r)


@jax.jit
def _parent_ray_residuals(w, q, i):
    """|g_{i*}(p_i + ρ_{i*} n̂) − 1| (the Newton root's residual) at the points q (m, 2) inside leaf slot i's
    purge support, and NaN at the others."""
    from htjax.squircles import gauge_rot
    from htjax.transforms.forest_to_star import parent_ray_length, parent_shape, support_beta

    par = w.parent[i]
    wall, ps = par == WORKSPACE, jnp.maximum(par, 0)
    shape = parent_shape(w, ps, wall)

    def one(x):
        n = (x - w.p[i]) / jnp.linalg.norm(x - w.p[i])
        res = jnp.abs(gauge_rot(w.p[i] + parent_ray_length(w, ps, wall, w.p[i], n) * n, *shape) - 1.0)
        return jnp.where(support_beta(w, x, i) < 0, res, jnp.nan)

    return jax.vmap(one)(q)


def test_parent_ray_lengths_are_exact_to_round_off(scenarios):
    """ρ_{i*} (N_NEWTON Newton steps from the rectangle's exit or entry distance) puts p_i + ρ_{i*} n̂ on the
    parent's boundary to 1e-12 (the gauge's residual) at free points of every leaf's support, in office (κ =
    0.99: the rectangle overshoots most past the sharp corners), cluttered and a random forest of rounder
    squircles. With 4 steps the worst residuals were 1e-9 (office) and 1e-8 (the forest)."""
    from htjax.generate import random_forest
    from htjax.world import World

    ws, obs = random_forest(111, 8, 2, (4.0, 4.0), gap=0.3)
    for w in (scenarios["office"].world, scenarios["cluttered"].world, World.build(ws, obs)):
        q = jnp.asarray(free_samples(w, 20000, seed=1))
        res = np.concatenate([np.asarray(_parent_ray_residuals(w, q, jnp.asarray(i)))
                              for i in np.asarray(w.order)[np.asarray(w.order_mask)]])
        assert np.sum(np.isfinite(res)) > 2000
        assert np.nanmax(res) < 1e-12, np.nanmax(res)


@pytest.mark.parametrize("name", ["office", "hardware"])
def test_stars_only_maps_equal_the_masked_maps(scenarios, name):
    """star→sphere and sphere→point over the star slots only (loops with lax.cond, used by the grid kernels)
    against the masked vector forms over every slot: values and Jacobians at free star-world points."""
    from htjax.fields import goal_star
    from htjax.transforms import sphere_to_point
    from htjax.transforms.sphere_to_point import sphere_to_point_stars_only
    from htjax.transforms.star_to_sphere import star_to_sphere_stars_only

    sc = scenarios[name]
    w = sc.world
    g_star = goal_star(w, jnp.asarray(goal_of(sc)))
    q = _purge(w, jnp.asarray(free_samples(w, 200, seed=4)))
    for masked, sparse, args in ((star_to_sphere, star_to_sphere_stars_only, (g_star,)),
                                 (sphere_to_point, sphere_to_point_stars_only, ())):
        both = [jax.jit(jax.vmap(lambda p, f=f, a=args: (f(w, p, *a), jax.jacfwd(f, argnums=1)(w, p, *a))))
                for f in (masked, sparse)]
        (v0, j0), (v1, j1) = (f(q) for f in both)
        np.testing.assert_allclose(np.asarray(v1), np.asarray(v0), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(np.asarray(j1), np.asarray(j0), rtol=1e-10, atol=1e-12)


def test_no_fold_between_a_star_and_the_outer_boundary(scenarios):
    """Star→sphere in cluttered's star world, in the 0.25 m between obstacle 18 and the outer boundary, for
    goal d3: det J > 0 on a 5 mm grid (3,153 free points). With the workspace switch of the other stars' form
    (the star product not squared) 159 of them folded, det J down to −3.6: σ₀'s slope at the star's
    boundary times the workspace displacement (htjax.transforms.star_to_sphere.workspace_logit)."""
    from htjax.fields import goal_star

    sc = scenarios["cluttered"]
    w = sc.world
    X, Y = np.meshgrid(np.linspace(1.0, 1.5, 101), np.linspace(4.2, 4.6, 81))
    pts = np.stack([X.ravel(), Y.ravel()], 1)
    obs, parent = w.obstacles(), np.asarray(w.parent)
    free = np.ones(len(pts), bool)
    for i, o in enumerate(obs):
        if parent[i] == ROOT:
            free &= beta_np(pts, o) > 0
    g_star = goal_star(w, jnp.asarray(sc.regions["d3"].center))
    J = _s2s_jac(w, jnp.asarray(pts[free]), g_star)
    det = np.linalg.det(np.asarray(J))
    assert free.sum() > 3000
    assert np.all(det > 0), f"{np.sum(det <= 0)} of {free.sum()} folded, min det {det.min():.3g}"


def test_disk_recentre_is_a_conformal_automorphism_of_the_disk():
    """M_α (htjax.transforms.sphere_to_point.disk_recentre): takes c₀ + ρ₀α to c₀, the disk's circle onto
    itself and its inside into the disk, is conformal (J Jᵀ = s² I, det J > 0), M_{−α} inverts it, α = 0
    leaves its input bit for bit; a recentred world's Ψ reads M_α(x), a world without ``recentre`` has no
    α."""
    from htjax.fields import goal_star, model_alpha
    from htjax.transforms.sphere_to_point import disk_recentre, point_to_unbounded

    sc, w = two_walls(True)
    c0, rho0 = np.asarray(w.ws_center), float(w.rho0)
    rng = np.random.default_rng(0)
    t = rng.uniform(0, 2 * np.pi, 64)
    circle = c0 + rho0 * np.stack([np.cos(t), np.sin(t)], 1)
    radii = rho0 * np.sqrt(rng.uniform(0, 0.999, 64))[:, None]
    inside = c0 + radii * np.stack([np.cos(t[::-1]), np.sin(t[::-1])], 1)
    m = jax.jit(jax.vmap(lambda x, a: disk_recentre(w, x, a), in_axes=(0, None)))
    jac = jax.jit(jax.vmap(jax.jacfwd(lambda x, a: disk_recentre(w, x, a)), in_axes=(0, None)))
    for alpha in (np.array([0.3, -0.2]), np.array([-0.85, 0.4]), np.array([0.0, 0.97])):
        a = jnp.asarray(alpha)
        centre = np.asarray(m(jnp.asarray((c0 + rho0 * alpha)[None]), a))[0]
        np.testing.assert_allclose(centre, c0, atol=1e-12)
        on_circle = np.linalg.norm(np.asarray(m(jnp.asarray(circle), a)) - c0, axis=1)
        np.testing.assert_allclose(on_circle, rho0, rtol=1e-12)
        assert np.all(np.linalg.norm(np.asarray(m(jnp.asarray(inside), a)) - c0, axis=1) < rho0)
        back = np.asarray(m(m(jnp.asarray(inside), a), -a))
        np.testing.assert_allclose(back, inside, atol=1e-9)
        J = np.asarray(jac(jnp.asarray(inside), a))
        JJt = J @ np.swapaxes(J, 1, 2)
        s2 = JJt[:, 0, 0][:, None, None]
        np.testing.assert_allclose(JJt, s2 * np.eye(2), rtol=1e-9, atol=1e-12 * s2.max())
        assert np.all(np.linalg.det(J) > 0)
    zero = np.asarray(m(jnp.asarray(inside), jnp.zeros(2)))
    np.testing.assert_allclose(zero, inside, rtol=1e-15, atol=1e-15)
    # recentred, Ψ's input is M_α(x) with α the goal's bounded image; without the flag α is None: Ψ alone
    g_star = goal_star(w, jnp.asarray(sc.regions["low"].center))
    alpha = model_alpha(w, g_star)
    psi = jax.vmap(lambda x: point_to_unbounded(w, x, alpha))(jnp.asarray(inside))
    psi_m = jax.vmap(lambda x: point_to_unbounded(w, disk_recentre(w, x, alpha)))(jnp.asarray(inside))
    assert np.array_equal(np.asarray(psi), np.asarray(psi_m)) and 0.5 < float(jnp.linalg.norm(alpha)) < 1.0
    assert model_alpha(two_walls(False)[1], g_star) is None
