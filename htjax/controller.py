"""The harmonic-tracking controller of a unicycle (SPEC §7, paper eqs. [3], [24], [25]).

Unicycle [3]: ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω. With Υ the oriented field of :mod:`htjax.oriented`,
θ_Υ = atan2(Υ₂, Υ₁), J_Υ = ∂Υ/∂q (autodiff) and Θ = (cos θ, sin θ):

    v = k_v tanh(‖q − q_G‖) · a(θ − θ_Υ)                                          [24a] + safety factor
    ω = −k_ω wrap(θ − θ_Υ) + v (Υ₁ (J_Υ Θ)₂ − Υ₂ (J_Υ Θ)₁) / ‖Υ‖²                [24b]

then v is clipped to [0, v_max] and ω to [−ω_max, ω_max]. The second term of ω is θ̇_Υ along the
motion q̇ = vΘ; J_Υ Θ is one forward-mode JVP (equal to jax.jacfwd's J_Υ times Θ, tested).

**Safety change (the only departure from the paper).** The plain law [24a] drives at full speed whatever
the heading, so a robot that starts facing an obstacle close by drives into it before ω has turned it
(tested: ``alignment=0``). We scale v by the alignment with Υ,

    a(e) = 1 − α + α max(0, cos e),   e = θ − θ_Υ,   α = ``alignment`` ∈ [0, 1] (default 1),

so with α = 1 the robot never moves against Υ: it turns on the spot while |e| ≥ π/2. Why this suffices
in continuous time: where Γ = I (s_d = 0, numerically wherever φ ≳ 0.9) Υ = −∇φ, so
dφ/dt = ∇φ·vΘ = −v ‖∇φ‖ cos e ≤ 0: φ cannot climb to μ, i.e. the robot cannot reach an obstacle boundary.
α is a PyTree leaf like the gains, so it can be tuned or differentiated (α = 0 is the paper's law).
In discrete time this is not enough with the current engine: φ rises to μ only in a thin layer at some
boundaries (SPEC §5) and a 5 cm step can jump it. The rollout therefore also applies a *step guard*
(``guard`` = 1): the linear step is halved (up to 6 times, then 0) while its end would leave free space
(free_margin ≤ 0, the exact inflated geometry); the heading still turns. Sampled poses are then always free.

**Clearance barrier** (off by default). Where the caller gives the guard the boundaries of free space
(:func:`htjax.rollouts.rollout` does; a mission's guard does not, its known world changes) and
``barrier_rate`` γ > 0, the guard also applies a discrete-time control barrier function on the clearance h
(the distance to the boundary of free space, :func:`htjax.rollouts.boundary_distance`): a step is accepted
only if it ends with

    h(q_{k+1}) − m ≥ (1 − γ dt)(h(q_k) − m)   where h(q_k) > m,     h(q_{k+1}) ≥ h(q_k)   elsewhere,

m = ``barrier_margin`` (default 2 mm), γ dt capped at 1. A robot may approach a boundary at most
geometrically, so along a rollout h ≥ min(h(q₀), m): the clearance never falls below the margin, or below
the start's if that is smaller. Measured 2026-12-23 (256 random starts, 200 s, the first region's goal pose)
with γ = 4 /s, m = 2 mm and α = 1: the same reach as without it (cluttered 100%, hardware 100%, office 12.5%;
office at K = 50 95.3 → 94.9%), 0 collisions, and the 5th percentile of the minimum clearances 0.9 → 4.2 mm
(cluttered), 0.26 → 6.3 mm (hardware). A 1 cm margin is too much for the current engine, whose descent
valleys hug obstacle faces (SPEC §2): cluttered fell to 52.7%, hardware to 91.8%. The barrier makes α < 1
safe (moving on, slowly, while misaligned; the guard alone let robots do so along a wall at 1e-7 m): office
at K = 50 with α = 0.9 reaches 100%, 0 collisions, no clearance below the start's (5th percentile 2e-6 m
without the barrier, 5.6 mm with it; tests/test_rollouts.py). It is off by default because it costs: the
guard measures every candidate step end's clearance (office, 1,024 robots × 100 steps, back to back on a
busy machine: 59–73k robot-steps/s off, 42–44k on; off, the same as before the barrier existed; with the
face slide below, on a quiet machine: office 92.4k off, 38.4k on, hardware 143k and 51.9k; since a rollout
finds each pose's nearest boundary runs once per step and the slide's probes run tiled: office ~103k off,
~70k on).
Missions keep α = 1: along short tree segments α = 0.9 was slower (office oracle mission, without the
barrier: 96 → 122 s; at K = 50, 384 s).

**Face slide** (part of the barrier, so off by default). The barrier stops a robot at the margin where the
field meets a face head-on, and in office the valley that leads to d3 runs within 0.01 mm of a face, so the
field does so 6–14 cm out: with the barrier alone 63% of office's robots reached d3 (K = 30, α = 0.95). With
the barrier on, the controller therefore turns the reference direction along the face where the robot is
within SLIDE_LAYER (1 cm) of the margin and Υ points into the face within ~45° of its normal, to the side
where φ is lower 2 cm along the face (:func:`slide_filter`, :func:`htjax.rollouts.barrier_wall`; n = ∇h by
autodiff of the clearance). Below half the layer the direction is lifted off the face (slope up to
SLIDE_LIFT at the margin): along the bare tangent, robots crept with their heading ~0.01 rad into the face,
and the barrier let them move ever less. A rollout latches the side while the robot stays on about the same
face (:data:`htjax.rollouts.SLIDE_SAME_FACE`): where the two ways along a face are about as good, φ's
comparison flipped from step to step and robots shuttled. Measured 2026-12-23, 256 starts per region, 200 s,
γ = 4, 0 collisions, reach % per region:

| setting | slide, lift and latch | slide alone | barrier alone |
|---|---|---|---|
| office p1 p2 d1 d2 d3 u1, K = 30, α = .95 | all 100 | 100 100 100 100 91.0 100 | 100 100 100 100 62.9 87.5 |
| office, K = 30, α = 1 | 96.5 86.7 100 99.6 74.6 100 | 96.5 82.0 100 99.6 69.5 98.8 | |
| cluttered d1 d2 d3 d4, α = 1 | 100 94.1 100 43.4 | 100 94.1 100 29.3 | 100 94.1 100 23.8 |
| hardware p1 d1 d2 d3, α = 1 | 100 100 100 97.3 | 100 100 100 97.3 | 100 100 100 97.3 |

The 5th-percentile clearance stays ≥ 2.0 mm throughout. Without the ~45° gate, turning every inward field,
cluttered's d1 fell to 60%: robots shuttled along a face where φ's minimum along it is not the way on.
office's scenario file sets this robot (the barrier, α = 0.95) for its rollouts
(:attr:`htjax.scenario.Scenario.rollout_robot`).

**Feed-forward limit.** Along walls the field turns sharply over millimetres (the conditioning problem of
SPEC §2), and the term v·dθ_Υ/ds then alternates in sign at the ω limit, step after step (bang-bang
chattering: ~60 reversals on a 4 m path in ``hardware``). The term is clipped to ±``ff_max``
(default 1 rad/s); it is unchanged where the field is smooth (|v·dθ_Υ/ds| < ff_max).

Waypoints [25]: for oriented waypoints v_n = (q_n, θ_n), n = 0..W−1, and the current index n,

    u = u(q, v_n) + η_ε(‖q − q_n‖) (u(q, v_{n+1}) − u(q, v_n)),   η_ε(x) = ½(1 + tanh(k_s (ε − x))),

for u ∈ {v, ω}; the index advances to n + 1 once ‖q − q_n‖ < ε (the robot "enters the vicinity" of v_n,
paper §4.1.4). At the last waypoint u = u(q, v_{W−1}). Paper: k_s = 2.0 m⁻¹, ε = 0.1 m. At the advance
the blend weight falls from η_ε(ε) = ½ to η_ε(‖q − q_{n+1}‖) ≈ 0, so u jumps by ≈ ½(u_{n+1} − u_n); a
larger k_s makes η_ε ≈ 1 inside ε and the jump small.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

import htjax._config  # noqa: F401
from htjax.numerics import safe_atan2, safe_div, safe_norm, safe_unit, wrap_angle
from htjax.oriented import (
    DEFAULT_ETA_S,
    oriented_directional,
    oriented_directional_batch,
    potential_and_gradient_point,
)


class Robot(eqx.Module):
    """Controller gains and robot limits (SPEC §7). Every field is a float64 scalar array (a PyTree leaf),
    so a later optimiser can differentiate a rollout with respect to any of them; build with
    :func:`make_robot`, which validates.

    Attributes:
        k_v: linear gain k_v [m/s] of eq. [24a] (paper 1.0).
        k_w: angular gain k_ω [1/s] of eq. [24b] (paper 0.8).
        v_max: linear velocity limit [m/s].
        w_max: angular velocity limit [rad/s].
        eta_s: η_s ∈ (0, 1) of the oriented field's switch s_d (SPEC §6).
        k_s: gain of the waypoint switch η_ε [1/m] (eq. [25], paper 2.0).
        eps: waypoint switching margin ε [m] (eq. [25], paper 0.1).
        alignment: α ∈ [0, 1] of the safety factor a(e) (1: on, 0: the paper's plain law).
        ff_max: limit [rad/s] on the feed-forward term v·dθ_Υ/ds of ω (see the module docstring).
        guard: 1 turns the discrete-time step guard on, 0 off (see :mod:`htjax.rollouts`).
        barrier_rate: γ [1/s] of the step guard's clearance barrier (0: off; see the module docstring).
        barrier_margin: m [m], the clearance the barrier keeps (see the module docstring).
    """

    k_v: Float[Array, ""]
    k_w: Float[Array, ""]
    v_max: Float[Array, ""]
    w_max: Float[Array, ""]
    eta_s: Float[Array, ""]
    k_s: Float[Array, ""]
    eps: Float[Array, ""]
    alignment: Float[Array, ""]
    ff_max: Float[Array, ""]
    guard: Float[Array, ""]
    barrier_rate: Float[Array, ""]
    barrier_margin: Float[Array, ""]


_POSITIVE = ("k_v", "k_w", "v_max", "w_max", "k_s", "eps", "ff_max")


def make_robot(k_v: float = 1.0, k_w: float = 0.8, v_max: float = 1.0, w_max: float = 3.0,
               eta_s: float = DEFAULT_ETA_S, k_s: float = 2.0, eps: float = 0.1,
               alignment: float = 1.0, ff_max: float = 1.0, guard: float = 1.0, barrier_rate: float = 0.0,
               barrier_margin: float = 0.002) -> Robot:
    """A validated :class:`Robot` (plain Python, before anything is traced).

    Defaults: the paper's gains k_v = 1.0, k_ω = 0.8, k_s = 2.0, ε = 0.1; v_max = 1 m/s; ω_max = 3 rad/s;
    η_s = 0.5 (SPEC §6); the safety factor on (α = 1); the clearance barrier off (γ = 0; with γ > 0 its
    margin m = 2 mm).

    Raises:
        ValueError: naming the parameter, if any value is not finite, a positive one is ≤ 0, η_s ∉ (0, 1)
            α ∉ [0, 1], or barrier_rate or barrier_margin < 0.
    """
    vals = dict(k_v=k_v, k_w=k_w, v_max=v_max, w_max=w_max, eta_s=eta_s, k_s=k_s, eps=eps,
                alignment=alignment, ff_max=ff_max, guard=guard, barrier_rate=barrier_rate,
                barrier_margin=barrier_margin)
    check_robot_values(vals)
    return Robot(**{k: jnp.asarray(float(v), jnp.float64) for k, v in vals.items()})


def check_robot_values(vals: dict) -> None:
    """Validate robot parameters given as a name -> value dict (concrete numbers). Raises ValueError."""
    for name, v in vals.items():
        try:
            f = float(np.asarray(v))
        except (TypeError, ValueError, jax.errors.ConcretizationTypeError):
            raise ValueError(f"robot parameter {name} must be a concrete finite number, "
                             f"got {name}={v!r}") from None
        if not math.isfinite(f):
            raise ValueError(f"robot parameter {name} must be finite, got {name}={f!r}")
        if name in _POSITIVE and f <= 0:
            raise ValueError(f"robot parameter {name} must be > 0, got {name}={f!r}")
        if name == "eta_s" and not 0 < f < 1:
            raise ValueError(f"robot parameter eta_s must lie in (0, 1), got eta_s={f!r}")
        if name in ("alignment", "guard") and not 0 <= f <= 1:
            raise ValueError(f"robot parameter {name} must lie in [0, 1], got {name}={f!r}")
        if name in ("barrier_rate", "barrier_margin") and f < 0:
            raise ValueError(f"robot parameter {name} must be ≥ 0, got {name}={f!r}")


def check_robot(robot) -> Robot:
    """ValueError unless ``robot`` is a :class:`Robot` with valid concrete values."""
    if not isinstance(robot, Robot):
        raise ValueError(f"robot must be an htjax Robot (see make_robot), got {type(robot).__name__}")
    check_robot_values({k: getattr(robot, k) for k in Robot.__dataclass_fields__})
    return robot


def track_control(robot: Robot, world, goal_pose: Float[Array, "3"], pose: Float[Array, "3"], wall=None):
    """(v, ω) of eq. [24] with the safety factor, for one pose (x, y, θ) and one goal pose; ``wall``: see
    :func:`slide_filter`.

    Finite everywhere: at the goal Υ = 0 and the feed-forward term is 0 (:func:`htjax.numerics.safe_div`).

    Returns:
        (v [m/s], ω [rad/s]), scalars, after the velocity limits.
    """
    q, theta = pose[:2], pose[2]
    heading = jnp.stack([jnp.cos(theta), jnp.sin(theta)])
    ups, j_theta = oriented_directional(world, goal_pose, q, heading, robot.eta_s)  # Υ, J_Υ Θ
    return control_from_field(robot, goal_pose, pose, ups, j_theta, wall)


def track_control_batch(robot: Robot, world, goal_pose: Float[Array, "3"], poses: Float[Array, "B 3"],
                        walls=None):
    """:func:`track_control` for a batch of poses (B, 3) and one goal, with Υ and J_Υ Θ from the tiled batch
    kernel (:func:`htjax.oriented.oriented_directional_batch`; give the poses in Morton order).
    (v, ω) (B,) each."""
    heading = jnp.stack([jnp.cos(poses[:, 2]), jnp.sin(poses[:, 2])], -1)
    ups, j_theta = oriented_directional_batch(world, goal_pose, poses[:, :2], heading, robot.eta_s)
    law = jax.vmap(control_from_field, in_axes=(None, None, 0, 0, 0, 0))
    return law(robot, goal_pose, poses, ups, j_theta, walls)


SLIDE_LAYER = 0.01  # [m] above the barrier's margin: where a field that meets a face turns along it
SLIDE_LIFT = 0.3  # outward slope of the slide's direction at the margin (~17°), fading to 0 at half the layer
HEAD_ON = 0.7  # the slide starts where −n·Υ/‖Υ‖ > HEAD_ON (the field within ~45° of the face's inward normal)


def slide_filter(ups, j_theta, wall):
    """The barrier's face slide (see the module docstring): (Υ', J' Θ) for :func:`control_from_field`.

    ``wall`` = (h − m, n, side): the clearance above the barrier's margin, its gradient n (unit, pointing away
    from the face) and the side (±1) of the face's tangent t = side·(−n₂, n₁) along which φ is lower. With
    λ = clip(2 − 2 (h − m)/SLIDE_LAYER, 0, 1) · clip((−n·Υ̂ − HEAD_ON)/0.2, 0, 1) the reference becomes
    (1 − λ) Υ̂ + λ t and the feed-forward fades with 1 − λ; where λ = 0 (in particular with the barrier off,
    wall = (1, 0, 0)) Υ and J_Υ Θ are returned bit for bit.
    """
    hm, n, side = wall
    u_hat = safe_unit(ups)
    near = jnp.clip(2.0 - 2.0 * hm / SLIDE_LAYER, 0.0, 1.0)
    lam = near * jnp.clip((-(n @ u_hat) - HEAD_ON) / 0.2, 0.0, 1.0)
    lift = SLIDE_LIFT * jnp.clip(1.0 - 2.0 * hm / SLIDE_LAYER, 0.0, 1.0)
    t = safe_unit(side * jnp.stack([-n[1], n[0]]) + lift * n)
    u = (1.0 - lam) * u_hat + lam * t
    du = (1.0 - lam) * j_theta / jnp.maximum(safe_norm(ups), 1e-300)
    on = lam > 0
    return jnp.where(on, u, ups), jnp.where(on, du, j_theta)


def control_from_field(robot: Robot, goal_pose, pose, ups, j_theta, wall=None):
    """(v, ω) of eq. [24] given Υ(q) and J_Υ(q) Θ at the pose; ``wall``: the barrier's face slide
    (:func:`slide_filter`), None for none."""
    q, theta = pose[:2], pose[2]
    if wall is not None:
        ups, j_theta = slide_filter(ups, j_theta, wall)
    theta_ups = safe_atan2(ups[1], ups[0])
    err = wrap_angle(theta - theta_ups)
    align = 1.0 - robot.alignment + robot.alignment * jnp.maximum(jnp.cos(err), 0.0)
    v = jnp.clip(robot.k_v * jnp.tanh(safe_norm(q - goal_pose[:2])) * align, 0.0, robot.v_max)
    rate = safe_div(ups[0] * j_theta[1] - ups[1] * j_theta[0], ups @ ups)  # dθ_Υ/ds along Θ
    w = jnp.clip(-robot.k_w * err + jnp.clip(v * rate, -robot.ff_max, robot.ff_max),
                 -robot.w_max, robot.w_max)
    return v, w


def gradient_control(robot: Robot, world, goal_pose: Float[Array, "3"], pose: Float[Array, "3"], wall=None):
    """(v, ω) tracking −∇φ with no heading control at the goal: the navigation-function baseline (the
    paper's "NF" in Table 1). Like :func:`track_control` with Υ replaced by −∇φ and no feed-forward term:
    v = k_v tanh(‖q − q_G‖) a(θ − θ_∇), ω = −k_ω wrap(θ − θ_∇), θ_∇ = atan2(−∇φ); the goal heading
    ``goal_pose[2]`` is ignored; ``wall``: the barrier's face slide (:func:`slide_filter`) of −∇φ, or None.
    """
    q, theta = pose[:2], pose[2]
    _, grad = potential_and_gradient_point(world, q, goal_pose[:2])
    ref = -grad
    if wall is not None:
        ref, _ = slide_filter(ref, jnp.zeros_like(ref), wall)
    theta_ref = safe_atan2(ref[1], ref[0])
    err = wrap_angle(theta - theta_ref)
    align = 1.0 - robot.alignment + robot.alignment * jnp.maximum(jnp.cos(err), 0.0)
    v = jnp.clip(robot.k_v * jnp.tanh(safe_norm(q - goal_pose[:2])) * align, 0.0, robot.v_max)
    w = jnp.clip(-robot.k_w * err, -robot.w_max, robot.w_max)
    return v, w


def line_control(robot: Robot, goal_xy: Float[Array, "2"], pose: Float[Array, "3"],
                 cone: float = 0.1, gain: float = 4.0):
    """(v, ω) that drive a straight line to ``goal_xy``, turning on the spot first: the mission's fallback
    on a segment whose field the robot cannot track (see :meth:`htjax.mission._Mission._check_target`).
    Not a navigation law: it is used only along a segment checked free beforehand, and the step guard
    still applies.

    θ_ref = atan2(q_G − q), e = wrap(θ − θ_ref): ω = clip(−``gain`` e, ±ω_max) and
    v = clip(k_v ‖q − q_G‖, 0, v_max) · max(0, 1 − |e|/``cone``): the robot moves only while its
    heading is within ``cone`` rad of the goal's bearing. Measured at dt = 0.05 s on a 1.3 m segment, from
    any start heading: it stays within 9 mm of the segment and arrives in 3.5–4.7 s (tested).
    """
    q, theta = pose[:2], pose[2]
    d = goal_xy - q
    dist = safe_norm(d)
    err = wrap_angle(theta - safe_atan2(d[1], d[0]))
    v = jnp.clip(robot.k_v * dist, 0.0, robot.v_max) * jnp.maximum(0.0, 1.0 - jnp.abs(err) / cone)
    w = jnp.clip(-gain * err, -robot.w_max, robot.w_max)
    return v, w


def waypoint_switch(robot: Robot, dist: Float[Array, ""]) -> Float[Array, ""]:
    """η_ε(x) = ½(1 + tanh(k_s (ε − x))) of eq. [25]."""
    return 0.5 * (1.0 + jnp.tanh(robot.k_s * (robot.eps - dist)))


def waypoint_control(robot: Robot, world, waypoints: Float[Array, "W 3"], index: Int[Array, ""],
                     pose: Float[Array, "3"], law=track_control, wall=None):
    """(v, ω) of eq. [25] towards waypoint ``index`` of ``waypoints`` (W, 3), blended with the next one.

    W is static: with W = 1 this is ``law`` (no second field evaluation). ``law`` (static) is
    :func:`track_control` (the oriented field) or :func:`gradient_control` (the NF baseline).
    """
    w_count = waypoints.shape[0]
    if w_count == 1:
        # index is 0: an unbatched goal, so its images are computed once per batch, not per robot
        return law(robot, world, waypoints[0], pose, wall)
    current = waypoints[index]
    v_n, w_n = law(robot, world, current, pose, wall)
    nxt = waypoints[jnp.minimum(index + 1, w_count - 1)]
    v_m, w_m = law(robot, world, nxt, pose, wall)
    eta = jnp.where(index < w_count - 1, waypoint_switch(robot, safe_norm(pose[:2] - current[:2])), 0.0)
    return v_n + eta * (v_m - v_n), w_n + eta * (w_m - w_n)


def next_index(robot: Robot, waypoints: Float[Array, "W 3"], index: Int[Array, ""], q: Float[Array, "2"]):
    """The waypoint index after a step ending at q: n + 1 once ‖q − q_n‖ < ε (never past the last)."""
    close = safe_norm(q - waypoints[index, :2]) < robot.eps
    return jnp.where(close & (index < waypoints.shape[0] - 1), index + 1, index)
