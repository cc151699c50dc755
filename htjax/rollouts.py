"""Batched, sharded unicycle rollouts under the tracking controller (SPEC §7, paper eqs. [3], [24], [25]).

Integration: the control (v, ω) is held over each step of length dt (zero-order hold, the controller's
sample period) and the unicycle [3] is integrated *exactly* over it (an arc):

    θ' = θ + ω dt,   q' = q + v dt sinc(ω dt/2) (cos(θ + ω dt/2), sin(θ + ω dt/2)),

with lax.scan over time and jax.vmap over robots. The host runs the scan in chunks of ``chunk`` steps
(one compiled kernel per batch bucket, reused for any horizon and for any world of the same capacity);
between chunks it drops robots that are done (reached the goal or collided: both stop, see below) and
re-packs the rest into a smaller power-of-two bucket once they fit in a sixteenth of it (few shapes, so
few compilations: ~20 s each on office), and it updates the progress bar.

Per-robot metrics (all computed inside the scan):

* ``reached``: the final waypoint was reached, ‖q − q_G‖ < ``pos_tol`` (0.05 m) and |wrap(θ − θ_G)| <
  ``heading_tol`` (0.1 rad). With ``stop_at_goal`` (default) the robot then stops (v = ω = 0), as a robot
  that has arrived does; ``time_to_reach`` is the first such time [s] (NaN if never).
* ``collided``: some pose lay outside free space, free_margin ≤ 0 (the inflated obstacles and deflated
  workspace of the world, i.e. the true geometry the robot radius is accounted for in). A robot that
  collides stops there.
* ``path_length`` [m]: Σ v dt (the arc lengths).
* ``min_clearance`` [m]: the smallest distance from any pose (the start included) to the boundary of free
  space (inflated obstacles and the deflated workspace, polygons of 256 vertices each), negative inside.
* ``oscillation`` [1/m]: *turn reversals per metre travelled*. A reversal is a sign change of ω between two
  significant turns (|ω| ≥ ``osc_threshold``, default 0.2 rad/s; smaller |ω| neither counts nor resets the
  last sign). It is 0 for a path that bends one way, grows with every left-right-left weave (what the
  paper's Table 1 calls oscillation), and is normalised by max(path length, 0.1 m). ``turn_reversals``
  holds the raw count.

Sharding: with several local devices (a GPU host, or ``XLA_FLAGS=--xla_force_host_platform_device_count``
on CPU) the robot axis is sharded over all of them with a 1-D ``jax.sharding.Mesh``; the world is
replicated. Robots never interact, so the results equal the single-device ones to round-off (tested).
On one CPU device the batch is split into one slice per core (:func:`htjax._config.cpu_workers`,
``HTJAX_THREADS``), run from a thread pool: XLA:CPU runs a kernel on one core (measured 2026-12-17, office,
1,024 robots × 100 steps: 5.3k robot-steps/s in one call, 8.9k in two slices on two cores); the results
equal one call's to round-off (tested).
"""

import dataclasses
import math
import sys
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jaxtyping import Array, Float

from htjax._config import cpu_workers, map_chunks
from htjax.controller import (
    SLIDE_LAYER,
    Robot,
    check_robot,
    make_robot,
    next_index,
    track_control_batch,
    waypoint_control,
)
from htjax.fields import TILE, free_margin, navigation_batch, navigation_function
from htjax.numerics import morton_order, safe_norm, safe_norm_xy, safe_sqrt, wrap_angle
from htjax.oriented import check_world
from htjax.shapes import beta_np
from htjax.world import World

BOUNDARY_VERTICES = 256
MIN_BUCKET = 16
DEFAULT_CHUNK = 100


GROUP = 16  # boundary segments per bounding box of :func:`boundary_distance`
NEAREST_GROUPS = 8  # boxes whose segments are measured exactly


