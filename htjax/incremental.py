"""Incremental navigation functions on a cached point set (SPEC §10, paper §4.2.2, eqs. [27]–[38]).

:class:`IncrementalField` keeps φ_T and the intermediate variables of the chain on a fixed set of points
(an evaluation grid, a planner's query points) and updates them when an obstacle is added, instead of
re-running the whole chain. Every update runs one jitted kernel whose shapes depend only on the number of
points and the world's capacity: after the build, no update compiles anything (counted in :data:`TRACES`).

Derivation, for the chain as implemented (not the paper's literal formulas)
---------------------------------------------------------------------------
**Star → sphere** (:func:`htjax.transforms.star_to_sphere`). With rescaled β̂ = β/(1 + β) and
γ = ‖q − q_G‖², the switch of star i is

    σ_i = sigmoid(ln γ − ln λ + L − 2 ln β̂_i),     L = ln β̂₀ + Σ_{j ∈ stars} ln β̂_j,

i.e. σ_i = X_i/(X_i + Y_i) with X_i = γ Π_{j≠i} β̂_j and Y_i = λ β̂_i; for the workspace, i = 0,
X₀ = γ (Π_j β̂_j)², the logit ln γ − ln λ + 2L − 3 ln β̂₀
(:func:`htjax.transforms.star_to_sphere.workspace_logit`).
Adding an independent star k multiplies every X_i by β̂_k (X₀ by β̂_k²) — equivalently scales Y_i by
α = 1/β̂_k, the paper's Ψ_α rule F_i^{k+1} = Ψ_α(F_i^k, r_i, r_i, α) with s′ = X/(X + αY) (SPEC §10).
In log space this is one log-add, L ← L + ln β̂_k, and the new star's own switch is
sigmoid(ln γ − ln λ + L′ − 2 ln β̂_k). The displacements r_i = T_i − q (localised scaling,
r (ρ_i^M/ρ_i(n̂) − 1) g_i⁻⁴ n̂, and r (ρ₀/ρ₀(n̂) − 1) g₀⁴ n̂ for the workspace) depend on star i alone, so
they are cached and never recomputed. Hence F_i = σ_i r_i needs, per point and per added star, one β and
one ray length (of the new star) and C sigmoids, instead of C β's, C ray lengths and C rotations.

**Sphere → point and the potential** (:mod:`htjax.transforms.sphere_to_point`, :mod:`htjax.fields`).
δ (automatic: half the smallest disk gap) and K = N + 1 change with every new star, and x = Ψ(Φ_{M→P̄}(q))
moves wherever the sphere-world point moves, so these O(C) stages are recomputed from the cached
sphere-world points (they are the cheap end of the chain). The star images P_i and the goal image are
computed once per update, not per point.

**Free-space test**: the margin min(β₀, min_j β_j) updates exactly by m ← min(m, β_k) (obstacles only
grow the obstacle set).

**Leaf purging** (:func:`htjax.transforms.forest_to_star`) is *not* incrementally updatable in this
chain. It is a composition q_{t+1} = q_t + σ_t w_t (T_t − q_t) over all leaves, and every step's
σ_t = X_t/(X_t + Y_t) has X_t = γ β̄̂_t with β̄̂_t a product over *all* obstacles not yet purged — every
root of every tree included. Adding any obstacle therefore scales X_t of every step (the Ψ_α rule holds
for step 1), but that moves q_2, …, so every later step must be re-evaluated at new points: the trees
are coupled, and "recompute the affected tree only" would not be exact. So whenever the new world has
leaves or walls (or the new obstacle is a leaf or a wall, or the world was rebuilt because trees merged),
the update recomputes the purge for all trees and the star stage from it (``mode="full"``); the margin
is still updated incrementally. The exact incremental path (``mode="star"``) applies while the world is
a world of independent stars, the setting of the paper's Lemmas 4–5. Making purges updatable would need
a chain change (σ_t built from the own tree's β's only, or compactly supported switches).

Cached quantities (``Cache``), on M points with capacity C: the start points q (non-free points at build
replaced by the goal, as :func:`htjax.fields.navigation_function` does), the margin (M,), the star-world
points q* (M, 2), ln γ (M,), ln β̂_j (M, C) (0 off stars), ln β̂₀ (M,), L (M,), r_j (M, C, 2) (0 off
stars), r₀ (M, 2), and φ (M,). The agreement with from-scratch evaluation is tested to 1e-9 relative.
"""

