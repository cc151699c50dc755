"""Differentiable tuning of λ, ξ, η_s, k_v, k_ω and the edge-cost weights w (SPEC §3, §2, §6, §7, §8).

**The differentiable rollout.** :mod:`htjax.rollouts` is built for metrics (host-side chunking, a discrete
step guard, hard stops at the goal and at a collision). Here a *fixed-horizon* lax.scan integrates the
same unicycle (:func:`htjax.rollouts.unicycle_step`, the exact arc of eq. [3]) under the same controller
(:func:`htjax.controller.track_control`, eqs. [24a]–[24b] with the alignment factor and the feed-forward
limit), without the guard, and with one smooth change: the controls are multiplied by the gate

    g(q, θ) = 1 − a(q, θ),   a = σ((r_G − ‖q − q_G‖)/τ_q) · σ((h_G² − 2(1 − cos(θ − θ_G)))/τ_θ),

a smooth "has arrived" indicator (σ the logistic function, r_G = 0.05 m and h_G = 0.1 rad the tolerances
of :func:`htjax.rollout`), so a robot that has arrived stays put, as ``stop_at_goal`` does, but
differentiably. A robot whose pose leaves free space (free_margin ≤ 0) is frozen there and counted as
collided (a mask, like the metrics rollout). The gradient is forward mode (:func:`_value_and_jacfwd`): one
tangent per scalar parameter (~12) travels with the primal through the scan, so nothing is stored for a
backward pass; reverse mode (a checkpointed scan) took 2.6× longer to trace and compile and ran 5× slower.

**Costs** (per robot, then averaged over the batch; dt the step, T the horizon, (v_t, ω_t) the gated
controls):

    path length   L   = Σ_t v_t dt                                             [m]
    time to goal  T_G = Σ_t g(q_t, θ_t) dt   (time not yet arrived: the soft time_to_reach)   [s]
    effort        E   = Σ_t ω_t² dt                                            [rad²/s]
    oscillation   O   = Σ_t (ω_t − ω_{t−1})² dt   (0 for a constant turn; a bang-bang weave at
                        ±3 rad/s adds 36 dt per step)                          [rad²/s]
    clearance     C   = Σ_t ((c₀ − c_t)_+ / c₀)² dt,  c_t the signed distance from q_t to the boundary of
                        free space (negative inside an inflated obstacle), c₀ = ``clearance_margin``  [s]
    final error   F   = ‖q_T − q_G‖ + (1 − cos(θ_T − θ_G))                     [m, 1]
    edge model    M   = (d + wᵀQ − γ*)²,  the residual of the edge cost of SPEC §8 (eq. [26]) for the
                        edge from the start pose to the goal: d = ‖q₀ − q_G‖, Q = (|wrap(θ_Υ(q₀) − θ₀)|,
                        |wrap(θ(q_G − q₀) − θ_G)|), γ* = L (the measured path length, under stop_gradient:
                        a measurement, so this term's gradient reaches w only; with weight ``model`` > 0 the
                        gradient for the other parameters is the semi-gradient with γ* held fixed)

and the total is the weighted sum with :class:`CostWeights`. Every term is smooth in the parameters except
where a trajectory crosses a kink of the controller (the velocity clips, max(cos e, 0), wrap at ±π): a
set of measure zero, and the gradients agree with central finite differences (tested).

**Parameters.** :class:`Params` holds the tunable values as float64 array leaves: λ (world.lam), ξ per
depth level (world.xi), η_s, k_v, k_ω (the robot's) and w (2,). :func:`apply_params` writes them into a
World and a Robot with eqx.tree_at, so nothing is closed over and nothing recompiles when they change.
The optimiser works on unconstrained coordinates (:func:`to_unconstrained`): ln λ, ln ξ, ln k_v, ln k_ω,
logit η_s, and w itself, projected after every step onto :data:`BOUNDS`.

**Valid ranges (BOUNDS).** λ ∈ [6, 100] and ξ_d ∈ [0.01, 10] (every level). How they were chosen: SPEC §3
validated λ = 3, 10, 30 in a prototype, and the as-written switch needs λ ≈ 1e16 with µm-thin layers (large
λ sharpens the switches and worsens the conditioning: not a regime to drift into). On this engine the chain's
Jacobian det ∂Φ_T/∂q was checked at 4000 random free points of office and cluttered (capacity-32 worlds, the
first region as goal) for λ ∈ {1, 3, 4, 5, 10, 100, 300}: λ = 1 folds (1–2 points of 2000), λ = 3 and 4 fold
cluttered (3 and 1 points of 4000), λ = 5 and every larger λ tried showed no fold and no non-finite value.
The box keeps a margin above λ = 5. ξ is the compact purge switch's σ = A/(A + ξ β̂) (SPEC §2 as
corrected here): every ξ > 0 gives an exact, fold-free purge, and the box keeps it where φ still rises
monotonically to 1 at the boundaries (ξ ≤ 3) and plain descents keep their rate (ξ ≥ 0.03; default 0.1).
η_s ∈ [0.05, 0.95] ((0, 1) by SPEC §6),
k_v ∈ [0.1, 5] m/s, k_ω ∈ [0.1, 10] 1/s, w ∈ [0, 10]² (w > 0, paper §4.1.3).
"""

