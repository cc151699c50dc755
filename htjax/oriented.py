"""The oriented harmonic field Υ (SPEC §6, paper eqs. [20]–[23]).

For a goal pose (q_G, θ_G) and the navigation function φ_T of :mod:`htjax.fields`:

    s_d(q) = exp(η_s − η_s / (1 − φ_T(q)/μ)²) ∈ [0, 1]                   (switch, [21])
    δ(q)   = wrap(θ(−∇φ_T(q)) − θ(q − q_G)),   q̃ = R(−θ_G)(q − q_G)
    z₁ = s_d δ + sgn(δ)(1 − s_d) π,   z₂ = s_d atan2(q̃₂, q̃₁) + sgn(q̃₂)(1 − s_d) π   ([21], [22])
    Γ(q) = R(π + z₂) R(π − z₁) = R(z₂ − z₁),   Υ(q) = −Γ(q) ∇φ_T(q)          ([20], [23])

sgn here is ±1 with sgn(0) := +1 (:func:`htjax.numerics.sign_nonneg`), so Γ = I *exactly* where s_d = 0
(on and beyond the boundary, and numerically wherever φ ≳ 0.9): there Υ = −∇φ_T (safety, Lemma 3). Near
the goal s_d → 1 and θ_Υ → 2 θ(q − q_G) − θ_G, a dipole whose integral curves arrive with heading θ_G.

NaN safety: at the goal ∇φ_T = 0 and q = q_G, both angles use :func:`htjax.numerics.safe_atan2` (value and
gradient 0), so Υ = 0 with finite derivatives; where ∇φ_T vanishes elsewhere (off free space, saddles) the
same holds. s_d uses :func:`htjax.numerics.exp_barrier`, finite with a zero gradient where φ_T = μ.

Point functions take one q (2,) and a goal pose (3,); the public functions at the bottom validate in plain
Python, then vmap and jit over points of any shape (..., 2), padded to power-of-two buckets as in
:mod:`htjax.api`. J_Υ = ∂Υ/∂q comes from jax.jacfwd (forward over forward mode, never finite differences).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt
from jaxtyping import Array, Float

import htjax._config  # noqa: F401
from htjax.api import check_world as check_world
from htjax.api import points_array, run_batched
from htjax.fields import potential_and_gradient_batch
from htjax.fields import potential_and_gradient_point as potential_and_gradient_point
from htjax.numerics import exp_barrier, safe_atan2, sign_nonneg, wrap_angle
from htjax.world import World

DEFAULT_ETA_S = 0.5  # η_s of s_d (SPEC §6, validated value)

def rotation(theta: Float[Array, ""]) -> Float[Array, "2 2"]:
    """R(θ) = [[cos θ, −sin θ], [sin θ, cos θ]]."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    return jnp.stack([jnp.stack([c, -s]), jnp.stack([s, c])])


def goal_switch(phi: Float[Array, ""], mu: Float[Array, ""], eta_s) -> Float[Array, ""]:
    """s_d = exp(η_s − η_s/(1 − φ/μ)²) (SPEC §6, eq. [21]): 1 at the goal, 0 where φ = μ."""
    return exp_barrier(1.0 - phi / mu, eta_s)


def field_parts(world: World, goal_pose: Float[Array, "3"], q: Float[Array, "2"],
                eta_s=DEFAULT_ETA_S) -> dict:
    """Every intermediate of SPEC §6 at one point: φ, ∇φ, s_d, δ, q̃, z₁, z₂, the angle z₂ − z₁ of Γ, Γ, Υ.

    Args:
        world: the world.
        goal_pose: (x_G, y_G, θ_G) [m, m, rad].
        q: the point (2,) [m].
        eta_s: η_s ∈ (0, 1) of the switch s_d.

    Returns:
        A dict of arrays (for tests and plots; :func:`oriented_point` is the lean version).
    """
    phi, grad = potential_and_gradient_point(world, q, goal_pose[:2])
    return parts_from_gradient(world, goal_pose, q, phi, grad, eta_s)