from collections import Counter

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import htjax._config  # noqa: F401
from htjax.api import CHUNK, _goal, check_world, points_array
from htjax.fields import free_margin, goal_frame, obstacle_points
from htjax.forest import ROOT
from htjax.numerics import log_rescaled, safe_log, safe_norm, safe_unit, sigmoid
from htjax.shapes import Squircle
from htjax.squircles import beta_rot, ray_length_rot
from htjax.transforms import forest_to_star, point_to_unbounded, sphere_to_point
from htjax.transforms._betas import obstacle_betas, workspace_beta, workspace_ray_length
from htjax.transforms.star_to_sphere import obstacle_directions, workspace_logit
from htjax.world import World

TRACES: Counter = Counter()  # kernel name -> number of traces (= compilations of a jitted kernel)
MODE_FULL, MODE_STAR = 0, 1


class Cache(eqx.Module):
    """The cached intermediate variables on M points (see the module docstring)."""

    q: jax.Array  # (M, 2) start points (non-free at build -> goal)
    margin: jax.Array  # (M,)
    q_star: jax.Array  # (M, 2)
    log_gamma: jax.Array  # (M,)
    log_b: jax.Array  # (M, C)
    log_b0: jax.Array  # (M,)
    total: jax.Array  # (M,)
    disp: jax.Array  # (M, C, 2)
    disp0: jax.Array  # (M, 2)
    phi: jax.Array  # (M,)


def _star_terms(world, q, q_goal):
    """Per-point star-stage intermediates (SPEC §3 as in star_to_sphere): ln γ, ln β̂_j, ln β̂₀, r_j, r₀."""
    stars = world.active & (world.parent == ROOT)
    log_b = jnp.where(stars, log_rescaled(obstacle_betas(world, q)), 0.0)
    log_b0 = log_rescaled(workspace_beta(world, q))
    r, nx, ny, rho_dir = obstacle_directions(world, q)
    g = jnp.maximum(r / rho_dir, 1e-3)
    f = jnp.where(stars, r * (world.sphere_radius / rho_dir - 1.0) * g**-4, 0.0)
    disp = jnp.stack([f * nx, f * ny], -1)
    d0 = q - world.ws_center
    r0 = safe_norm(d0)
    n0 = safe_unit(d0)
    rho0_dir = workspace_ray_length(world, n0)
    disp0 = r0 * (world.rho0 / rho0_dir - 1.0) * (r0 / rho0_dir) ** 4 * n0
    return safe_log(jnp.sum((q - q_goal) ** 2)), log_b, log_b0, disp, disp0


def _new_star_terms(world, q, k):
    """ln β̂_k and r_k of the one new star in slot k at one point."""
    c, h, rot, ka = world.centers[k], world.half[k], world.rot[k], world.kappa[k]
    d = q - c
    r = safe_norm(d)
    n_hat = safe_unit(d)
    rho_dir = ray_length_rot(n_hat, h, rot, ka)
    g = jnp.maximum(r / rho_dir, 1e-3)
    disp = r * (world.sphere_radius[k] / rho_dir - 1.0) * g**-4 * n_hat
    return log_rescaled(beta_rot(q, c, h, rot, ka)), disp


def _assemble_point(world, x_goal, alpha, p_obs, c: Cache) -> jax.Array:
    """φ at one point from its cached star-stage terms: switches by log-sums, sphere → point → potential."""
    stars = world.active & (world.parent == ROOT)
    base = c.log_gamma - jnp.log(world.lam)
    sigma = jnp.where(stars, sigmoid(base + c.total - 2.0 * c.log_b), 0.0)
    sigma0 = sigmoid(workspace_logit(base, c.total, c.log_b0))
    q_sphere = c.q_star + jnp.sum(sigma[:, None] * c.disp, axis=0) + sigma0 * c.disp0
    x = point_to_unbounded(world, sphere_to_point(world, q_sphere), alpha)
    d2 = jnp.sum((x[None, :] - p_obs) ** 2, axis=-1)
    log_pi_k = jnp.sum(jnp.where(stars, safe_log(d2), 0.0)) / world.K
    G = jnp.sum((x - x_goal) ** 2)
    small = G < 1e-200
    phi = world.mu * jax.nn.sigmoid(jnp.log(jnp.where(small, 1.0, G)) - log_pi_k)
    phi = jnp.where(small, world.mu * G * jnp.exp(-log_pi_k), phi)
    return jnp.where(c.margin > 0, phi, world.mu)