import dataclasses
import math
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt
import optax
from jaxtyping import Array, Float

import htjax._config  # noqa: F401
from htjax.controller import Robot, check_robot, make_robot, track_control
from htjax.fields import free_margin
from htjax.numerics import safe_atan2, safe_norm, wrap_angle
from htjax.oriented import check_world, oriented_point
from htjax.rollouts import (  # noqa: F401
    Boundaries,
    _as_waypoints,
    _positive,
    check_poses,
    padded_boundaries,
    signed_clearance,
    unicycle_step,
)
from htjax.world import World

# ------------------------------------------------------------------------------------------ parameters

PARAM_NAMES = ("lambda", "xi", "eta_s", "k_v", "k_w", "w")
_ALIASES = {"lam": "lambda", "kv": "k_v", "kw": "k_w", "etas": "eta_s", "eta": "eta_s"}

BOUNDS = {  # natural-value box of each parameter (see the module docstring for how it was chosen)
    "lambda": (6.0, 100.0),
    "xi": (0.01, 10.0),
    "eta_s": (0.05, 0.95),
    "k_v": (0.1, 5.0),
    "k_w": (0.1, 10.0),
    "w": (0.0, 10.0),
}
DEFAULT_W = (0.1, 0.1)  # SPEC §8: w initially (0.1, 0.1)


class Params(eqx.Module):
    """The tunable parameters (natural values), all float64 array leaves.

    Attributes:
        lam: λ of the star→sphere switches (SPEC §3) [1].
        xi: ξ per depth level (SPEC §2), shape (D,).
        eta_s: η_s ∈ (0, 1) of the oriented field's switch s_d (SPEC §6).
        k_v: linear gain of eq. [24a] [m/s].
        k_w: angular gain of eq. [24b] [1/s].
        w: edge-cost weights of eq. [26] (SPEC §8), shape (2,).
    """

    lam: Float[Array, ""]
    xi: Float[Array, " D"]
    eta_s: Float[Array, ""]
    k_v: Float[Array, ""]
    k_w: Float[Array, ""]
    w: Float[Array, "2"]


def params_of(world: World, robot: Robot | None = None, w: npt.ArrayLike = DEFAULT_W) -> Params:
    """The current values of a World and a Robot (default :func:`htjax.controller.make_robot`) as Params."""
    check_world(world)
    robot = make_robot() if robot is None else check_robot(robot)
    f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    return Params(lam=f(world.lam), xi=f(world.xi), eta_s=f(robot.eta_s), k_v=f(robot.k_v), k_w=f(robot.k_w),
                  w=f(np.asarray(w, np.float64).reshape(2)))


def apply_params(params: Params, world: World, robot: Robot) -> tuple[World, Robot]:
    """World and Robot with λ, ξ, η_s, k_v, k_ω replaced by the (possibly traced) values of ``params``."""
    world = eqx.tree_at(lambda w: (w.lam, w.xi), world, (params.lam, params.xi))
    robot = eqx.tree_at(lambda r: (r.eta_s, r.k_v, r.k_w), robot, (params.eta_s, params.k_v, params.k_w))
    return world, robot


def to_unconstrained(params: Params) -> dict:
    """The optimiser's coordinates: ln λ, ln ξ, logit η_s, ln k_v, ln k_ω, w (a dict keyed by PARAM_NAMES)."""
    return {"lambda": jnp.log(params.lam), "xi": jnp.log(params.xi),
            "eta_s": jnp.log(params.eta_s) - jnp.log1p(-params.eta_s),
            "k_v": jnp.log(params.k_v), "k_w": jnp.log(params.k_w), "w": params.w}


def from_unconstrained(z: dict) -> Params:
    """Inverse of :func:`to_unconstrained`."""
    return Params(lam=jnp.exp(z["lambda"]), xi=jnp.exp(z["xi"]), eta_s=jax.nn.sigmoid(z["eta_s"]),
                  k_v=jnp.exp(z["k_v"]), k_w=jnp.exp(z["k_w"]), w=z["w"])


