"""The harmonic potential and the navigation function (SPEC §5, paper eqs. [2], [9]).

    x = Φ_T(q) = Ψ ∘ Φ_{M→P̄} ∘ Φ_{S→M} ∘ Φ_{F→S}(q)                               [9]
    φ_P(x) = ln‖x − P_G‖² − (1/K) Σ_{i=1}^{N} ln‖x − P_i‖²                      [2]
    φ_T(q) = μ / (1 + exp(−φ_P(Φ_T(q))))  =  μ G/(G + Π^{1/K})  ∈ [0, μ)

with P_G = Φ_T(q_G) and P_i = Ψ(c_i^M), the sphere-world centres of the N trees (SPEC §5: Φ_T(c_i)
itself is undefined). ``World.build(recentre=True)`` puts a Möbius map of the disk before Ψ
(:func:`model_alpha`). Point functions take one q (2,); the public API in :mod:`htjax.api` vmaps and jits.
"""

import jax
import jax.numpy as jnp

from htjax.forest import ROOT
from htjax.numerics import safe_log
from htjax.squircles import beta_rot
from htjax.transforms import forest_to_star, point_to_unbounded, sphere_to_point
from htjax.transforms._betas import obstacle_betas, workspace_beta
from htjax.transforms.forest_to_star import forest_to_star_batch
from htjax.transforms.sphere_to_point import sphere_to_point_stars_only
from htjax.transforms.star_to_sphere import star_to_sphere_stars_only


def chain(world, q, q_goal, g_star=None):
    """The intermediate images of q: (star, sphere, bounded point, unbounded point) worlds.

    ``g_star``: the goal's star-world image :func:`goal_star` when the caller has it already.
    """
    g_star = goal_star(world, q_goal) if g_star is None else g_star
    q_star = forest_to_star(world, q)
    q_sphere = star_to_sphere_stars_only(world, q_star, g_star)
    x_bounded = sphere_to_point_stars_only(world, q_sphere)
    return q_star, q_sphere, x_bounded, point_to_unbounded(world, x_bounded, model_alpha(world, g_star))


def goal_star(world, q_goal):
    """The goal's image in the star world (the purge moves it when it lies in a leaf's support)."""
    return forest_to_star(world, q_goal)


def model_alpha(world, g_star):
    """α of the bounded point world's recentring (:func:`htjax.transforms.sphere_to_point.disk_recentre`): the
    goal's bounded image relative to the disk, (Φ_{M→P̄}(g*) − c₀)/ρ₀, where ``world.recentre`` (static), else
    None (nothing computed): the paper's chain, traced exactly as before the option existed. Not in the paper.

    With it P_G = c₀, and with no star obstacles φ_P ∘ Ψ is a function of the disk's hyperbolic distance to
    the goal. Measured 2026-12-24 (plain descents, 3,000 steps of 2 cm, 100-200 starts): the two walls of
    benchmarks/scenarios/two_walls.yaml 27 / 28% → 100 / 100%; office's 15 walls alone (its stars removed)
    p1 6.5% → 69% (5 mm: 96.5%), d3 95% → 95%; one_wall's "low" 47.5% → 47.5%. With star obstacles it
    crowds the ones far from the goal against the disk's boundary, where Ψ is anisotropic: office p1 / d3
    6.5 / 56% → 23.5 / 36.5%, cluttered d1 97.5% → 39%, the 20 random forests 94.75% → 86%. Hence off by
    default.
    """
    return _alpha(world, sphere_to_point(world, g_star)) if world.recentre else None


def _alpha(world, x_b):
    return (x_b - world.ws_center) / world.rho0 if world.recentre else None


def goal_frame(world, q_goal, g_star=None):
    """(P_G, α): P_G = Φ_T(q_G) in the unbounded point world (star→sphere fixes its own goal; c₀ when
    recentred) and :func:`model_alpha`, from one image of the goal in the bounded point world."""
    g_star = goal_star(world, q_goal) if g_star is None else g_star
    x_b = sphere_to_point(world, g_star)
    alpha = _alpha(world, x_b)
    return point_to_unbounded(world, x_b, alpha), alpha