class Boundaries(eqx.Module):
    """Closed polygons of the boundary of free space, for clearances: (M, P, 2) vertices; segment k of
    polygon m runs from a[m, k] to b[m, k]. ``lo``/``hi`` (M·P/GROUP, 2) bound each run of :data:`GROUP`
    consecutive segments (build with :meth:`from_vertices`)."""

    a: Float[Array, "M P 2"]
    b: Float[Array, "M P 2"]
    lo: Float[Array, "G 2"]
    hi: Float[Array, "G 2"]

    @classmethod
    def from_vertices(cls, a, n_real: int | None = None) -> "Boundaries":
        """From polygon vertices (M, P, 2), P a multiple of :data:`GROUP`; polygons from ``n_real`` on are
        padding (their boxes are infinitely far, so they never displace a real one)."""
        a = np.asarray(a, np.float64)
        m, p, _ = a.shape
        if p % GROUP:
            raise ValueError(f"polygons need a multiple of {GROUP} vertices, got {p}")
        b = np.roll(a, -1, axis=1)
        ends = np.concatenate([a.reshape(-1, GROUP, 2), b.reshape(-1, GROUP, 2)], axis=1)
        lo, hi = ends.min(1), ends.max(1)
        pad = np.repeat(np.arange(m) >= (m if n_real is None else n_real), p // GROUP)
        lo[pad], hi[pad] = np.inf, -np.inf
        return cls(a=jnp.asarray(a), b=jnp.asarray(b), lo=jnp.asarray(lo), hi=jnp.asarray(hi))


def free_space_boundaries(world: World, n: int = BOUNDARY_VERTICES) -> Boundaries:
    """The inflated obstacles and the deflated workspace of ``world`` as polygons of n vertices each."""
    polys = [o.boundary(n) for o in world.obstacles()] + [world.workspace().boundary(n)]
    return Boundaries.from_vertices(np.stack(polys))


def _segment_distance(a, b, q):
    """Distance from q (2,) to each segment [a, b] (a, b of shape (..., 2))."""
    return _segment_distance_xy(a[..., 0], a[..., 1], b[..., 0], b[..., 1], q)


def _segment_distance_xy(ax, ay, bx, by, q):
    """:func:`_segment_distance` with the end points as separate x and y arrays (no minor axis of 2 under
    vmap, which XLA:CPU does not vectorise; see :mod:`htjax.squircles`)."""
    abx, aby = bx - ax, by - ay
    t = jnp.clip(((q[0] - ax) * abx + (q[1] - ay) * aby) / jnp.maximum(abx * abx + aby * aby, 1e-300),
                 0.0, 1.0)
    return safe_norm_xy(ax + t * abx - q[0], ay + t * aby - q[1])


def boundary_distance_exact(bounds: Boundaries, q: Float[Array, "2"]) -> Float[Array, ""]:
    """Distance from q to the nearest boundary segment, over every segment (the reference for
    :func:`boundary_distance`)."""
    return jnp.min(_segment_distance(bounds.a, bounds.b, q))


def _smallest(x, k: int):
    """Indices of the k smallest entries of x (1-D, ≥ 0, +∞ allowed), smallest first, ranked by 1 + x rounded
    down to 52 − b mantissa bits (b = :func:`_index_bits`): an entry left out is at least the last one's x
    less 2^(b − 52)(1 + x).

    Each entry's index is written into the low b mantissa bits of 1 + x (≥ 1: never a subnormal, which XLA:CPU
    flushes to zero), rounded down: one float then carries both, in the order of (value, index), so each of
    the k passes is a plain minimum and a select, which XLA:CPU vectorises. Under vmap this is ~2.3× faster
    than k argmin passes (a variadic reduce per robot, then a scatter; office, 1,024 points × 528 runs) and
    ~20× faster than jax.lax.top_k, which sorts on a CPU.
    """
    n = x.shape[0]
    mask = (1 << _index_bits(n)) - 1
    raw = jax.lax.bitcast_convert_type(jnp.minimum(1.0 + x, jnp.finfo(x.dtype).max), jnp.int64)
    key = jax.lax.bitcast_convert_type((raw & ~mask) | jnp.arange(n, dtype=jnp.int64), x.dtype)
    out = []
    for _ in range(k):
        m = jnp.min(key)
        out.append(m)
        key = jnp.where(key == m, jnp.inf, key)
    return jax.lax.bitcast_convert_type(jnp.stack(out), jnp.int64) & mask


def _index_bits(n: int) -> int:
    return max(1, (n - 1).bit_length())


def boundary_distance(bounds: Boundaries, q: Float[Array, "2"]) -> Float[Array, ""]:
    """Distance from q to the nearest boundary segment (unsigned), measured on the segments of the
    :data:`NEAREST_GROUPS` runs whose bounding boxes are nearest to q.

    It equals :func:`boundary_distance_exact` whenever that distance is at most the box distance of the
    next-nearest run (the other segments cannot be nearer), which holds unless many runs are about equally
    near; otherwise it returns that box distance, a lower bound of the true clearance (never an
    over-estimate). 8 of 496 runs on office: ~16× fewer segments than measuring all of them.
    """
    return distances_on_runs(bounds, nearest_runs(bounds, q), q, q[None])[0]


def nearest_runs(bounds: Boundaries, q: Float[Array, "2"]):
    """The runs :func:`boundary_distance` measures at q: the indices of the :data:`NEAREST_GROUPS` runs whose
    boxes are nearest to q, and a lower bound of the box distances of the others: the next-nearest run's, less
    the ranking's rounding (:func:`_smallest`; ~1e-13 m at 1 m), +∞ when there is none."""
    gx = jnp.maximum(jnp.maximum(bounds.lo[:, 0] - q[0], q[0] - bounds.hi[:, 0]), 0.0)
    gy = jnp.maximum(jnp.maximum(bounds.lo[:, 1] - q[1], q[1] - bounds.hi[:, 1]), 0.0)
    box2 = jax.lax.stop_gradient(gx * gx + gy * gy)
    k = min(NEAREST_GROUPS + 1, box2.shape[0])
    idx = _smallest(box2, k)
    if k <= NEAREST_GROUPS:
        return idx, jnp.full((), jnp.inf, box2.dtype)
    # less the ranking's rounding (_smallest): no box left out is nearer
    nx, ny = gx[idx[-1]], gy[idx[-1]]
    d2 = nx * nx + ny * ny
    low = jnp.where(jnp.isfinite(d2), d2 - 2.0 ** (_index_bits(box2.shape[0]) - 51) * (1.0 + d2), d2)
    return idx[: k - 1], safe_sqrt(jnp.maximum(low, 0.0))


def distances_on_runs(bounds: Boundaries, runs, q: Float[Array, "2"], pts: Float[Array, "K 2"]) -> Array:
    """Lower bounds of the distances from points ``pts`` (K, 2) near q to the boundary, measured on the runs
    ``runs`` = :func:`nearest_runs` (bounds, q) and capped by the next run's box distance from q less the
    point's distance from q (no other segment can be nearer). At q itself this is :func:`boundary_distance`;
    the step guard's barrier measures its candidate step ends on the runs of the pose they start from."""
    near, next_box = runs
    ends = (bounds.a[..., 0], bounds.a[..., 1], bounds.b[..., 0], bounds.b[..., 1])
    ax, ay, bx, by = (v.reshape(-1, GROUP)[near] for v in ends)
    d = jax.vmap(lambda p: jnp.min(_segment_distance_xy(ax, ay, bx, by, p)))(pts)
    moved = safe_norm_xy(pts[:, 0] - q[0], pts[:, 1] - q[1])
    return jnp.minimum(d, jnp.maximum(next_box - moved, 0.0))


def padded_boundaries(world: World, n: int = BOUNDARY_VERTICES, count: int | None = None) -> Boundaries:
    """:func:`free_space_boundaries` padded to ``count`` polygons (default capacity + 1) with copies of the
    workspace's, which leave every minimum distance unchanged: the shape then depends on the capacity only,
    so adding an obstacle, or another world of the same capacity, reuses a compiled kernel."""
    b = free_space_boundaries(world, n)
    count = world.capacity + 1 if count is None else int(count)
    pad = count - b.a.shape[0]
    if pad < 0:
        raise ValueError(f"count must be ≥ the world's {b.a.shape[0]} boundary polygons, got count={count}")
    a = np.asarray(b.a)
    return Boundaries.from_vertices(np.concatenate([a, np.broadcast_to(a[-1:], (pad,) + a.shape[1:])]),
                                    len(a))


def signed_clearance(world: World, bounds: Boundaries, q: Float[Array, "2"]) -> Float[Array, ""]:
    """Distance from q to the boundary of free space, negative off free space [m]."""
    return jnp.where(free_margin(world, q) > 0, 1.0, -1.0) * boundary_distance(bounds, q)


class RobotState(eqx.Module):
    """The scan carry of one robot (metrics are accumulated in it)."""

    pose: Float[Array, "3"]
    index: Array  # current waypoint
    reached: Array
    collided: Array
    time_to_reach: Array
    path_length: Array
    min_clearance: Array
    reversals: Array
    last_sign: Array
    steps_run: Array  # steps integrated while not stopped
    # nearest_runs at pose: measured once per step, for the clearance and the next step's barrier
    runs_near: Array
    runs_next: Array
    slide_dir: Array  # (2,): the face slide's direction at the last step, 0 where none (barrier_wall's latch)


def _initial_state(world, bounds, pose):
    runs = nearest_runs(bounds, pose[:2])
    clear = _clearance(world, bounds, runs, pose[:2])
    z = jnp.zeros((), jnp.float64)  # explicit dtypes: a weak-typed carry would retrace the second chunk
    no = jnp.zeros((), bool)
    return RobotState(pose=pose, index=jnp.zeros((), jnp.int64), reached=no, collided=no,
                      time_to_reach=jnp.full((), jnp.nan, jnp.float64), path_length=z, min_clearance=clear,
                      reversals=z, last_sign=z, steps_run=jnp.zeros((), jnp.int64), runs_near=runs[0],
                      runs_next=runs[1], slide_dir=jnp.zeros(2, jnp.float64))


def _clearance(world, bounds, runs, q):
    """:func:`signed_clearance` at q on its runs (:func:`nearest_runs` (bounds, q))."""
    return jnp.where(free_margin(world, q) > 0, 1.0, -1.0) * distances_on_runs(bounds, runs, q, q[None])[0]


class _Settings(eqx.Module):
    dt: Array
    pos_tol: Array
    heading_tol: Array
    osc_threshold: Array
    stop_at_goal: Array


def _settings(dt, pos_tol, heading_tol, osc_threshold, stop_at_goal) -> _Settings:
    """Validated rollout settings (ValueError naming a non-positive or non-finite one)."""
    vals = (("dt", dt), ("pos_tol", pos_tol), ("heading_tol", heading_tol), ("osc_threshold", osc_threshold))
    return _Settings(*(jnp.asarray(_positive(n, v), jnp.float64) for n, v in vals),
                     stop_at_goal=jnp.asarray(bool(stop_at_goal)))


def final_metrics(fs: RobotState, goal, last=None) -> dict:
    """Per-robot metrics (NumPy) from the final states ``fs`` (batched) against the goal pose (3,) or each
    robot's goal (B, 3); ``last`` (B,) caps the reported waypoint index (per-robot padded waypoints).
    Oscillation: turn reversals (sign changes of ω above ``osc_threshold``) per metre travelled."""
    goal = np.asarray(goal, np.float64)
    g = np.broadcast_to(goal, fs.pose.shape)
    index = fs.index if last is None else np.minimum(fs.index, last)
    return dict(
        reached=~np.isnan(fs.time_to_reach) & ~fs.collided,
        time_to_reach=fs.time_to_reach,
        path_length=fs.path_length,
        min_clearance=fs.min_clearance,
        collided=fs.collided.astype(bool),
        oscillation=fs.reversals / np.maximum(fs.path_length, 0.1),
        turn_reversals=fs.reversals.astype(np.int64),
        final_pose=fs.pose,
        final_pos_err=np.linalg.norm(fs.pose[:, :2] - g[:, :2], axis=1),
        final_heading_err=np.abs(np.angle(np.exp(1j * (fs.pose[:, 2] - g[:, 2])))),
        waypoint_index=index.astype(np.int64),
        steps_run=fs.steps_run.astype(np.int64),
    )


def unicycle_step(pose: Float[Array, "3"], v, w, dt) -> Float[Array, "3"]:
    """Exact integration of [3] over dt for constant (v, ω); the heading is wrapped to (−π, π]."""
    half = 0.5 * w * dt
    mid = pose[2] + half
    s = v * dt * jnp.sinc(half / jnp.pi)  # jnp.sinc(x) = sin(πx)/(πx): finite (and smooth) at ω = 0
    return jnp.stack([pose[0] + s * jnp.cos(mid), pose[1] + s * jnp.sin(mid), wrap_angle(pose[2] + w * dt)])


def guarded_speed(robot, world, pose, v, w, dt, halvings: int = 6, points=None, clearance=None, bounds=None,
                  runs=None):
    """The step guard (see :mod:`htjax.controller`): v·2^{−k} for the smallest k ≤ ``halvings`` whose step
    ends in free space, else 0; v itself where ``robot.guard`` = 0.

    ``bounds``: the boundaries of free space (:func:`padded_boundaries`). Where ``robot.barrier_rate`` γ > 0 a
    step must then also satisfy the clearance barrier of :mod:`htjax.controller` (margin m =
    ``robot.barrier_margin``): its end's clearance h is at least m + (1 − γ dt)(h₀ − m) where the current
    clearance h₀ > m, at least h₀ elsewhere. ``runs``: :func:`nearest_runs` (bounds, pose[:2]) when the caller
    has them (a rollout carries them from the previous step's clearance), else they are found here.

    ``points`` (P, 2): measured obstacle points (the mission's last lidar hits in estimate mode; far away
    where a ray missed). A step must then also end farther than ``clearance`` (default the robot radius)
    from every one of them, or no nearer to them than the pose: the known world holds fitted squircles, which
    can miss part of what the lidar saw (an estimate cut back so that the obstacles stay a forest), and the
    field alone would drive into it (measured: office, estimate mode, seed 0 crossed the tip of the wall at
    (1.2, 2.9), 11 cm deep). A new scan can put a hit nearer than ``clearance`` to where the robot already
    is; a step that gets no nearer is then allowed, so that the robot can leave (before 2026-12-25 every
    step ending within the clearance was refused, and such a robot could only turn on the spot; seen in a
    unit test, not in a mission: the stalls of the random-world fuzz that prompted it had robots at the
    clearance, 3 cm from hits their estimates missed)."""
    scales = jnp.concatenate([0.5 ** jnp.arange(halvings + 1.0), jnp.zeros(1)])
    ends = jax.vmap(lambda s: unicycle_step(pose, s * v, w, dt)[:2])(scales)
    ok = jax.vmap(lambda q: free_margin(world, q) > 0)(ends)
    if points is not None:
        r2 = (world.robot_radius if clearance is None else clearance) ** 2
        d2 = jax.vmap(lambda q: jnp.min(jnp.sum((points - q) ** 2, axis=-1)))(ends)  # the last end: the pose
        ok = ok & ((d2 > r2) | (d2 >= d2[-1]))
    if bounds is not None:

        def barrier(_):
            near = nearest_runs(bounds, pose[:2]) if runs is None else runs
            h1 = distances_on_runs(bounds, near, pose[:2], ends)  # the last end: the pose itself
            h0, m = h1[-1], robot.barrier_margin
            need = jnp.where(h0 > m, m + (1.0 - jnp.minimum(robot.barrier_rate * dt, 1.0)) * (h0 - m), h0)
            return h1 >= need

        # the robot is shared by a vmapped batch, so this stays a real branch: nothing to pay when off
        ok = ok & jax.lax.cond(robot.barrier_rate > 0, barrier, lambda _: jnp.ones_like(ok), None)
    ok = ok.at[-1].set(True)
    scale = scales[jnp.argmax(ok)]
    return jnp.where(robot.guard > 0.5, scale * v, v)


SLIDE_PROBE = 0.02  # [m] along a face: where the barrier's face slide compares φ to choose its side
SLIDE_SAME_FACE = 0.5  # |cos| between two steps' face tangents above which the slide keeps its side (~60°)


def _face(robot, bounds, q, runs):
    """(h − m, n) at q: the clearance h on its runs (:func:`nearest_runs` (bounds, q)) above the margin m and
    n = ∇h by autodiff with the runs held fixed (differentiating through the run selection too gave the same n
    at twice the cost: a scatter per robot in reverse mode)."""
    h, n = jax.value_and_grad(lambda p: distances_on_runs(bounds, runs, q, p[None])[0])(q)
    return h - robot.barrier_margin, n


def _probe_phi(world, goal_xy, p):
    """φ at a face-slide probe, 2 (above every value of φ) off free space."""
    return jnp.where(free_margin(world, p) > 0, navigation_function(world, p, goal_xy), 2.0)


def _side(phi_plus, phi_minus):
    return jnp.where(phi_plus <= phi_minus, 1.0, -1.0)


def _wall_off(q):
    return jnp.ones((), q.dtype), jnp.zeros_like(q), jnp.zeros((), q.dtype)


def _latched(hm, t, prev):
    """(keep, side) of the face slide's latch: keep the previous step's slide direction ``prev`` (zero where
    there was none) while within the layer and on about the same face (|t·prev| > SLIDE_SAME_FACE)."""
    dot = t @ prev
    return (hm < SLIDE_LAYER) & (jnp.abs(dot) > SLIDE_SAME_FACE), jnp.where(dot >= 0, 1.0, -1.0)


def slide_direction(wall):
    """The direction a robot slides along at ``wall`` = (h − m, n, side): side·(−n₂, n₁) within the slide's
    layer, 0 elsewhere (what the next step's latch, :func:`barrier_wall`'s ``prev``, compares with)."""
    hm, n, side = wall
    way = jnp.where((hm < SLIDE_LAYER) & (side != 0), side, 0.0)
    return way[..., None] * jnp.stack([-n[..., 1], n[..., 0]], -1)


def barrier_wall(robot, world, bounds, goal_xy, q, runs=None, prev=None):
    """``wall`` = (h − m, n, side) at q for the barrier's face slide (:func:`htjax.controller.slide_filter`):
    the clearance h (:func:`boundary_distance`; ``runs``: :func:`nearest_runs` (bounds, q) when the caller has
    them) above the margin m, n = ∇h by autodiff, and side = ±1, the way along t = (−n₂, n₁) to slide.

    side is chosen within the slide's layer (h − m < SLIDE_LAYER; 1 elsewhere, where the slide does not act):
    the previous step's slide direction ``prev`` (:func:`slide_direction`; a rollout carries it) is kept while
    the robot stays on about the same face (the latch: without it robots shuttled where the two ways along a
    face are about as good, and φ's comparison flipped from step to step: office, d3); otherwise side = +1
    where φ (goal ``goal_xy``) is no higher SLIDE_PROBE metres along t than as far the other way, else −1 (a
    probe off free space counts as higher). (1, 0, 0) where the barrier is off: a real branch, as the robot is
    shared by the batch, so the default path pays nothing."""

    def on(q):
        hm, n = _face(robot, bounds, q, nearest_runs(bounds, q) if runs is None else runs)
        t = jnp.stack([-n[1], n[0]])
        keep, kept = _latched(hm, t, jnp.zeros_like(q) if prev is None else prev)

        def probes(_):
            ahead, behind = (_probe_phi(world, goal_xy, q + sign * SLIDE_PROBE * t) for sign in (1.0, -1.0))
            return _side(ahead, behind)

        side = jax.lax.cond((hm < SLIDE_LAYER) & ~keep, probes, lambda _: jnp.ones((), q.dtype), None)
        return hm, n, jnp.where(keep, kept, side)

    return jax.lax.cond(robot.barrier_rate > 0, on, _wall_off, q)


def barrier_walls_batch(robot, world, bounds, goal_xy, qs, runs, prev):
    """:func:`barrier_wall` for a batch qs (B, 2) in Morton order with their runs and previous slide
    directions (B, 2): the face-slide probes run as tiles of :data:`htjax.fields.TILE` robots in the tiled
    kernel (:func:`htjax.fields.navigation_batch`), and a tile none of whose robots needs them skips them. The
    same values to round-off."""

    def on(qs):
        hm, n = jax.vmap(lambda q, r: _face(robot, bounds, q, r))(qs, runs)
        t = jnp.stack([-n[:, 1], n[:, 0]], -1)
        keep, kept = jax.vmap(_latched)(hm, t, prev)
        need = (hm < SLIDE_LAYER) & ~keep
        b = qs.shape[0]
        tile = min(TILE, b)
        n_tiles = -(-b // tile)
        pad = n_tiles * tile - b

        def padded(x, fill):
            return jnp.concatenate([x, jnp.broadcast_to(fill, (pad,) + x.shape[1:]).astype(x.dtype)])

        pts = jnp.stack([qs + SLIDE_PROBE * t, qs - SLIDE_PROBE * t], 1)  # (B, 2, 2): probes side by side
        pts = padded(pts, goal_xy).reshape(n_tiles, tile * 2, 2)

        def one_tile(args):
            p, nd = args

            def run(p):
                free = jax.vmap(free_margin, in_axes=(None, 0))(world, p) > 0
                return jnp.where(free, navigation_batch(world, p, goal_xy), 2.0)

            return jax.lax.cond(jnp.any(nd), run, lambda p: jnp.zeros(p.shape[0], p.dtype), p)

        phi = jax.lax.map(one_tile, (pts, padded(need, False).reshape(n_tiles, tile))).reshape(-1, 2)[:b]
        return hm, n, jnp.where(keep, kept, jnp.where(need, _side(phi[:, 0], phi[:, 1]), 1.0))

    return jax.lax.cond(robot.barrier_rate > 0, on, jax.vmap(_wall_off), qs)


def _step(robot, world, bounds, waypoints, cfg, st: RobotState, t_now, active, control=None):
    """One step of one robot; ``control``: its (v, ω, slide direction) when the caller computed them for the
    whole batch (:func:`slide_direction`). The runs of the pose (:func:`nearest_runs`), found once per step
    for the clearance after it, serve the next step's barrier (:func:`barrier_wall`,
    :func:`guarded_speed`)."""
    runs = (st.runs_near, st.runs_next)
    if control is None:
        goal_xy = waypoints[st.index, :2]
        wall = None
        if bounds is not None:
            wall = barrier_wall(robot, world, bounds, goal_xy, st.pose[:2], runs, st.slide_dir)
        v, w = waypoint_control(robot, world, waypoints, st.index, st.pose, wall=wall)
        slide = st.slide_dir if wall is None else slide_direction(wall)
    else:
        v, w, slide = control
    moving = active & ~st.reached & ~st.collided
    v, w = jnp.where(moving, v, 0.0), jnp.where(moving, w, 0.0)
    v = guarded_speed(robot, world, st.pose, v, w, cfg.dt, bounds=bounds, runs=runs)
    pose = unicycle_step(st.pose, v, w, cfg.dt)
    pose = jnp.where(moving, pose, st.pose)
    q = pose[:2]
    free = free_margin(world, q) > 0
    runs_near, runs_next = nearest_runs(bounds, q)
    clear = jnp.where(free, 1.0, -1.0) * distances_on_runs(bounds, (runs_near, runs_next), q, q[None])[0]
    index = jnp.where(moving, next_index(robot, waypoints, st.index, q), st.index)
    final = waypoints[-1]
    at_goal = ((index == waypoints.shape[0] - 1) & (safe_norm(q - final[:2]) < cfg.pos_tol)
               & (jnp.abs(wrap_angle(pose[2] - final[2])) < cfg.heading_tol))
    newly = moving & at_goal & ~st.reached
    sig = jnp.abs(w) >= cfg.osc_threshold
    sign = jnp.sign(w)
    flip = moving & sig & (st.last_sign != 0) & (sign != st.last_sign)
    new = RobotState(
        pose=pose,
        index=index,
        reached=st.reached | (newly & cfg.stop_at_goal),
        collided=st.collided | (moving & ~free),
        time_to_reach=jnp.where(newly & jnp.isnan(st.time_to_reach), t_now + cfg.dt, st.time_to_reach),
        path_length=st.path_length + jnp.abs(v) * cfg.dt,
        min_clearance=jnp.where(moving, jnp.minimum(st.min_clearance, clear), st.min_clearance),
        reversals=st.reversals + flip.astype(jnp.float64),
        last_sign=jnp.where(moving & sig, sign, st.last_sign),
        steps_run=st.steps_run + moving.astype(jnp.int64),
        runs_near=runs_near,
        runs_next=runs_next,
        slide_dir=jnp.where(moving, slide, st.slide_dir),
    )
    # without stop_at_goal, "reached" latches through time_to_reach (see _metrics)
    return new, (pose, jnp.stack([v, w]))


ADVANCE_TRACES = [0]  # how often :func:`_advance` was traced (each trace is a compilation: tests count them)


@eqx.filter_jit
def _advance(robot, world, bounds, waypoints, cfg, states, t0, n_left, n_steps: int, record: bool,
             tiled: bool = False):
    """n_steps steps of every robot of the batch; steps k ≥ n_left are no-ops (a fixed-shape chunk).
    ``tiled`` (static, one goal pose only): :func:`_advance_tiled`."""
    ADVANCE_TRACES[0] += 1  # a Python side effect: runs at trace time only

    def one(st):
        def body(carry, k):
            new, out = _step(robot, world, bounds, waypoints, cfg, carry, t0 + k * cfg.dt, k < n_left)
            return new, (out if record else None)

        return jax.lax.scan(body, st, jnp.arange(n_steps))

    if tiled and waypoints.shape[0] == 1:
        return _advance_tiled(robot, world, bounds, waypoints, cfg, states, t0, n_left, n_steps, record)
    return jax.vmap(one)(states)


def _advance_tiled(robot, world, bounds, waypoints, cfg, states, t0, n_left, n_steps: int, record: bool):
    """:func:`_advance` for one goal pose: every step sorts the robots along a Morton curve and evaluates the
    controller for the whole batch at once (:func:`htjax.controller.track_control_batch`), so that tiles of
    nearby robots skip the purge steps of leaves none of them is near; the rest of the step is per robot.
    The same closed loop as the per-robot form to round-off."""
    lo, hi = world.ws_center - world.ws_half, world.ws_center + world.ws_half

    def body(sts, k):
        order = morton_order(sts.pose[:, :2], lo, hi)
        poses = sts.pose[order]
        runs = (sts.runs_near[order], sts.runs_next[order])
        prev = sts.slide_dir[order]
        walls = barrier_walls_batch(robot, world, bounds, waypoints[0, :2], poses[:, :2], runs, prev)
        v_s, w_s = track_control_batch(robot, world, waypoints[0], poses, walls)
        inverse = jnp.zeros_like(order).at[order].set(jnp.arange(order.shape[0]))
        controls = (v_s[inverse], w_s[inverse], slide_direction(walls)[inverse])
        step = lambda st, c: _step(robot, world, bounds, waypoints, cfg, st, t0 + k * cfg.dt, k < n_left, c)  # noqa: E731
        new, out = jax.vmap(step)(sts, controls)
        return new, (out if record else None)

    final, outs = jax.lax.scan(body, states, jnp.arange(n_steps))
    return final, jax.tree_util.tree_map(lambda a: jnp.swapaxes(a, 0, 1), outs)


def _split_parts(size: int, ndev: int) -> int:
    """Threads to run a batch of ``size`` robots on: on one CPU device, one part of ≥ MIN_BUCKET robots per
    core (a power of two, so it divides the power-of-two bucket); XLA:CPU runs one kernel on one core."""
    if ndev > 1 or size % 2:
        return 1
    parts = 1
    while parts * 2 <= min(cpu_workers(), size // MIN_BUCKET):
        parts *= 2
    return parts


def _advance_split(parts, robot, world, bounds, waypoints, cfg, states, t0, n_left, n_steps, record,
                   tiled=False):
    """:func:`_advance` on ``parts`` equal slices of the batch, run by :func:`htjax._config.map_chunks`
    (one thread per slice once the kernel is compiled), concatenated."""
    if parts <= 1:
        return _advance(robot, world, bounds, waypoints, cfg, states, t0, n_left, n_steps, record, tiled)
    m = states.pose.shape[0] // parts
    pieces = [jax.tree_util.tree_map(lambda a, k=k: a[k * m:(k + 1) * m], states) for k in range(parts)]
    shapes = tuple(np.shape(a) for a in jax.tree_util.tree_leaves((world, bounds, waypoints)))
    outs = map_chunks(lambda st: _advance(robot, world, bounds, waypoints, cfg, st, t0, n_left, n_steps,
                                          record, tiled),
                      pieces, key=("rollout", m, n_steps, record, tiled, shapes))
    return jax.tree_util.tree_map(lambda *a: jnp.concatenate(a), *outs)


@eqx.filter_jit
def _init_batch(world, bounds, poses):
    return jax.vmap(_initial_state, in_axes=(None, None, 0))(world, bounds, poses)


# ------------------------------------------------------------------------------------------ validation


def _as_waypoints(world: World, goal) -> np.ndarray:
    try:
        g = np.asarray(goal, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"goal must be a pose (3,) or waypoints (W, 3), got {goal!r}") from None
    if g.ndim == 1:
        g = g[None, :]
    if g.ndim != 2 or g.shape[1] != 3 or g.shape[0] < 1:
        raise ValueError("goal must be a pose (x, y, theta) or waypoints of shape (W, 3), "
                         f"got shape {np.shape(goal)}")
    for i, p in enumerate(g):
        if not np.all(np.isfinite(p)):
            raise ValueError(f"goal[{i}] must be finite, got {tuple(p.tolist())}")
        if not bool(world.is_free_np(p[:2])):
            raise ValueError(f"goal[{i}] = {tuple(p.tolist())} is not in free space")
    return g


def check_poses(world: World, poses, name: str = "initial_poses") -> np.ndarray:
    """Finite poses (B, 3) (or one (3,)) whose positions are free; float64 (B, 3). Raises ValueError
    naming the first bad pose and what is wrong with it (outside the workspace / in collision)."""
    try:
        p = np.asarray(poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be poses of shape (B, 3), got {poses!r}") from None
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must have shape (B, 3) or (3,), got shape {np.shape(poses)}")
    if p.shape[0] < 1:
        raise ValueError(f"{name} must hold at least one pose, got shape {np.shape(poses)}")
    bad = ~np.all(np.isfinite(p), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}[{i}] must be finite, got {tuple(p[i].tolist())}")
    inside = beta_np(p[:, :2], world.workspace()) < 0
    if not inside.all():
        i = int(np.flatnonzero(~inside)[0])
        raise ValueError(f"{name}[{i}] = {tuple(p[i].tolist())} lies outside the (deflated) workspace")
    free = world.is_free_np(p[:, :2])
    if not free.all():
        i = int(np.flatnonzero(~free)[0])
        raise ValueError(f"{name}[{i}] = {tuple(p[i].tolist())} is in collision with an (inflated) obstacle")
    return p


def _positive(name, value, integer=False):
    if integer:
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise ValueError(f"{name} must be a positive int, got {name}={value!r}")
        return int(value)
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {name}={value!r}") from None
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"{name} must be finite and > 0, got {name}={value!r}")
    return f


# ------------------------------------------------------------------------------------------ the entry point


@dataclasses.dataclass
class RolloutResult:
    """Trajectories and per-robot metrics of :func:`rollout` (NumPy arrays, B robots, T steps).

    Attributes:
        poses: (B, T + 1, 3) poses (x, y, θ), the initial ones first; None unless ``record``.
        controls: (B, T, 2) controls (v, ω) applied over each step; None unless ``record``.
        times: (T + 1,) times [s].
        metrics: name -> (B,) array: reached, time_to_reach, path_length, min_clearance, collided,
            oscillation, turn_reversals, final_pose (B, 3), final_pos_err, final_heading_err,
            waypoint_index, steps_run (see the module docstring).
        wall_s: wall-clock seconds of the call (compilation included).
        robot_steps: Σ over robots of the steps each was integrated before it stopped.
        devices: number of devices the batch was sharded over.
    """

    poses: np.ndarray | None
    controls: np.ndarray | None
    times: np.ndarray
    metrics: dict
    wall_s: float
    robot_steps: int
    devices: int


def _bucket(n: int, ndev: int) -> int:
    b = max(MIN_BUCKET, 1 << max(n - 1, 0).bit_length())
    return int(math.ceil(b / ndev) * ndev)


def _gather(states, idx, size):
    """Rows idx of a batched state, padded to ``size`` with copies of the first; padded rows are marked
    collided, so they stay frozen (their results are never read)."""
    pad = size - len(idx)
    take = np.concatenate([idx, np.full(pad, idx[0])]) if pad else idx
    out = jax.tree_util.tree_map(lambda a: a[jnp.asarray(take)], states)
    if pad:
        frozen = jnp.arange(size) >= len(idx)
        out = eqx.tree_at(lambda s: s.collided, out, out.collided | frozen)
    return out


def rollout(world: World, goal: npt.ArrayLike, initial_poses: npt.ArrayLike, steps: int = 4000,
            dt: float = 0.05, robot: Robot | None = None, *, pos_tol: float = 0.05, heading_tol: float = 0.1,
            osc_threshold: float = 0.2, stop_at_goal: bool = True, record: bool = True,
            chunk: int = DEFAULT_CHUNK, shard: bool = True, compact: bool = True,
            progress: bool | None = None, tiled: bool = True) -> RolloutResult:
    """Simulate unicycles from many initial poses under the controller of SPEC §7.

    Args:
        world: the world (fully known).
        goal: a goal pose (x, y, θ) or oriented waypoints (W, 3) followed with eq. [25]; all free.
        initial_poses: (B, 3) or (3,) poses, each inside the workspace and out of collision.
        steps: horizon in steps (≥ 1); 4000 steps of 0.05 s are 200 s.
        dt: step [s] (> 0).
        robot: gains and limits (default :func:`htjax.controller.make_robot`()).
        pos_tol: position tolerance of "reached" [m].
        heading_tol: heading tolerance of "reached" [rad].
        osc_threshold: |ω| [rad/s] above which a turn counts for the oscillation metric.
        stop_at_goal: stop a robot once it has reached the goal (else it keeps tracking the field).
        record: return the trajectories (B × T × 5 floats); metrics are always computed.
        chunk: steps per compiled scan (the host loop runs ceil(steps/chunk) chunks).
        shard: shard the robots over all local devices (on one CPU device: slices run on all cores).
        compact: re-pack the robots still running into smaller batches between chunks.
        progress: show a tqdm bar (default: when B × steps > 2e5 and stderr is a terminal).
        tiled: for one goal pose, evaluate the controller for the whole batch in Morton-sorted tiles of nearby
            robots, which skip the purge steps of leaves none of them is near (:func:`_advance_tiled`); the
            same closed loop to round-off. False: robot by robot.

    Returns:
        A :class:`RolloutResult`.

    Raises:
        ValueError: before anything is traced, naming the argument and value: a pose outside the workspace
            or in collision, a goal off free space, non-finite or non-positive gains, steps < 1, dt ≤ 0, ...
    """
    t_start = time.perf_counter()
    check_world(world)
    robot = make_robot() if robot is None else check_robot(robot)
    wps = _as_waypoints(world, goal)
    poses0 = check_poses(world, initial_poses)
    steps = _positive("steps", steps, integer=True)
    chunk = _positive("chunk", chunk, integer=True)
    dt = _positive("dt", dt)
    cfg = _settings(dt, pos_tol, heading_tol, osc_threshold, stop_at_goal)
    chunk = min(chunk, steps)
    n = poses0.shape[0]
    devices = jax.local_devices() if shard else jax.local_devices()[:1]
    ndev = len(devices)
    mesh = Mesh(np.asarray(devices), ("robots",))
    batch_sh = NamedSharding(mesh, PartitionSpec("robots"))
    repl = NamedSharding(mesh, PartitionSpec())
    put = lambda tree, sh: jax.device_put(tree, sh) if ndev > 1 else tree  # noqa: E731
    # padded to capacity + 1 polygons: the kernel's shapes depend on the capacity only, so another world of
    # the same capacity (an added obstacle, another scenario) reuses it
    bounds = put(padded_boundaries(world), repl)
    world_d, robot_d, wps_d, cfg_d = put((world, robot, jnp.asarray(wps), cfg), repl)

    size = _bucket(n, ndev)
    p0 = np.concatenate([poses0, np.broadcast_to(poses0[:1], (size - n, 3))])
    states = _init_batch(world_d, bounds, put(jnp.asarray(p0), batch_sh))
    if size > n:  # padding rows: frozen from the start
        states = eqx.tree_at(lambda s: s.collided, states, states.collided | (jnp.arange(size) >= n))
    rows = np.arange(n)  # which robot each of the first len(rows) batch rows holds
    final_states = jax.tree_util.tree_map(lambda a: np.asarray(a)[:n].copy(), states)

    traj = ctrl = None
    if record:
        traj = np.empty((n, steps + 1, 3))
        traj[:, 0] = poses0
        ctrl = np.zeros((n, steps, 2))
        written = np.zeros(n, np.int64)  # steps recorded per robot
    show = progress if progress is not None else (n * steps > 2e5 and sys.stderr.isatty())
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", desc=f"rollout {n} robots", file=sys.stderr)
    done_steps = 0
    while done_steps < steps:
        n_left = min(chunk, steps - done_steps)
        states, ys = _advance_split(_split_parts(states.pose.shape[0], ndev), robot_d, world_d, bounds, wps_d,
                                    cfg_d, states, jnp.asarray(done_steps * dt, jnp.float64),
                                    jnp.asarray(n_left, jnp.int64), chunk, record, bool(tiled))
        host = jax.tree_util.tree_map(np.asarray, states)
        k = len(rows)
        for name in RobotState.__dataclass_fields__:
            getattr(final_states, name)[rows] = getattr(host, name)[:k]
        if record:
            pos, u = (np.asarray(a)[:k, :n_left] for a in ys)
            traj[rows, done_steps + 1: done_steps + 1 + n_left] = pos
            ctrl[rows, done_steps: done_steps + n_left] = u
            written[rows] = done_steps + n_left
        done_steps += n_left
        if bar is not None:
            bar.update(n_left)
            bar.set_postfix(running=int(np.sum(~(host.reached[:k] | host.collided[:k]))))
        running = ~(host.reached[:k] | host.collided[:k])
        if not running.any():
            break
        if compact and running.sum() * 16 <= states.pose.shape[0] and states.pose.shape[0] > MIN_BUCKET:
            keep = np.flatnonzero(running)
            new_size = _bucket(len(keep), ndev)
            if new_size < states.pose.shape[0]:
                states = put(_gather(states, keep, new_size), batch_sh)
                rows = rows[keep]
    if bar is not None:
        bar.close()
    if record:  # robots that stopped early keep their last pose
        for i in np.flatnonzero(written < steps):
            traj[i, written[i] + 1:] = traj[i, written[i]]
    fs = final_states
    metrics = final_metrics(fs, wps[-1])
    return RolloutResult(poses=traj, controls=ctrl, times=dt * np.arange(steps + 1), metrics=metrics,
                         wall_s=time.perf_counter() - t_start, robot_steps=int(fs.steps_run.sum()),
                         devices=ndev)


# ---------------------------------------------------------------------------------------- per-robot waypoints


@eqx.filter_jit
def _advance_each(robot, world, bounds, cfg, waypoints, last, states, t0, n_left, n_steps: int, record: bool):
    """n_steps steps of every robot, each with its own waypoints (B, W, 3); steps ≥ n_left are no-ops.

    ``last`` (B,) is the index of each robot's last real waypoint: the copies after it (padding) are
    skipped by jumping the index to W − 1 once it reaches ``last`` (the control is the same: at ``last``
    the blend of (25) is between equal waypoints), so padding never delays "reached"."""
    top = waypoints.shape[1] - 1

    def one(wps, lst, st):
        def body(carry, k):
            carry = eqx.tree_at(lambda s: s.index, carry, jnp.where(carry.index >= lst, top, carry.index))
            new, out = _step(robot, world, bounds, wps, cfg, carry, t0 + k * cfg.dt, k < n_left)
            return new, (out if record else None)

        return jax.lax.scan(body, st, jnp.arange(n_steps))

    return jax.vmap(one)(waypoints, last, states)


def pad_waypoints(paths, min_count: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Waypoint lists [(W_i, 3)] → ((B, W, 3), (B,) W_i − 1): each list padded with copies of its last pose,
    W the smallest power of two ≥ max(W_i, min_count), so paths of different lengths share a compiled
    kernel (:func:`rollout_waypoints` skips the copies)."""
    arrs = [np.asarray(p, np.float64).reshape(-1, 3) for p in paths]
    if not arrs or any(len(a) == 0 for a in arrs):
        raise ValueError("every waypoint list needs at least one pose")
    w = max(int(min_count), 1 << (max(len(a) for a in arrs) - 1).bit_length())
    padded = np.stack([np.concatenate([a, np.repeat(a[-1:], w - len(a), axis=0)]) for a in arrs])
    return padded, np.array([len(a) - 1 for a in arrs], np.int64)


def rollout_waypoints(
    world: World,
    waypoints,
    initial_poses: npt.ArrayLike,
    steps: int = 600,
    dt: float = 0.1,
    robot=None,
    *,
    pos_tol: float = 0.05,
    heading_tol: float = 0.1,
    osc_threshold: float = 0.2,
    record: bool = True,
    chunk: int = 100,
    min_batch: int = MIN_BUCKET,
) -> RolloutResult:
    """Unicycle rollouts like :func:`rollout`, but robot i follows its own waypoints ``waypoints[i]``
    (the harmonic trees' paths, :func:`htjax.harmonic_trees.execute_paths`).

    Args:
        world: the world.
        waypoints: a list of B waypoint lists (W_i, 3), or the pair (B, W, 3), (B,) of :func:`pad_waypoints`.
        initial_poses: (B, 3) free poses.
        steps, dt, robot, pos_tol, heading_tol, osc_threshold, record, chunk: as for :func:`htjax.rollout`
            (dt defaults to the paper's 10 Hz control).
        min_batch: batches are padded to a power of two ≥ this (one compiled kernel per size).

    Returns:
        A :class:`htjax.RolloutResult` (metrics against each robot's last waypoint).
    """
    t_start = time.perf_counter()
    check_world(world)
    robot = make_robot() if robot is None else check_robot(robot)
    wps, last = waypoints if isinstance(waypoints, tuple) else pad_waypoints(waypoints)
    wps = np.asarray(wps, np.float64)
    last = np.asarray(last, np.int64).reshape(-1)
    poses0 = check_poses(world, initial_poses)
    if wps.ndim != 3 or wps.shape[2] != 3 or wps.shape[0] != len(poses0) or wps.shape[1] < 1:
        raise ValueError(f"waypoints must have shape (B={len(poses0)}, W, 3), got {wps.shape}")
    if last.shape != (len(poses0),) or np.any(last < 0) or np.any(last >= wps.shape[1]):
        raise ValueError(f"last waypoint indices must be (B={len(poses0)},) in [0, W), got {last!r}")
    free = world.is_free_np(wps[..., :2].reshape(-1, 2))
    if not np.all(np.isfinite(wps)) or not free.all():
        i = int(np.flatnonzero(~free)[0]) if not free.all() else 0
        raise ValueError(f"waypoints must be finite and free; waypoint {divmod(i, wps.shape[1])} is not")
    steps = _positive("steps", steps, integer=True)
    chunk = min(_positive("chunk", chunk, integer=True), steps)
    cfg = _settings(dt, pos_tol, heading_tol, osc_threshold, True)
    n = len(poses0)
    size = max(int(min_batch), 1 << max(n - 1, 0).bit_length())
    pad = size - n
    p0 = np.concatenate([poses0, np.repeat(poses0[:1], pad, axis=0)])
    w0 = np.concatenate([wps, np.repeat(wps[:1], pad, axis=0)])
    last_d = jnp.asarray(np.concatenate([last, np.repeat(last[:1], pad)]))
    bounds = padded_boundaries(world)
    states = _init_batch(world, bounds, jnp.asarray(p0))
    states = eqx.tree_at(lambda s: s.collided, states, states.collided | (jnp.arange(size) >= n))
    wps_d = jnp.asarray(w0)
    traj = [p0[:, None, :]] if record else None
    ctrl = [] if record else None
    done = 0
    while done < steps:
        n_left = min(chunk, steps - done)
        states, ys = _advance_each(
            robot,
            world,
            bounds,
            cfg,
            wps_d,
            last_d,
            states,
            jnp.asarray(done * float(dt), jnp.float64),
            jnp.asarray(n_left, jnp.int64),
            chunk,
            record,
        )
        if record:
            traj.append(np.asarray(ys[0])[:, :n_left])
            ctrl.append(np.asarray(ys[1])[:, :n_left])
        done += n_left
        if not bool(jnp.any(~(states.reached | states.collided))):
            break
    fs = jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], states)
    if record:
        traj = np.concatenate(traj, axis=1)[:n]
        ctrl = np.concatenate(ctrl, axis=1)[:n]
        if traj.shape[1] < steps + 1:  # stopped early: hold the last pose
            traj = np.concatenate([traj, np.repeat(traj[:, -1:], steps + 1 - traj.shape[1], axis=1)], axis=1)
            ctrl = np.concatenate([ctrl, np.zeros((n, steps - ctrl.shape[1], 2))], axis=1)
    metrics = final_metrics(fs, wps[:, -1], last)
    return RolloutResult(
        poses=traj,
        controls=ctrl,
        times=float(dt) * np.arange(steps + 1),
        metrics=metrics,
        wall_s=time.perf_counter() - t_start,
        robot_steps=int(fs.steps_run.sum()),
        devices=1,
    )