def _unconstrained_bounds(name):
    lo, hi = BOUNDS[name]
    if name in ("lambda", "xi", "k_v", "k_w"):
        return math.log(lo), math.log(hi)
    if name == "eta_s":
        return math.log(lo / (1 - lo)), math.log(hi / (1 - hi))
    return lo, hi


def project(z: dict) -> dict:
    """Clip every unconstrained coordinate present in ``z`` to its box (:data:`BOUNDS`)."""
    return {k: jnp.clip(v, *_unconstrained_bounds(k)) for k, v in z.items()}


def check_params(params: Params, depth_levels: int | None = None) -> Params:
    """ValueError (naming the parameter) unless every value is finite and inside :data:`BOUNDS`."""
    if not isinstance(params, Params):
        raise ValueError(f"params must be htjax.tuning.Params (see params_of), got {type(params).__name__}")
    for name, attr in zip(PARAM_NAMES, ("lam", "xi", "eta_s", "k_v", "k_w", "w"), strict=True):
        v = np.asarray(getattr(params, attr), np.float64)
        lo, hi = BOUNDS[name]
        if not np.all(np.isfinite(v)):
            raise ValueError(f"parameter {name} must be finite, got {name}={v.tolist()}")
        if np.any(v < lo * (1 - 1e-9)) or np.any(v > hi * (1 + 1e-9)):  # exp(ln x) may round past x
            raise ValueError(f"parameter {name} must lie in [{lo:g}, {hi:g}] (the range where the navigation "
                             f"function stays valid, htjax.tuning.BOUNDS), got {name}={v.tolist()}")
    if depth_levels is not None and np.shape(params.xi) != (depth_levels,):
        raise ValueError(f"parameter xi must have one value per depth level ({depth_levels}), "
                         f"got shape {np.shape(params.xi)}")
    return params


def parse_param_names(names) -> tuple[str, ...]:
    """'lambda,xi,kw' or a sequence of names -> canonical names (:data:`PARAM_NAMES`). Raises ValueError."""
    if isinstance(names, str):
        names = [n for n in names.replace(" ", "").split(",") if n]
    out = []
    for n in names:
        key = _ALIASES.get(str(n).lower(), str(n).lower())
        if key not in PARAM_NAMES:
            raise ValueError(f"unknown parameter {n!r}: choose from {', '.join(PARAM_NAMES)} "
                             "(aliases lam, kv, kw, etas)")
        if key not in out:
            out.append(key)
    if not out:
        raise ValueError(f"params must name at least one of {', '.join(PARAM_NAMES)}")
    return tuple(out)


# ------------------------------------------------------------------------------------------ costs


class CostWeights(eqx.Module):
    """Weights of the cost terms (see the module docstring) and the smoothing constants; array leaves."""

    length: Float[Array, ""]
    time: Float[Array, ""]
    effort: Float[Array, ""]
    oscillation: Float[Array, ""]
    clearance: Float[Array, ""]
    final: Float[Array, ""]
    model: Float[Array, ""]
    clearance_margin: Float[Array, ""]  # c₀ [m]
    pos_tol: Float[Array, ""]  # r_G [m]
    heading_tol: Float[Array, ""]  # h_G [rad]
    tau_pos: Float[Array, ""]  # τ_q [m]
    tau_heading: Float[Array, ""]  # τ_θ [rad²]


COST_TERMS = ("length", "time", "effort", "oscillation", "clearance", "final", "model")


def make_cost_weights(length: float = 0.5, time: float = 0.2, effort: float = 0.05, oscillation: float = 0.01,
                      clearance: float = 10.0, final: float = 2.0, model: float = 0.0,
                      clearance_margin: float = 0.05, pos_tol: float = 0.05, heading_tol: float = 0.1,
                      tau_pos: float = 0.01, tau_heading: float = 0.002) -> CostWeights:
    """Validated :class:`CostWeights` (weights ≥ 0, tolerances and temperatures > 0). Raises ValueError."""
    vals = dict(length=length, time=time, effort=effort, oscillation=oscillation, clearance=clearance,
                final=final, model=model)
    out = {}
    for k, v in vals.items():
        f = float(v)
        if not (math.isfinite(f) and f >= 0):
            raise ValueError(f"cost weight {k} must be finite and ≥ 0, got {k}={v!r}")
        out[k] = f
    for k, v in dict(clearance_margin=clearance_margin, pos_tol=pos_tol, heading_tol=heading_tol,
                     tau_pos=tau_pos, tau_heading=tau_heading).items():
        out[k] = _positive(k, v)
    return CostWeights(**{k: jnp.asarray(v, jnp.float64) for k, v in out.items()})