def _assemble(world, q_goal, c: Cache) -> jax.Array:
    """φ on all cached points (in chunks of ``CHUNK`` points: cache-sized intermediates)."""
    x_goal, alpha = goal_frame(world, q_goal)
    p_obs = obstacle_points(world, alpha)
    return _map(lambda ci: _assemble_point(world, x_goal, alpha, p_obs, ci), c)


def _map(f, xs):
    """f over the leading axis in vmapped chunks of CHUNK (as the public API batches)."""
    return jax.lax.map(f, xs, batch_size=CHUNK)


def _full_cache(world, q_goal, q, margin) -> Cache:
    q_star = _map(lambda p: forest_to_star(world, p), q)
    g_star = forest_to_star(world, q_goal)  # star→sphere's γ is about the goal's star-world image
    lg, lb, lb0, disp, disp0 = _map(lambda p: _star_terms(world, p, g_star), q_star)
    c = Cache(q, margin, q_star, lg, lb, lb0, jnp.sum(lb, axis=1) + lb0, disp, disp0, jnp.zeros_like(margin))
    return eqx.tree_at(lambda c: c.phi, c, _assemble(world, q_goal, c))


@eqx.filter_jit
def _margin(world, q_goal, points):
    TRACES["margin"] += 1
    margin = jax.vmap(free_margin, in_axes=(None, 0))(world, points)
    return jnp.where((margin > 0)[:, None], points, q_goal), margin


def _empty_cache(q, margin, capacity) -> Cache:
    m = q.shape[0]
    z = jnp.zeros((m,))
    return Cache(q, margin, q, z, jnp.zeros((m, capacity)), z, z, jnp.zeros((m, capacity, 2)), q, z)


@eqx.filter_jit
def _update(world, q_goal, c: Cache, k, mode):
    """One update after obstacle slot k was added: ``mode`` MODE_STAR (exact Ψ_α log-add) or MODE_FULL."""
    TRACES["update"] += 1
    h, rot, ka = world.half[k], world.rot[k], world.kappa[k]
    beta_k = jax.vmap(lambda p: beta_rot(p, world.centers[k], h, rot, ka))(c.q)
    margin = jnp.where(world.active[k], jnp.minimum(c.margin, beta_k), c.margin)

    def full(c):
        return _full_cache(world, q_goal, c.q, margin)

    def star(c):
        lb_k, disp_k = _map(lambda p: _new_star_terms(world, p, k), c.q_star)
        c = Cache(
            c.q,
            margin,
            c.q_star,
            c.log_gamma,
            c.log_b.at[:, k].set(lb_k),
            c.log_b0,
            c.total + lb_k,
            c.disp.at[:, k].set(disp_k),
            c.disp0,
            c.phi,
        )
        return eqx.tree_at(lambda c: c.phi, c, _assemble(world, q_goal, c))

    return jax.lax.switch(mode, [full, star], c)


def update_mode(old: World, new: World, k: int) -> int:
    """MODE_STAR when slot k of ``new`` is a new independent star, the old slots and sphere radii are
    unchanged and neither world purges anything (no leaves or walls); MODE_FULL otherwise."""
    po, pn = np.asarray(old.parent), np.asarray(new.parent)
    same = (
        np.array_equal(po[:k], pn[:k])
        and np.array_equal(np.asarray(old.sphere_radius)[:k], np.asarray(new.sphere_radius)[:k])
        and np.array_equal(np.asarray(old.centers)[:k], np.asarray(new.centers)[:k])
        and float(old.lam) == float(new.lam)
    )
    no_purge = not np.any(np.asarray(old.order_mask)) and not np.any(np.asarray(new.order_mask))
    return MODE_STAR if same and no_purge and pn[k] == ROOT else MODE_FULL


