"""Batched descents of the navigation function: plain normalised gradient descent in the workspace, and
the model-space (preconditioned) flow — the two checks of a single minimum (SPEC §5).

* ``plain``: q ← q − h ∇φ_T/‖∇φ_T‖ (∇φ_T by autodiff; h is capped by the distance to the goal and
  halved only while the step would leave free space).
* ``model``: the pull-back of the point world's gradient flow, q̇ = −J⁻¹ ∇_x φ_P(Φ_T(q)) with
  J = ∂Φ_T/∂q (jax.jacfwd), normalised to step h in the workspace (halved only to stay in free space). It
  reaches the goal from every start exactly when Φ_T is a diffeomorphism along the way (the point world has
  one minimum).
* ``point``: the descent *in* the model space, the first form of SPEC §5's topology check: map the start
  through the chain, x₀ = Φ_T(q₀), follow the point world's potential there, x ← x − h r(x) ∇φ_P/‖∇φ_P‖
  with r(x) the distance to the nearest singular point (P_G or a P_i), and map the end back to the
  workspace by Newton's method on Φ_T from q_G. The pull-back ``model`` flow takes the same path in the
  workspace, but as steps of the ill-conditioned J⁻¹ (office's deep wall trees, SPEC §2 walls).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from htjax.fields import (
    free_margin,
    goal_frame,
    harmonic_log_potential,
    model_map,
    obstacle_points,
    potential_and_gradient_batch,
    potential_and_gradient_point,
)
from htjax.forest import ROOT
from htjax.numerics import morton_order, safe_norm


def free_starts(world, n: int, seed: int = 0) -> np.ndarray:
    """n uniform random free points of a world (n, 2): rejection sampling in the workspace's bounding box with
    ``numpy.random.default_rng(seed)``. The starts of the descent tests and of the benchmarks that compare
    with them (descent rates quoted in the notes are over these points)."""
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got n={n!r}")
    rng = np.random.default_rng(seed)
    ws = world.workspace()
    lo, hi = np.asarray(ws.center) - np.asarray(ws.half), np.asarray(ws.center) + np.asarray(ws.half)
    pts = np.zeros((0, 2))
    for _ in range(1000):
        if len(pts) >= n:
            return pts[:n]
        cand = rng.uniform(lo, hi, (4 * n, 2))
        pts = np.concatenate([pts, cand[world.is_free_np(cand)]])
    raise ValueError(f"found {len(pts)} of n={n} free points in {1000 * 4 * n} samples: is there free space?")


def _first_accepted(accept, q, dq, tries: int):
    """q + 0.5^k dq for the smallest k < ``tries`` that ``accept`` takes, else q. A while loop that stops
    at the first accepted k (under vmap: once every lane has one), not ``tries`` evaluations per step."""

    def cond(carry):
        k, done, _ = carry
        return (k < tries) & ~done

    def body(carry):
        k, _, best = carry
        cand = q + dq * 0.5**k
        ok = accept(cand)
        return k + 1, ok, jnp.where(ok, cand, best)

    return jax.lax.while_loop(cond, body, (jnp.asarray(0), jnp.asarray(False), q))[2]


def _plain_step(world, q_goal, q, h):
    """q ← q − h_k ∇φ/‖∇φ‖ with h_k = min(h, ‖q − q_G‖) halved only while the step would leave free space.

    No line search on φ: a fixed normalised step escapes saddles (the unstable component grows by
    1 + h λ_u/‖∇φ‖ per step), where a φ-decrease test would shrink the step and stall.

    ∇φ by forward mode (:func:`htjax.fields.potential_and_gradient_point`), the same gradient as ``jax.grad``
    to round-off and ~3.5x faster here: the 20 random forests' test (2,000 descents, 800 steps) 10.2 -> 2.9 s
    warm, every forest's rate unchanged and the ends within 45 µm of jax.grad's (2026-12-24); office /
    cluttered / hardware's 500 descents (3,000 steps) reach 5.4 / 95.8 / 100% either way.
    """
    _, g = potential_and_gradient_point(world, q, q_goal)
    return _plain_move(world, q_goal, q, g, h)


def _plain_move(world, q_goal, q, g, h):
    """One plain step from q (2,) given ∇φ(q) = g: −min(h, ‖q − q_G‖) g/‖g‖, halved while it would leave free
    space (shared by :func:`_plain_step` and :func:`_tiled_plain_descent`)."""
    d = -g / jnp.maximum(safe_norm(g), 1e-300)
    step = jnp.minimum(h, safe_norm(q - q_goal))
    return _first_accepted(lambda c: free_margin(world, c) > 0, q, step * d, 30)


def _model_step(world, q_goal, q, h):
    """q ← q + h_k d/‖d‖ with d = −J⁻¹ ∇_x φ_P(Φ_T(q)), h_k = min(h, ‖q − q_G‖) halved only while the step
    would leave free space (as :func:`_plain_step`).

    d is a descent direction of φ_T wherever det J ≠ 0 (∇φ_Tᵀ d = −c ∇φ_Pᵀ ∇φ_P with c > 0). No φ-decrease
    test: the pulled-back flow follows valleys whose width across is ~1e-4 of their length (J's singular
    values 7,000 and 0.4 at a doorway of ``office``), where a 2 cm chord of a curved flow line raises φ; a
    φ-decrease test there halved every step to < 1e-4 m and stalled 80% of ``office``'s descents.
    Measured (500 starts, 600 steps): ``cluttered`` 98.6% → 100%, ``office`` 18.2% → 41% (K = 7).
    """
    x_goal, alpha = goal_frame(world, q_goal)
    J, x = jax.jacfwd(lambda p: (model_map(world, p, q_goal),) * 2, has_aux=True)(q)
    gx = jax.grad(lambda y: harmonic_log_potential(world, y, x_goal, alpha))(x)
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    dq = -jnp.linalg.solve(jnp.where(jnp.abs(det) > 1e-300, J, jnp.eye(2)), gx)
    dq = dq / jnp.maximum(safe_norm(dq), 1e-300)
    dq = jnp.where(jnp.all(jnp.isfinite(dq)), dq, 0.0)
    step = jnp.minimum(h, safe_norm(q - q_goal))
    return _first_accepted(lambda c: free_margin(world, c) > 0, q, step * dq, 30)


def _point_charges(world, x_goal, alpha=None):
    """The singular points of φ_P (P_G, then P_i for every star slot; other slots at +∞) (M + 1, 2)."""
    stars = world.active & (world.parent == ROOT)
    p_obs = obstacle_points(world, alpha)
    return jnp.concatenate([x_goal[None], jnp.where(stars[:, None], p_obs, jnp.inf)])


def _point_world_descent(world, x_goal, x0, n_steps: int, h_rel: float, alpha=None):
    """n_steps of x ← x − h_rel r(x) ∇φ_P/‖∇φ_P‖ in the unbounded point world, r(x) = the distance to the
    nearest singular point of φ_P: the step follows the flow line's curvature (~r) and closes in on P_G
    geometrically (by 1 − h_rel per step at the end), from images near the workspace boundary (‖x‖ ~ 1e6)
    as well as from near the goal."""
    charges = _point_charges(world, x_goal, alpha)

    def step(_, x):
        g = jax.grad(lambda y: harmonic_log_potential(world, y, x_goal, alpha))(x)
        r = jnp.min(safe_norm(x[None] - charges, axis=-1))
        d = -g / jnp.maximum(safe_norm(g), 1e-300)
        return jnp.where(jnp.all(jnp.isfinite(d)), x + h_rel * r * d, x)

    return jax.lax.fori_loop(0, n_steps, step, x0)


def _invert_near_goal(world, q_goal, x_target, iters: int = 12):
    """q with Φ_T(q) = x_target by Newton's method from q_G (converges when x_target is near P_G, where
    Φ_T is a local diffeomorphism); NaN where the residual stays above 1e-8 (1 + ‖x_target‖)."""

    def newton(_, q):
        J, x = jax.jacfwd(lambda p: (model_map(world, p, q_goal),) * 2, has_aux=True)(q)
        det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
        dq = jnp.linalg.solve(jnp.where(jnp.abs(det) > 1e-300, J, jnp.eye(2)), x_target - x)
        return jnp.where(jnp.all(jnp.isfinite(dq)), q + dq, q)

    q = jax.lax.fori_loop(0, iters, newton, q_goal)
    res = safe_norm(model_map(world, q, q_goal) - x_target)
    return jnp.where((res <= 1e-8 * (1.0 + safe_norm(x_target))) & (free_margin(world, q) > 0), q, jnp.nan)


RESORT_EVERY = 100  # steps between Morton re-sorts of the tiled plain descent (descend(..., tiled=True))


def _tiled_plain_descent(world, q_goal, starts, n_steps: int, h):
    """:func:`_plain_step` for the whole batch at once, ∇φ from the tiled kernel
    (:func:`htjax.fields.potential_and_gradient_batch`, which skips the purge steps of leaves whose support a
    tile of :data:`htjax.fields.TILE` descents misses), the batch re-sorted along a Morton curve every
    :data:`RESORT_EVERY` steps so that a tile's descents stay close together. The same steps as the
    point-by-point form to round-off; a descent that 2-cycles in a valley can amplify that into another
    end."""
    lo, hi = world.ws_center - world.ws_half, world.ws_center + world.ws_half

    def resort(carry):
        order = morton_order(carry[0], lo, hi)
        return carry[0][order], carry[1][order]

    def step(k, carry):
        q, slot = jax.lax.cond(k % RESORT_EVERY == 0, resort, lambda c: c, carry)
        _, g = potential_and_gradient_batch(world, q, q_goal)
        return jax.vmap(lambda a, b: _plain_move(world, q_goal, a, b, h))(q, g), slot

    q, slot = jax.lax.fori_loop(0, n_steps, step, (starts, jnp.arange(starts.shape[0])))
    return jnp.zeros_like(q).at[slot].set(q)


@eqx.filter_jit
def descend(
    world, q_goal, starts, n_steps: int = 400, h: float = 0.02, mode: str = "plain", tiled: bool = False
):
    """Run ``n_steps`` descent steps from every start (B, 2); returns final points (B, 2).

    Args:
        world: the world.
        q_goal: goal (2,).
        starts: free start points (B, 2).
        n_steps: number of steps (static).
        h: step length [m].
        mode: ``"plain"``, ``"model"`` or ``"point"`` (static; see the module docstring). ``"point"``
            returns the workspace preimage of the point-world end (NaN where it does not map back near q_G)
            and reads ``h`` as the step relative to the distance to the nearest singular point of φ_P.
        tiled: (static; ``"plain"`` only) step the whole batch with the tiled grid kernel
            (:func:`_tiled_plain_descent`). Measured 2026-12-24 (500 starts, 3,000 steps of 2 cm): office
            10.4 → 6.6 s, cluttered 10.7 → 5.0 s; 6 of the tests' random forests (100 starts, 800 steps)
            1.64 → 1.09 s. The same descents to round-off (office's and the forests' ends within 5e-9 m)
            but for chaotic ones: in cluttered 6 of the 500 end more than 1 µm apart, and one of them
            elsewhere (95.8 → 95.6%). Off by default, so that the rates in the tests and notes stay the
            point-by-point form's.
    """
    if mode not in ("plain", "model", "point"):
        raise ValueError(f"mode must be 'plain', 'model' or 'point', got mode={mode!r}")
    if tiled and mode != "plain":
        raise ValueError(f"tiled=True needs mode='plain', got mode={mode!r}")
    if tiled:
        return _tiled_plain_descent(world, q_goal, starts, n_steps, h)
    if mode == "point":
        x_goal, alpha = goal_frame(world, q_goal)

        def one_point(q0):
            x0 = model_map(world, q0, q_goal)
            x_end = _point_world_descent(world, x_goal, x0, n_steps, h, alpha)
            return _invert_near_goal(world, q_goal, x_end)

        return jax.vmap(one_point)(starts)
    step = {"plain": _plain_step, "model": _model_step}[mode]

    def one(q0):
        return jax.lax.fori_loop(0, n_steps, lambda _, q: step(world, q_goal, q, h), q0)

    return jax.vmap(one)(starts)


REACH_TOL = 0.02  # [m]: a descent "reaches" the goal when it ends this close (issue #2)


def reach_rate(
    world, q_goal, starts, n_steps: int = 400, h: float = 0.02, mode: str = "plain", tiled: bool = False
) -> float:
    """The share of :func:`descend`'s descents from ``starts`` that end within ``REACH_TOL`` of ``q_goal``."""
    ends = np.asarray(descend(world, jnp.asarray(q_goal), jnp.asarray(starts), n_steps, h, mode, tiled))
    return float(np.mean(np.linalg.norm(ends - np.asarray(q_goal), axis=1) < REACH_TOL))