def goal_point(world, q_goal, g_star=None):
    """P_G = Φ_T(q_G) in the unbounded point world (:func:`goal_frame`)."""
    return goal_frame(world, q_goal, g_star)[0]


def obstacle_points(world, alpha=None):
    """P_i = Ψ(M_α(c_i)) per slot (C, 2): the star obstacles' point charges in the unbounded point world."""
    return jax.vmap(lambda c: point_to_unbounded(world, c, alpha))(world.centers)


def model_map(world, q, q_goal):
    """Φ_T(q) (eq. [9]), the map from the workspace to the unbounded point world."""
    return chain(world, q, q_goal)[3]


def free_margin(world, q):
    """min(β₀(q), min_j β_j(q)) over active obstacles: > 0 exactly on free space."""
    betas = jnp.where(world.active, obstacle_betas(world, q), jnp.inf)
    return jnp.minimum(workspace_beta(world, q), jnp.min(betas))


def free_tile(world, qs):
    """free_margin(world, q) > 0 at a batch qs (m, 2) of nearby points, testing only the obstacles whose
    bounding circle (radius ‖a_j‖ about c_j, which holds the squircle) meets the batch's bounding box: the
    others have β_j > 0 at every point, so the mask is exactly the pointwise one. Measured 2026-12-24
    (office, 200 × 200 grid in tiles of 128, one thread): 5.4 → 2.0 ms for the grid's masks."""
    probe = jax.lax.stop_gradient(qs)
    lo, hi = jnp.min(probe, axis=0), jnp.max(probe, axis=0)

    def body(j, ok):
        c = world.centers[j]
        near = world.active[j] & (jnp.sum((jnp.clip(c, lo, hi) - c) ** 2) <= jnp.sum(world.half[j] ** 2))
        out = lambda ok: ok & (jax.vmap(beta_rot, in_axes=(0,) + 4 * (None,))(  # noqa: E731
            probe, c, world.half[j], world.rot[j], world.kappa[j]) > 0)
        return jax.lax.cond(near, out, lambda ok: ok, ok)

    inside = jax.vmap(workspace_beta, in_axes=(None, 0))(world, probe) > 0
    return jax.lax.fori_loop(0, world.capacity, body, inside)


def harmonic_log_potential(world, x, x_goal, alpha=None):
    """φ_P(x) of eq. [2] (may be −∞ at the goal; see :func:`navigation_function`); ``alpha``:
    :func:`model_alpha` of the goal."""
    stars = world.active & (world.parent == ROOT)
    p_obs = obstacle_points(world, alpha)
    d2 = (x[0] - p_obs[:, 0]) ** 2 + (x[1] - p_obs[:, 1]) ** 2
    log_pi = jnp.sum(jnp.where(stars, safe_log(d2), 0.0))
    return safe_log(jnp.sum((x - x_goal) ** 2)) - log_pi / world.K


def _navigation_free(world, q, q_goal):
    g_star = goal_star(world, q_goal)  # one purge of the goal per evaluation (it is batched in rollouts)
    return _navigation_from_star(world, forest_to_star(world, q), q_goal, g_star)


def _navigation_from_star(world, q_star, q_goal, g_star):
    """φ_T at a free point given its star-world image q_star and the goal's g_star.

    Star→sphere, sphere→point and the obstacle product run over the star slots only (loops with ``lax.cond``
    on the slot mask, :func:`star_to_sphere_stars_only`), so their cost scales with the number of stars, not
    the capacity (office: 6 of 30 slots). Measured against the masked vector forms over every slot
    (:func:`htjax.transforms.star_to_sphere`, which stays as the reference; equal to round-off, tested):
    rollouts of 1,024 robots in office 38k → 56k robot-steps/s.
    """
    stars = world.active & (world.parent == ROOT)
    x_goal, alpha = goal_frame(world, q_goal, g_star)
    x_b = sphere_to_point_stars_only(world, star_to_sphere_stars_only(world, q_star, g_star))
    x = point_to_unbounded(world, x_b, alpha)
    p_obs = obstacle_points(world, alpha)

    def add(i, acc):
        d2 = (x[0] - p_obs[i, 0]) ** 2 + (x[1] - p_obs[i, 1]) ** 2
        return jax.lax.cond(stars[i], lambda a: a + safe_log(d2), lambda a: a, acc)

    # the carry starts from 0·input, not zeros: batched from the start, so vmap/jvp trace the loop once
    log_pi_k = jax.lax.fori_loop(0, world.capacity, add, 0.0 * x[0]) / world.K
    G = jnp.sum((x - x_goal) ** 2)
    small = G < 1e-200
    G_safe = jnp.where(small, 1.0, G)
    phi = world.mu * jax.nn.sigmoid(jnp.log(G_safe) - log_pi_k)
    # Near the goal φ ≈ μ G/Π^{1/K}: exact to first order and smooth through G = 0.
    return jnp.where(small, world.mu * G * jnp.exp(-log_pi_k), phi)