class _Carry(eqx.Module):
    pose: Float[Array, "3"]
    w_prev: Float[Array, ""]
    collided: Array


def arrival(cw: CostWeights, goal: Float[Array, "3"], pose: Float[Array, "3"]) -> Float[Array, ""]:
    """a(q, θ) ∈ (0, 1), the smooth "has arrived" indicator of the module docstring."""
    d = safe_norm(pose[:2] - goal[:2])
    h2 = 2.0 * (1.0 - jnp.cos(pose[2] - goal[2]))
    return (jax.nn.sigmoid((cw.pos_tol - d) / cw.tau_pos)
            * jax.nn.sigmoid((cw.heading_tol**2 - h2) / cw.tau_heading))


TUNING_CAPACITY = 32  # obstacle slots of scenario_world: office (22) and cluttered (20) share one kernel


def scenario_world(scenario, capacity: int = TUNING_CAPACITY) -> World:
    """The World of a :class:`htjax.scenario.Scenario` rebuilt with ``capacity`` obstacle slots, so that
    scenarios of different sizes have the same shapes and share one compiled tuning kernel."""
    params = dict(scenario.params, capacity=capacity)
    return World.build(scenario.workspace, scenario.obstacles, scenario.robot_radius, **params)


def _rollout_batch(robot, world, bounds, cw, goal, poses0, dt, steps: int):
    """Fixed-horizon differentiable rollout of a batch of robots (B, 3): the last carry and the per-step
    (pose, v, ω, Δω, gate, clearance), each (T, B, ...).

    A scan over time of the step vmapped over robots (not a vmap of a per-robot scan): JAX then batches the
    step once, where batching a scan re-batches its whole body until the carries' batch dimensions reach a
    fixed point. The carries start batched (w_prev, collided from pose0) for the same reason."""

    def step(c: _Carry):
        v, w = track_control(robot, world, goal, c.pose)
        gate = 1.0 - arrival(cw, goal, c.pose)
        v, w = gate * v, gate * w
        v, w = jnp.where(c.collided, 0.0, v), jnp.where(c.collided, 0.0, w)
        new = unicycle_step(c.pose, v, w, dt)
        new = jnp.where(c.collided, c.pose, new)
        free = free_margin(world, new[:2]) > 0
        clear = signed_clearance(world, bounds, new[:2])
        out = dict(pose=new, v=v, w=w, dw=w - c.w_prev, gate=gate, clearance=clear)
        return _Carry(pose=new, w_prev=w, collided=c.collided | ~free), out

    def body(c: _Carry, _):
        return jax.vmap(step)(c)

    init = _Carry(pose=poses0, w_prev=0.0 * poses0[:, 2], collided=jnp.isnan(poses0[:, 0]))
    return jax.lax.scan(body, init, None, length=steps)


def edge_features(world, robot, goal, pose0):
    """(d, Q) of eq. [26] for the edge from pose0 to the goal (SPEC §8): d = ‖q₀ − q_G‖,
    Q = (|wrap(θ_Υ(q₀) − θ₀)|, |wrap(θ(q_G − q₀) − θ_G)|)."""
    ups = oriented_point(world, goal, pose0[:2], robot.eta_s)
    dq = goal[:2] - pose0[:2]
    q1 = jnp.abs(wrap_angle(safe_atan2(ups[1], ups[0]) - pose0[2]))
    q2 = jnp.abs(wrap_angle(safe_atan2(dq[1], dq[0]) - goal[2]))
    return safe_norm(dq), jnp.stack([q1, q2])