def parts_from_gradient(world: World, goal_pose, q, phi, grad, eta_s=DEFAULT_ETA_S) -> dict:
    """:func:`field_parts` given φ_T(q) and ∇φ_T(q) (eqs. [20]–[23])."""
    q_goal, theta_goal = goal_pose[:2], goal_pose[2]
    s_d = goal_switch(phi, world.mu, eta_s)
    d = q - q_goal
    delta = wrap_angle(safe_atan2(-grad[1], -grad[0]) - safe_atan2(d[1], d[0]))
    c, s = jnp.cos(theta_goal), jnp.sin(theta_goal)
    q_t = jnp.stack([c * d[0] + s * d[1], -s * d[0] + c * d[1]])  # R(−θ_G)(q − q_G)
    z1 = s_d * delta + sign_nonneg(delta) * (1.0 - s_d) * jnp.pi
    z2 = s_d * safe_atan2(q_t[1], q_t[0]) + sign_nonneg(q_t[1]) * (1.0 - s_d) * jnp.pi
    angle = z2 - z1  # R(π + z₂) R(π − z₁) = R(2π + z₂ − z₁) = R(z₂ − z₁)
    gamma = rotation(angle)
    ups = -(gamma @ grad)
    return dict(phi=phi, grad=grad, s_d=s_d, delta=delta, q_tilde=q_t, z1=z1, z2=z2, angle=angle,
                gamma=gamma, upsilon=ups)


def oriented_point(world: World, goal_pose: Float[Array, "3"], q: Float[Array, "2"], eta_s=DEFAULT_ETA_S):
    """Υ(q) = −Γ(q) ∇φ_T(q) (SPEC §6, eq. [23]) at one point q (2,); 0 at the goal and off free space."""
    return field_parts(world, goal_pose, q, eta_s)["upsilon"]


def oriented_jacobian_point(world: World, goal_pose: Float[Array, "3"], q: Float[Array, "2"],
                            eta_s=DEFAULT_ETA_S):
    """J_Υ(q) = ∂Υ/∂q (2, 2) by jax.jacfwd; J[i, j] = ∂Υ_i/∂q_j. Finite everywhere (zero off free space)."""
    return jax.jacfwd(oriented_point, argnums=2)(world, goal_pose, q, eta_s)


def oriented_directional(world, goal_pose, q, direction, eta_s=DEFAULT_ETA_S):
    """(Υ(q), J_Υ(q) · direction) in one forward-mode pass (a JVP): what the controller's feed-forward
    term of eq. [24b] needs, at ~half the cost of the full Jacobian."""
    return jax.jvp(lambda p: oriented_point(world, goal_pose, p, eta_s), (q,), (direction,))


def _parts_batch_fn(world, goal_pose, qs, eta_s):
    """:func:`field_parts` at a batch qs (m, 2) through the tiled batch kernel
    (:func:`htjax.fields.potential_and_gradient_batch`: give qs in Morton order); the same values as the point
    form to round-off."""
    phi, grad = potential_and_gradient_batch(world, qs, goal_pose[:2])
    return jax.vmap(lambda x, f, g: parts_from_gradient(world, goal_pose, x, f, g, eta_s))(qs, phi, grad)


def oriented_directional_batch(world, goal_pose, qs, directions, eta_s=DEFAULT_ETA_S):
    """:func:`oriented_directional` at a batch of points qs (m, 2) with one direction each (m, 2), through the
    tiled batch kernel (purge steps skipped per tile: give qs in Morton order). The points are independent, so
    one JVP of the batch map along the directions gives every point's J_Υ · direction. The same values as the
    point form to round-off."""
    return jax.jvp(lambda p: _parts_batch_fn(world, goal_pose, p, eta_s)["upsilon"], (qs,), (directions,))


# ---------------------------------------------------------------------------------------------- public API
# The grid API runs the tiled batch kernel on Morton-sorted points (htjax.api.run_batched(spatial=True)).


@eqx.filter_jit
def _field_batch(world, goal_pose, qs, eta_s):
    return _parts_batch_fn(world, goal_pose, qs, eta_s)["upsilon"]


@eqx.filter_jit
def _jacobian_batch(world, goal_pose, qs, eta_s):
    """(Υ, J_Υ) with J[:, i, j] = ∂Υ_i/∂q_j: one JVP of the batch map per input axis."""
    f = lambda p: _parts_batch_fn(world, goal_pose, p, eta_s)["upsilon"]  # noqa: E731
    basis = jnp.broadcast_to(jnp.eye(2)[:, None, :], (2,) + qs.shape)
    ups, cols = jax.vmap(lambda v: jax.jvp(f, (qs,), (v,)), out_axes=(None, 0))(basis)
    return ups, jnp.moveaxis(cols, 0, -1)