def navigation_function(world, q, q_goal):
    """φ_T(q) ∈ [0, μ) on free space, μ off it (with a zero gradient there): one point q (2,)."""
    free = free_margin(world, q) > 0
    q_safe = jnp.where(free, q, q_goal)
    return jnp.where(free, _navigation_free(world, q_safe, q_goal), world.mu)


def potential_and_gradient_point(world, q, q_goal):
    """(φ_T(q), ∇φ_T(q)) for one point in one forward-mode pass carrying both unit tangents (jax.jacfwd with
    the value as aux): faster than reverse mode for a 2-D input, and composable under a further jvp/jacfwd for
    J_Υ. The oriented field and the controller use it; the grid API uses :func:`potential_and_gradient_batch`.

    Measured (office, one core, 1,024 points): the controller's (Υ, J_Υ·Θ) 53 µs per robot with this form
    against 69 µs with two separate JVPs (one per unit tangent, each repeating the primal pass). The two
    forms differ at round-off, and that alone flipped a chaotic wall-sliding ``office`` mission
    (oracle: seed 4 at first, seed 0 after the engine's layout change); since the purge's product got a cheap
    derivative rule (and then went away with the compact switch) the mission matrix passes with this form.
    """
    f = lambda p: (lambda v: (v, v))(navigation_function(world, p, q_goal))  # noqa: E731
    grad, phi = jax.jacfwd(f, has_aux=True)(q)
    return phi, grad


TILE = 128  # points per tile of the batched kernels on a CPU (navigation_batch): see forest_to_star_batch


def navigation_batch(world, qs, q_goal):
    """:func:`navigation_function` at a batch of points qs (m, 2).

    The same values as ``vmap(navigation_function)`` (to round-off), faster on spatially coherent batches: the
    batch runs as tiles of :data:`TILE` points one after the other (padded with the goal), and in each tile
    the purge steps of leaves whose support no point of the tile meets are skipped
    (:func:`forest_to_star_batch`).
    """
    m = qs.shape[0]
    # Tiles run one after the other: on a CPU that keeps them in cache; an accelerator wants the whole batch
    # at once.
    tile = min(TILE, m) if jax.default_backend() == "cpu" else m
    n_tiles = -(-m // tile)
    g_star = goal_star(world, q_goal)

    def one_tile(t):
        free = free_tile(world, t)
        q_star = forest_to_star_batch(world, jnp.where(free[:, None], t, q_goal))
        phi = jax.vmap(lambda p: _navigation_from_star(world, p, q_goal, g_star))(q_star)
        return jnp.where(free, phi, world.mu)

    padded = jnp.concatenate([qs, jnp.broadcast_to(q_goal, (n_tiles * tile - m, 2))])
    return jax.lax.map(one_tile, padded.reshape(n_tiles, tile, 2)).reshape(-1)[:m]


def potential_and_gradient_batch(world, qs, q_goal):
    """(φ_T, ∇φ_T) at a batch qs (m, 2) by forward mode: :func:`navigation_batch` pushed forward along the two
    unit tangents (the batch's points are independent, so one tangent per axis gives every point's
    gradient)."""
    f = lambda p: navigation_batch(world, p, q_goal)  # noqa: E731
    basis = jnp.broadcast_to(jnp.eye(2)[:, None, :], (2,) + qs.shape)
    phi, d = jax.vmap(lambda v: jax.jvp(f, (qs,), (v,)), out_axes=(None, 0))(basis)
    return phi, jnp.moveaxis(d, 0, -1)