def rollout_costs(params: Params, world: World, robot: Robot, bounds: Boundaries, cw: CostWeights,
                  goal: Float[Array, "3"], poses0: Float[Array, "B 3"], dt, steps: int) -> dict:
    """Per-robot cost terms (B,) of the differentiable rollout, their weighted ``total`` (B,), the
    ``collided`` flags (B,), ``min_clearance`` (B,) [m], the trajectories ``poses`` (B, T + 1, 3) and the edge
    features ``edge_d`` (B,), ``edge_Q`` (B, 2) of :func:`edge_features` (see the module docstring). Pure:
    differentiate with respect to ``params``."""
    world, robot = apply_params(params, world, robot)
    last, ys = _rollout_batch(robot, world, bounds, cw, goal, poses0, dt, steps)
    ys = {k: jnp.moveaxis(v, 0, 1) for k, v in ys.items()}  # (B, T, ...)

    def one(p0, last, ys):
        fin = last.pose
        length = jnp.sum(ys["v"]) * dt
        d, Q = edge_features(world, robot, goal, p0)
        terms = dict(
            length=length,
            time=jnp.sum(ys["gate"]) * dt,
            effort=jnp.sum(ys["w"] ** 2) * dt,
            oscillation=jnp.sum(ys["dw"][1:] ** 2) * dt,
            clearance=jnp.sum(jnp.maximum(cw.clearance_margin - ys["clearance"], 0.0) ** 2) * dt
            / cw.clearance_margin**2,
            final=safe_norm(fin[:2] - goal[:2]) + (1.0 - jnp.cos(fin[2] - goal[2])),
            model=(d + params.w @ Q - jax.lax.stop_gradient(length)) ** 2,
        )
        total = sum(getattr(cw, k) * terms[k] for k in COST_TERMS)
        return dict(terms, total=total, collided=last.collided, min_clearance=jnp.min(ys["clearance"]),
                    poses=jnp.concatenate([p0[None], ys["pose"]]), edge_d=d, edge_Q=Q)

    return jax.vmap(one)(poses0, last, ys)



# ------------------------------------------------------------------------------------------ the optimiser


KERNEL_TRACES = [0]  # how often the tuning kernel was traced (each trace is a compilation: tests count them)


def _loss(z, world, robot, bounds, cw, goal, poses0, dt, steps: int):
    KERNEL_TRACES[0] += 1  # a Python side effect: runs at trace time only
    out = rollout_costs(from_unconstrained(z), world, robot, bounds, cw, goal, poses0, dt, steps)
    return jnp.mean(out["total"]), out


def _loss_twice(z, *args):
    loss, out = _loss(z, *args)
    return loss, (loss, out)


def _value_and_jacfwd(z, world, robot, bounds, cw, goal, poses0, dt, steps: int):
    """((mean cost, outputs), d mean cost / dz) by forward mode: jax.jacfwd pushes one tangent per scalar of z
    (~12) through the rollout together with the primal. With so few parameters this beats reverse mode
    (measured 2026-12-22 on cluttered, B = 4, T = 60, one core: trace + compile 106 s against 273 s for
    value_and_grad of a jax.checkpoint-ed scan, then 0.40 s against 1.95 s per call; the gradients agree to
    round-off), and it stores no trajectory for a backward pass."""
    args = (world, robot, bounds, cw, goal, poses0, dt, steps)
    g, (loss, out) = jax.jacfwd(_loss_twice, has_aux=True)(z, *args)
    return (loss, out), g


# One compiled kernel per (world capacity, depth levels, batch size, horizon): every parameter is always
# differentiated (one tangent per scalar of z), whatever subset is tuned, so choosing another subset never
# recompiles.
_value_and_grad = eqx.filter_jit(_value_and_jacfwd)

VALUE_TRACES = [0]  # how often the forward-only kernel was traced


def _value(z, world, robot, bounds, cw, goal, poses0, dt, steps: int):
    VALUE_TRACES[0] += 1
    out = rollout_costs(from_unconstrained(z), world, robot, bounds, cw, goal, poses0, dt, steps)
    return jnp.mean(out["total"]), out


# The same costs without the tangents, for evaluations (held-out poses, finite differences): measured on
# cluttered (B = 4, T = 60), trace + compile 33 s against 106 s, then 0.06 s against 0.40 s per call.
_value_only = eqx.filter_jit(_value)