@eqx.filter_jit
def _parts_batch(world, goal_pose, qs, eta_s):
    return _parts_batch_fn(world, goal_pose, qs, eta_s)


def check_goal_pose(world: World, goal_pose: npt.ArrayLike, name: str = "goal_pose") -> np.ndarray:
    """A finite (x, y, θ) whose position is free; returns it as float64 (3,). Raises ValueError."""
    try:
        g = np.asarray(goal_pose, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite (x, y, theta), got {name}={goal_pose!r}") from None
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ValueError(f"{name} must be a finite (x, y, theta), got {name}={goal_pose!r}")
    if not bool(world.is_free_np(g[:2])):
        raise ValueError(f"{name}={tuple(g.tolist())} is not in free space "
                         "(inside an inflated obstacle or outside the deflated workspace)")
    return g


def check_eta_s(eta_s) -> float:
    """η_s must be a number in (0, 1) (SPEC §6)."""
    try:
        e = float(eta_s)
    except (TypeError, ValueError):
        raise ValueError(f"eta_s must be a number in (0, 1), got eta_s={eta_s!r}") from None
    if not (0.0 < e < 1.0):
        raise ValueError(f"eta_s must lie in (0, 1), got eta_s={eta_s!r}")
    return e


def _run_oriented(fn, world, g, pts, eta_s):
    """Batched call with the goal pose and η_s as extra arguments, padded with the goal position."""
    g = jnp.asarray(g, jnp.float64)
    return run_batched(fn, world, g, jnp.asarray(pts), jnp.asarray(eta_s, jnp.float64), pad=g[:2],
                       spatial=True)


def oriented_field(world: World, goal_pose: npt.ArrayLike, q: npt.ArrayLike,
                   eta_s: float = DEFAULT_ETA_S) -> jax.Array:
    """Υ(q) = −Γ(q)∇φ_T(q) (SPEC §6, eqs. [20]–[23]) at points q of shape (..., 2).

    Args:
        world: the world.
        goal_pose: (x_G, y_G, θ_G) [m, m, rad]; the position must be free.
        q: query points (..., 2) [m]; off free space Υ = 0.
        eta_s: η_s ∈ (0, 1) of the switch s_d (default 0.5).

    Returns:
        Υ, shape (..., 2). ‖Υ‖ = ‖∇φ_T‖ (Γ is a rotation).

    Raises:
        ValueError: naming the argument, for a bad world, goal pose, η_s or points.
    """
    check_world(world)
    g = check_goal_pose(world, goal_pose)
    e = check_eta_s(eta_s)
    pts, lead = points_array("q", q)
    return _run_oriented(_field_batch, world, g, pts, e).reshape(lead + (2,))


def oriented_jacobian(world: World, goal_pose: npt.ArrayLike, q: npt.ArrayLike,
                      eta_s: float = DEFAULT_ETA_S) -> tuple[jax.Array, jax.Array]:
    """(Υ(q), J_Υ(q)) with J_Υ = ∂Υ/∂q by jax.jacfwd, J[..., i, j] = ∂Υ_i/∂q_j; shapes (..., 2), (..., 2, 2).

    Γ jumps across the ray ahead of the goal (q̃₂ = 0, q̃₁ > 0) and where δ = 0 while 0 < s_d < 1 (SPEC §6);
    there J_Υ is the one-sided derivative.
    """
    check_world(world)
    g = check_goal_pose(world, goal_pose)
    e = check_eta_s(eta_s)
    pts, lead = points_array("q", q)
    ups, jac = _run_oriented(_jacobian_batch, world, g, pts, e)
    return ups.reshape(lead + (2,)), jac.reshape(lead + (2, 2))


def oriented_field_parts(world: World, goal_pose: npt.ArrayLike, q: npt.ArrayLike,
                         eta_s: float = DEFAULT_ETA_S) -> dict:
    """All intermediates of SPEC §6 (φ, ∇φ, s_d, δ, q̃, z₁, z₂, Γ's angle, Γ, Υ) at points (..., 2)."""
    check_world(world)
    g = check_goal_pose(world, goal_pose)
    e = check_eta_s(eta_s)
    pts, lead = points_array("q", q)
    out = _run_oriented(_parts_batch, world, g, pts, e)
    return {k: v.reshape(lead + v.shape[1:]) for k, v in out.items()}