class IncrementalField:
    """φ_T of a growing world, kept on a fixed point set and updated per added obstacle (SPEC §10).

    Example::

        field = IncrementalField.build(world, goal, grid_points)
        field = field.add_obstacle(Squircle((2.0, 3.0), (0.4, 0.3)))
        field.phi    # (…,) φ_T on the points, equal to htjax.potential(field.world, goal, points)

    Attributes:
        world: the current world.
        goal: the goal (2,).
        cache: the cached intermediates (:class:`Cache`).
        last_mode: "build", "star" (exact incremental Ψ_α update) or "full" (purge recomputed).
    """

    def __init__(self, world: World, goal, cache: Cache, lead: tuple, last_mode: str):
        self.world, self.goal, self.cache, self._lead, self.last_mode = world, goal, cache, lead, last_mode

    @classmethod
    def build(cls, world: World, goal_xy, points) -> "IncrementalField":
        """Evaluate the chain once on ``points`` (..., 2) and cache its intermediates.

        Raises:
            ValueError: not a World, a goal outside free space, or points of a wrong shape.
        """
        check_world(world)
        g = _goal(world, goal_xy)
        pts, lead = points_array("points", points)
        q, margin = _margin(world, g, pts)
        # the build is a full update of slot 0 (a no-op on the margin): one kernel for build and updates
        cache = _update(
            world, g, _empty_cache(q, margin, world.capacity), jnp.asarray(0), jnp.asarray(MODE_FULL)
        )
        return cls(world, g, cache, lead, "build")

    @property
    def phi(self) -> jax.Array:
        """φ_T on the cached points, in the points' shape."""
        return self.cache.phi.reshape(self._lead)

    @property
    def points(self) -> jax.Array:
        """The cached points (M, 2) (non-free ones at build replaced by the goal)."""
        return self.cache.q

    def with_world(self, new: World) -> "IncrementalField":
        """Update to ``new``, which must be this world plus one obstacle in the next slot (e.g. from
        :meth:`World.add_obstacle`)."""
        check_world(new)
        k = self.world.n_obstacles
        if new.capacity != self.world.capacity or new.n_obstacles != k + 1:
            raise ValueError(
                f"new world must add exactly one obstacle to the {k} of this one "
                f"(same capacity {self.world.capacity}), got {new.n_obstacles} in capacity {new.capacity}"
            )
        mode = update_mode(self.world, new, k)
        cache = _update(new, self.goal, self.cache, jnp.asarray(k), jnp.asarray(mode))
        return IncrementalField(new, self.goal, cache, self._lead, "star" if mode == MODE_STAR else "full")

    def add_obstacle(self, squircle: Squircle) -> "IncrementalField":
        """A new field with one more (raw, un-inflated) obstacle: :meth:`World.add_obstacle` then the update.

        Raises:
            ValueError: the world is full, the obstacle is invalid, or it would cover the goal.
        """
        new = self.world.add_obstacle(squircle)
        if not bool(new.is_free_np(np.asarray(self.goal))):
            raise ValueError(f"the new obstacle {squircle} covers the goal "
                             f"{tuple(np.asarray(self.goal).tolist())}")
        return self.with_world(new)


def random_stars(
    seed: int,
    n: int,
    size: tuple[float, float] = (8.0, 8.0),
    gap: float = 0.25,
    margin: float = 0.4,
    avoid=(1.0, 1.0),
) -> tuple[Squircle, list[Squircle]]:
    """A workspace and n disjoint squircles (independent stars: the exact incremental path), NumPy.

    Bounding circles keep ``gap`` from each other and from the point ``avoid`` (e.g. a goal), and
    ``margin`` from the workspace boundary.

    Raises:
        ValueError: they did not fit in 200·n tries.
    """
    rng = np.random.default_rng(seed)
    W, H = size
    obs: list[Squircle] = []
    for _ in range(200 * n):
        if len(obs) == n:
            break
        a, b = rng.uniform(0.15, 0.4, 2)
        c = rng.uniform((margin + a, margin + a), (W - margin - a, H - margin - a))
        r = float(np.hypot(a, b))
        if np.hypot(*(c - np.asarray(avoid))) > r + gap and all(
            np.hypot(*(c - o.center)) > r + float(np.hypot(*o.half)) + gap for o in obs
        ):
            obs.append(
                Squircle(
                    tuple(c), (2 * a, 2 * b), float(rng.uniform(-np.pi, np.pi)), float(rng.uniform(0.3, 0.95))
                )
            )
    if len(obs) < n:
        raise ValueError(f"could not place {n} disjoint squircles in {size} (seed {seed})")
    return Squircle((W / 2, H / 2), (W, H), 0.0, 0.99), obs


__all__ = ["IncrementalField", "Cache", "TRACES", "update_mode", "random_stars"]