@dataclasses.dataclass
class Problem:
    """A validated tuning problem: the world, the robot, the goal and everything the kernel needs."""

    world: World
    robot: Robot
    bounds: Boundaries
    weights: CostWeights
    goal: jax.Array
    dt: jax.Array
    horizon: int
    batch: int  # robots per kernel call

    def costs(self, z: dict, poses: np.ndarray, grad: bool = True) -> tuple[float, dict, dict | None]:
        """(mean total, per-robot outputs (NumPy), gradient dict) for poses (n, 3), run in batches of
        ``batch`` robots (the last one padded with copies of the first pose and then dropped).
        ``grad=False``: the forward-only kernel, and None for the gradient."""
        n = len(poses)
        outs, grads, total = [], None, 0.0
        for k in range(0, n, self.batch):
            chunk = poses[k:k + self.batch]
            m = len(chunk)
            pad = (np.concatenate([chunk, np.broadcast_to(chunk[:1], (self.batch - m, 3))]) if m < self.batch
                   else chunk)
            args = (z, self.world, self.robot, self.bounds, self.weights, self.goal, jnp.asarray(pad),
                    self.dt, self.horizon)
            if grad:
                (_, out), g = _value_and_grad(*args)
            else:
                (_, out), g = _value_only(*args), None
            out = {key: np.asarray(v)[:m] for key, v in out.items()}
            outs.append(out)
            if g is not None and m == self.batch:  # the mean over a full batch: its gradient is exact
                grads = g if grads is None else jax.tree_util.tree_map(jnp.add, grads, g)
            total += float(out["total"].sum())
        out = {key: np.concatenate([o[key] for o in outs]) for key in outs[0]}
        if grads is not None:
            grads = jax.tree_util.tree_map(lambda a: a / max(n // self.batch, 1), grads)
        return total / n, out, grads


def make_problem(world: World, goal: npt.ArrayLike, *, robot: Robot | None = None, horizon: int = 100,
                 dt: float = 0.05, weights: CostWeights | None = None, batch: int = 4) -> Problem:
    """Validate the inputs of :func:`tune` / :func:`evaluate` in plain Python. Raises ValueError."""
    check_world(world)
    robot = make_robot() if robot is None else check_robot(robot)
    wps = _as_waypoints(world, goal)
    if len(wps) != 1:
        raise ValueError(f"goal must be one pose (x, y, theta) for tuning, got {len(wps)} waypoints")
    horizon = _positive("horizon", horizon, integer=True)
    batch = _positive("batch", batch, integer=True)
    weights = make_cost_weights() if weights is None else weights
    if not isinstance(weights, CostWeights):
        raise ValueError(f"weights must be CostWeights (see make_cost_weights), got {type(weights).__name__}")
    return Problem(world=world, robot=robot, bounds=padded_boundaries(world), weights=weights,
                   goal=jnp.asarray(wps[0]), dt=jnp.asarray(_positive("dt", dt), jnp.float64),
                   horizon=horizon, batch=batch)


@dataclasses.dataclass
class TuneResult:
    """What :func:`tune` returns.

    Attributes:
        params_before: the starting :class:`Params`.
        params_after: the best iterate (lowest training cost, the start included).
        params_last: the last iterate.
        history: ``cost`` (steps + 1,) training cost per iterate (the start first), ``grad_norm`` (steps + 1,)
            norm of the gradient over the tuned coordinates, ``params`` list of Params per iterate, ``terms``
            name -> (steps + 1,) batch-mean cost terms, ``collisions`` (steps + 1,) colliding training robots.
        tuned: the names of the tuned parameters.
        best_step: the index of params_after in the history.
    """

    params_before: Params
    params_after: Params
    params_last: Params
    history: dict
    tuned: tuple
    best_step: int


def params_dict(params: Params) -> dict:
    """JSON-ready natural values: lambda, xi (list), eta_s, k_v, k_w, w (list)."""
    return {"lambda": float(params.lam), "xi": np.asarray(params.xi).tolist(), "eta_s": float(params.eta_s),
            "k_v": float(params.k_v), "k_w": float(params.k_w), "w": np.asarray(params.w).tolist()}


def evaluate(problem: Problem, params: Params, poses: npt.ArrayLike) -> dict:
    """Per-robot cost terms, ``total``, ``collided`` and ``min_clearance`` (NumPy (n,)) and ``cost`` (the
    mean total) of the differentiable rollout from ``poses`` under ``params``."""
    poses = check_poses(problem.world, poses)
    check_params(params, len(problem.world.xi))
    cost, out, _ = problem.costs(to_unconstrained(params), poses, grad=False)
    return dict(out, cost=cost)


def trajectories(problem: Problem, params: Params, poses: npt.ArrayLike) -> np.ndarray:
    """(n, T + 1, 3) poses of the differentiable rollouts from ``poses`` under ``params`` (for plots)."""
    return evaluate(problem, params, poses)["poses"]


def tune(world: World, goal: npt.ArrayLike, initial_poses: npt.ArrayLike, *,
         params: str | tuple = ("lambda", "xi", "k_w"), steps: int = 20, learning_rate: float = 0.05,
         optimizer: optax.GradientTransformation | None = None, start: Params | None = None,
         robot: Robot | None = None, horizon: int = 100, dt: float = 0.05, weights: CostWeights | None = None,
         batch: int | None = None, progress: bool | None = None) -> TuneResult:
    """Tune a subset of (λ, ξ, η_s, k_v, k_ω, w) by gradient descent on the mean rollout cost from
    ``initial_poses`` (see the module docstring for the costs).

    The optimiser (default optax.chain(clip_by_global_norm(1), adam(learning_rate))) runs on the
    unconstrained coordinates (ln λ, ln ξ, logit η_s, ln k_v, ln k_ω, w) of the chosen parameters only; after
    every step they are projected onto :data:`BOUNDS`, the range where the navigation function stays valid.

    Args:
        world: the world (its λ and ξ are the starting values unless ``start`` is given).
        goal: the goal pose (x, y, θ), free.
        initial_poses: (B, 3) training poses, free.
        params: names to tune, a comma-separated string or a sequence (:data:`PARAM_NAMES`; aliases lam,
            kv, kw).
        steps: optimiser steps (≥ 1).
        learning_rate: Adam's step in the unconstrained coordinates (0.05: λ, ξ, k change by ≤ ~5 % a step).
        optimizer: any optax GradientTransformation, replacing the default.
        start: starting Params (default :func:`params_of` (world, robot)).
        robot: the robot (default :func:`htjax.controller.make_robot`()).
        horizon: rollout steps of ``dt`` (fixed horizon).
        dt: step [s].
        weights: the cost weights (default :func:`make_cost_weights`()).
        batch: robots per compiled kernel call (default all of ``initial_poses``).
        progress: show a tqdm bar (default: when stderr is a terminal).

    Returns:
        A :class:`TuneResult` (the best iterate, the last one and the history).

    Raises:
        ValueError: before anything is traced, for a bad world, goal, pose, parameter name or value.
    """
    names = parse_param_names(params)
    poses = check_poses(world, initial_poses)
    steps = _positive("steps", steps, integer=True)
    lr = _positive("learning_rate", learning_rate)
    problem = make_problem(world, goal, robot=robot, horizon=horizon, dt=dt, weights=weights,
                           batch=len(poses) if batch is None else batch)
    if "w" in names and float(problem.weights.model) == 0.0:
        raise ValueError("tuning w needs the edge-model cost term: pass weights=make_cost_weights(model=1.0) "
                         "(with weights.model = 0 the cost does not depend on w)")
    p0 = params_of(world, problem.robot) if start is None else start
    check_params(p0, len(world.xi))
    opt = optimizer if optimizer is not None else optax.chain(optax.clip_by_global_norm(1.0), optax.adam(lr))
    z = to_unconstrained(p0)
    sub = {k: z[k] for k in names}
    state = opt.init(sub)
    hist = dict(cost=[], grad_norm=[], params=[], terms={k: [] for k in COST_TERMS}, collisions=[])
    show = progress if progress is not None else sys.stderr.isatty()
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", desc=f"tune {','.join(names)}", file=sys.stderr)
    for k in range(steps + 1):
        cost, out, grads = problem.costs(z, poses)
        g = {n: grads[n] for n in names}
        if not all(np.all(np.isfinite(np.asarray(v))) for v in g.values()):
            raise FloatingPointError(f"non-finite gradient at step {k}: "
                                     f"{jax.tree_util.tree_map(np.asarray, g)}")
        hist["cost"].append(cost)
        hist["grad_norm"].append(float(optax.tree.norm(g)))
        hist["params"].append(from_unconstrained(z))
        for t in COST_TERMS:
            hist["terms"][t].append(float(out[t].mean()))
        hist["collisions"].append(int(out["collided"].sum()))
        if bar is not None and k > 0:
            bar.update(1)
            bar.set_postfix(cost=f"{cost:.4g}")
        if k == steps:
            break
        updates, state = opt.update(g, state, sub)
        sub = project(optax.apply_updates(sub, updates))
        z = dict(z, **sub)
    if bar is not None:
        bar.close()
    hist = dict(hist, cost=np.asarray(hist["cost"]), grad_norm=np.asarray(hist["grad_norm"]),
                collisions=np.asarray(hist["collisions"]),
                terms={t: np.asarray(v) for t, v in hist["terms"].items()})
    best = int(np.argmin(hist["cost"]))
    return TuneResult(params_before=hist["params"][0], params_after=hist["params"][best],
                      params_last=hist["params"][-1], history=hist, tuned=names, best_step=best)


# ------------------------------------------------------------------------------------------ fitting w


def _check_edges(Q, d, gamma):
    try:
        Q = np.asarray(Q, np.float64)
        d = np.asarray(d, np.float64)
        gamma = np.asarray(gamma, np.float64)
    except (TypeError, ValueError):
        raise ValueError("Q, d and gamma must be numeric arrays of shapes (H, 2), (H,), (H,)") from None
    if Q.ndim != 2 or Q.shape[1] != 2 or d.shape != (Q.shape[0],) or gamma.shape != (Q.shape[0],):
        raise ValueError("Q, d and gamma must have shapes (H, 2), (H,), (H,), "
                         f"got {Q.shape}, {d.shape}, {gamma.shape}")
    for name, a in (("Q", Q), ("d", d), ("gamma", gamma)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite; "
                             f"{name}[{np.argwhere(~np.isfinite(a))[0].tolist()}] is not")
    if Q.shape[0] < 2 or np.linalg.matrix_rank(Q) < 2:
        raise ValueError("Q must have rank 2 (at least two edges with independent features), "
                         f"got H={Q.shape[0]}, rank {np.linalg.matrix_rank(Q) if Q.size else 0}")
    return Q, d, gamma


def edge_residual_loss(w: Float[Array, "2"], Q, d, gamma) -> Float[Array, ""]:
    """Mean squared residual ½ mean((d + Q w − γ*)²) of the edge cost model γ = d + wᵀQ
    (SPEC §8, eq. [26])."""
    r = d + Q @ w - gamma
    return 0.5 * jnp.mean(r * r)


@eqx.filter_jit
def _fit_gd(w0, Q, d, gamma, lr, tol, max_steps, method: str):
    loss = lambda w: edge_residual_loss(w, Q, d, gamma)  # noqa: E731
    if method == "lbfgs":
        opt = optax.lbfgs()
        vg = optax.value_and_grad_from_state(loss)
    else:
        opt = optax.sgd(lr)
        vg = jax.value_and_grad(loss)

    def cond(c):
        _, _, g, k = c
        return (k < max_steps) & (optax.tree.norm(g) > tol)

    def body(c):
        w, state, _, k = c
        if method == "lbfgs":
            val, g = vg(w, state=state)
            updates, state = opt.update(g, state, w, value=val, grad=g, value_fn=loss)
        else:
            val, g = vg(w)
            updates, state = opt.update(g, state, w)
        w = optax.apply_updates(w, updates)
        return w, state, jax.grad(loss)(w), k + 1

    init = (w0, opt.init(w0), jax.grad(loss)(w0), jnp.zeros((), jnp.int64))
    w, _, g, k = jax.lax.while_loop(cond, body, init)
    return w, g, k


def fit_weights_gd(Q: npt.ArrayLike, d: npt.ArrayLike, gamma: npt.ArrayLike, *, w0: npt.ArrayLike = DEFAULT_W,
                   method: str = "lbfgs", tol: float = 1e-13, max_steps: int = 100_000) -> np.ndarray:
    """Fit w of the edge cost γ = d + wᵀQ (SPEC §8, eq. [26]) to measured edge costs γ* by gradient
    descent on ½ mean((d + Q w − γ*)²) with optax: the alternative to the least-squares
    w = (QᵀQ)⁻¹Qᵀ(γ* − d), and equal to it at convergence (the loss is a convex quadratic; tested to 1e-6).

    Args:
        Q: (H, 2) features of H traversed edges, rank 2.
        d: (H,) straight-line distances.
        gamma: (H,) measured costs γ*.
        w0: the start (default the paper's (0.1, 0.1)).
        method: "lbfgs" (optax.lbfgs with its zoom line search: a handful of steps) or "sgd" (plain
            gradient descent, step 1/L with L the largest eigenvalue of QᵀQ/H, the loss's curvature).
        tol: stop once the gradient norm is below tol × (1 + ‖Qᵀ(γ* − d)‖/H).
        max_steps: iteration limit.

    Returns:
        w (2,), NumPy float64.

    Raises:
        ValueError: bad shapes, non-finite values, rank(Q) < 2, an unknown method.
    """
    Q, d, gamma = _check_edges(Q, d, gamma)
    if method not in ("lbfgs", "sgd"):
        raise ValueError(f"method must be 'lbfgs' or 'sgd', got method={method!r}")
    w0 = np.asarray(w0, np.float64).reshape(-1)
    if w0.shape != (2,) or not np.all(np.isfinite(w0)):
        raise ValueError(f"w0 must be a finite (2,) array, got w0={w0!r}")
    H = Q.shape[0]
    lr = 1.0 / float(np.linalg.eigvalsh(Q.T @ Q / H).max())
    scale = 1.0 + float(np.linalg.norm(Q.T @ (gamma - d))) / H
    w, _, _ = _fit_gd(jnp.asarray(w0), jnp.asarray(Q), jnp.asarray(d), jnp.asarray(gamma),
                      jnp.asarray(lr), jnp.asarray(_positive("tol", tol) * scale),
                      jnp.asarray(_positive("max_steps", max_steps, integer=True)), method)
    return np.asarray(w)
