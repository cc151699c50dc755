"""The hybrid online mission: execute an LTL task in an unknown world (paper §4.1.4, §4.2, §5.1–§5.2).

The robot starts knowing only the workspace boundary and the regions. :func:`run_mission` does

1. **Initial synthesis** — the task's Büchi automaton, the navigation map (region × orientation) with
   costs from the navigator (harmonic trees on the known world), their product and the optimal
   prefix–suffix plan (:class:`htjax.planning.product.Planner`).
2. **A 10 Hz loop** (``tick`` = 0.1 s of simulated time, ``tick/dt`` controller steps each):
   sense (lidar) → perceive (``oracle``: obstacles hit become known exactly; ``estimate``: fitted
   squircles) → when something new appears, add it to the known world (same shapes: no recompilation),
   revise the navigator's trees, update the navigation map's costs and feasibility, re-plan from the
   current product state → control along the current waypoint path with the switching law [25].
   A contingent task (a scenario ``events`` entry, paper: ``F u1`` at 78.6 s) is conjoined at its time
   and served first (:meth:`Planner.add_task`).
3. **Stop** after the prefix and ``cycles`` turns of the suffix, or at ``max_time``.

The controller sees only the *known* world (its navigation function and its step guard); collisions and
clearances are measured against the *true* (inflated) world. The trace checked by the LTL evaluator is
the sequence of regions the trajectory actually entered.

Control runs in one jitted function of fixed shapes (the known world is padded, the waypoint path is
padded to ``waypoint_capacity`` by repeating its last pose, which [25] treats as a no-op), so the
mission compiles it once.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from typing import Protocol

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import htjax._config  # noqa: F401
from htjax.controller import (
    Robot,
    gradient_control,
    line_control,
    make_robot,
    next_index,
    track_control,
    waypoint_control,
)
from htjax.fields import free_margin
from htjax.numerics import wrap_angle
from htjax.planning.ltl_eval import satisfies
from htjax.planning.ltl_syntax import And, as_formula
from htjax.planning.product import NavNode, Plan, Planner
from htjax.rollouts import guarded_speed, padded_boundaries, signed_clearance, unicycle_step
from htjax.scenario import Scenario, load_scenario
from htjax.shapes import Squircle
from htjax.world import World

MODES = ("oracle", "estimate")
#: ht: harmonic trees + oriented fields + plan adaptation (the paper's method); ohpf: oriented fields straight
#: to each region with plan adaptation, no trees; nf: −∇φ tracking without heading control, executing the
#: initial plan without adaptation (the potential is still recomputed with each discovered obstacle);
#: rrtstar: non-holonomic RRT* paths (OMPL, htjax[baselines]), same controller, with plan adaptation.
METHODS = ("ht", "ohpf", "nf", "rrtstar")


@dataclasses.dataclass(frozen=True)
class MissionConfig:
    """Settings of a mission (all times simulated seconds, lengths metres).

    Attributes:
        mode: perception mode, ``"oracle"`` (exact obstacles once hit, paper Assumption 2) or
            ``"estimate"`` (squircles fitted to the lidar points).
        method: ``"ht"`` (harmonic trees, the paper's method), ``"ohpf"`` (oriented fields straight to each
            region, plan adaptation, no trees), ``"nf"`` (−∇φ tracking, no heading control, no plan
            adaptation) or ``"rrtstar"`` (Reeds–Shepp RRT* waypoints through OMPL,
            :mod:`htjax.planning.rrtstar`): see :data:`METHODS`.
        seed: seed of the lidar noise and of the start jitter: seed 0 starts at the scenario's start pose,
            seed k > 0 at a pose jittered by up to ``start_jitter`` metres and 0.2 rad (reproducible).
        start_jitter: the largest start-position jitter of seeds k > 0 [m].
        dt: controller step.
        tick: period of the sense–update–plan loop (paper: 10 Hz).
        lidar_range: lidar range (paper 1.0 m).
        lidar_resolution_deg: angular resolution of the lidar.
        noise: standard deviation of the lidar range noise.
        cycles: turns of the suffix cycle to execute after the prefix.
        max_time: stop after this much simulated time.
        segment_timeout: a segment not completed in this time counts as a stall.
        revise_period: discoveries are added to the known world (the potential) at once, and the trees,
            the map's costs and the plan are revised for them at most this often (those within one period
            together; 0: at every tick).
        stall_window: the robot is stalled when it moved less than ``stall_distance`` and turned less than
            0.05 rad over this long, or when it circled: stayed within ``stall_radius`` of where it was
            and got no closer than ``stall_distance`` to the goal (outside 2 ``pos_tol`` of it); it then
            backs off to the freest nearby point and re-paths from there (a recovery waypoint); at the
            second stall on a segment it instead drives the straight segment to its current waypoint when
            that segment is clear (a "straight segment" event: the field can be untrackable in the thin
            valleys along walls, SPEC §2), then follows the field again; after ``max_stalls`` stalls on one
            segment the map edges from the region last left (all its orientations) to the target region
            are marked infeasible (only those to the target node, its orientation, when the robot stalled
            within ``approach_radius`` of it) and the task re-planned.
        approach_radius: see ``stall_window`` [m].
        stall_radius: see ``stall_window`` [m].
        straight_fallback: take the straight-segment fallback at a segment's second stall (``stall_window``);
            False keeps to the field and the back-off recovery (the mission as it ran before 2026-12-21).
        pos_tol, heading_tol: a planned node (region, θ) is reached within these tolerances.
        waypoint_capacity: the padded length of a waypoint path (static).
        capacity: obstacle capacity of the known world and of the padded true world used for collision
            checks (default :func:`default_capacity`: a power of two ≥ 32, so one compiled controller serves
            every built-in scenario in a mode).
        n_orientations: orientations per region in the navigation map.
        robot: controller gains and limits (default :func:`htjax.controller.make_robot`).
        record_every: keep every k-th controller step in the trajectory.
    """

    mode: str = "oracle"
    method: str = "ht"
    seed: int = 0
    start_jitter: float = 0.05
    dt: float = 0.05
    tick: float = 0.1
    lidar_range: float = 1.0
    lidar_resolution_deg: float = 1.0
    noise: float = 0.0
    cycles: int = 1
    max_time: float = 900.0
    segment_timeout: float = 90.0
    revise_period: float = 0.5
    stall_window: float = 5.0
    stall_distance: float = 0.03
    stall_radius: float = 0.1
    approach_radius: float = 0.5
    max_stalls: int = 3
    straight_fallback: bool = True
    pos_tol: float = 0.05
    heading_tol: float = 0.15
    waypoint_capacity: int = 32
    capacity: int | None = None
    n_orientations: int = 8
    robot: Robot | None = None
    record_every: int = 1

    def check(self) -> MissionConfig:
        """Validate every field; raises ValueError naming the field and the value."""
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got mode={self.mode!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got method={self.method!r}")
        for name in ("dt", "tick", "lidar_range", "lidar_resolution_deg", "max_time", "segment_timeout",
                     "pos_tol", "heading_tol", "stall_window", "stall_distance", "stall_radius",
                     "approach_radius"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {name}={v!r}")
        if not (isinstance(self.start_jitter, int | float) and math.isfinite(self.start_jitter)
                and self.start_jitter >= 0):
            raise ValueError(f"start_jitter must be ≥ 0, got start_jitter={self.start_jitter!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer ≥ 0, got seed={self.seed!r}")
        if not (isinstance(self.revise_period, int | float) and math.isfinite(self.revise_period)
                and self.revise_period >= 0):
            raise ValueError(f"revise_period must be ≥ 0, got revise_period={self.revise_period!r}")
        if not (math.isfinite(self.noise) and self.noise >= 0):
            raise ValueError(f"noise must be ≥ 0, got noise={self.noise!r}")
        ratio = self.tick / self.dt
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"tick must be a whole multiple of dt, got tick={self.tick}, dt={self.dt}")
        for name in ("cycles", "waypoint_capacity", "n_orientations", "record_every", "max_stalls"):
            v = getattr(self, name)
            lo = 0 if name == "cycles" else 1
            if not isinstance(v, int) or v < lo:
                raise ValueError(f"{name} must be an integer ≥ {lo}, got {name}={v!r}")
        if not isinstance(self.straight_fallback, bool):
            v = self.straight_fallback
            raise ValueError(f"straight_fallback must be True or False, got straight_fallback={v!r}")
        if self.waypoint_capacity < 2:
            raise ValueError(f"waypoint_capacity must be ≥ 2, got {self.waypoint_capacity}")
        return self


# --------------------------------------------------------------------------------------------- interfaces


class Navigator(Protocol):
    """Turns the known world into waypoint paths and region-to-region costs (the harmonic trees)."""

    def reset(self, world: World) -> None:
        """Start from this known world."""

    def add_obstacles(self, world: World, new: Sequence[Squircle]) -> None:
        """The known world gained ``new`` obstacles (raw, un-inflated); revise what they affect."""

    def path(self, pose: Sequence[float], target: Sequence[float]) -> np.ndarray | None:
        """Oriented waypoints (W, 3) from ``pose`` to ``target`` (the last row), or None if infeasible."""

    def cost(self, a: Sequence[float], b: Sequence[float]) -> float | None:
        """Cost of going from pose a to pose b (None if infeasible)."""


class Perception(Protocol):
    """Turns a lidar scan at a pose into newly known obstacles."""

    def sense(self, pose: Sequence[float], t: float) -> tuple[list[tuple[object, Squircle]], dict]:
        """Obstacles (raw squircles) that became known or whose estimate changed at this pose, each with a
        key (the true index in oracle mode, a track id in estimate mode), and scan data for the log."""


class DirectNavigator:
    """The trivial navigator: one waypoint (the target), costs ``‖Δq‖ + w|Δθ|`` (paper §4.1.1).

    It is the baseline without trees (the paper's OHPF); :class:`htjax.harmonic_trees` provides the
    harmonic-tree navigator.
    """

    def __init__(self, w: float = 0.2):
        self.w = w

    def reset(self, world: World) -> None:
        self.world = world

    def add_obstacles(self, world: World, new) -> None:
        self.world = world

    def path(self, pose, target):
        return np.asarray(target, np.float64)[None, :]

    def cost(self, a, b):
        d = abs(a[2] - b[2]) % (2 * math.pi)
        return math.hypot(b[0] - a[0], b[1] - a[1]) + self.w * min(d, 2 * math.pi - d)


class TreeNavigator:
    """Harmonic trees on the known world (paper §4.1.3, §4.2.3): region-to-region tree paths and costs.

    The start pose is an extra tree vertex (``"_start"``, the planner's start node), so the first segment
    has a tree too. A path is asked for from the robot's pose: at a region (within ``at_region`` m of its
    centre) the tree path from that region is used; between regions (a re-plan after a discovery, or a
    stall) the tree path from the region last left is re-searched and entered at its furthest waypoint
    that the robot sees along a free segment of the known world — so the robot never backtracks to a
    vertex it has passed. Discoveries revise the graph locally (:func:`htjax.planning.trees.revise`).

    ``headings`` chooses θ_Υ in the arc costs (26): ``"field"`` evaluates the oriented field for every arc
    (:func:`htjax.harmonic_trees.build_harmonic_trees`; exact, but ~2·10⁴ field evaluations per revision in
    ``office``: seconds per discovery on 2 cores); ``"straight"`` (default online) uses the field-free
    heading at the goal (:func:`htjax.planning.trees.straight_headings`, what −∇φ is where no obstacle bends
    it), so that Q₁ vanishes on straight arcs and (26) prices length plus turning: a revision costs only
    the graph operations (tens of ms).
    """

    def __init__(self, sc: Scenario, cfg: MissionConfig, start: Sequence[float], at_region: float = 0.1,
                 headings: str = "straight"):
        from htjax.planning.product import START

        if headings not in ("straight", "field"):
            raise ValueError(f"headings must be 'straight' or 'field', got headings={headings!r}")
        self.regions = {n: (r.center[0], r.center[1], r.theta) for n, r in sc.regions.items()}
        self.regions[START] = tuple(float(v) for v in start)
        self.start_name = START
        self.n_orientations = cfg.n_orientations
        self.at_region = at_region
        self.headings = headings
        self.last = START
        self.infeasible: list = []
        from htjax.planning.trees import SAFETY_BUFFER

        self.buffer = SAFETY_BUFFER

    #: the smallest safety buffer :meth:`relax` goes down to [m]
    min_buffer = 0.04

    def relax(self) -> bool:
        """Halve the trees' safety buffer (not below :attr:`min_buffer`) and rebuild them: the mission's
        answer to "no path" before it gives a map edge up. Fitted estimates are grown by a margin and the
        buffer keeps tree edges 0.15 m further out, which can shut every passage around the robot that the
        true obstacles leave open (measured: cluttered, estimate mode, seed 0, at 13.5 s). The field and
        the controller keep the robot safe with any buffer; a smaller one only brings the tree's edges
        closer to the obstacles. Returns False when the buffer is already at its minimum."""
        if self.buffer <= self.min_buffer + 1e-12:
            return False
        self.buffer = max(self.min_buffer, 0.5 * self.buffer)
        self.rebuild(self.world)
        return True

    def _costed(self, vg):
        from htjax.planning import trees as T

        og = T.OrientedGraph(vg, T.nav_thetas(self.n_orientations))
        pts, goals = og.requests()
        og.set_headings(T.straight_headings(pts, goals))
        return og

    def reset(self, world: World) -> None:
        from htjax.planning import trees as T

        self.world = world
        if self.headings == "field":
            from htjax.harmonic_trees import build_harmonic_trees

            self.ht = build_harmonic_trees(world, self.regions, n_orientations=self.n_orientations,
                                           buffer=self.buffer)
            self.vg, self.og = self.ht.graph, self.ht.oriented
        else:
            fs = T.free_space_of_squircles(world.workspace(), world.obstacles(), self.buffer)
            centres = {n: np.asarray(v[:2]) for n, v in self.regions.items()}
            self.vg = T.build_visibility_graph(fs, centres)
            self.og = self._costed(self.vg)
        self.trees = T.RegionTrees(self.og)
        self._cost = self.trees.edge_cost_function()
        self.last = self.start_name

    def rebuild(self, world: World) -> None:
        """Rebuild everything for a changed world (refined estimates), keeping the region last left."""
        last = self.last
        self.reset(world)
        self.last = last

    def follow_start(self, pose: Sequence[float]) -> tuple[float, float, float] | None:
        """Until the robot reaches its first region, the start vertex is where the robot is: moved there
        (:func:`htjax.planning.trees.move_region`; call before :meth:`add_obstacles`, which re-costs), and
        the new start pose returned (None once a region has been reached, or with ``headings="field"``,
        whose trees are not moved). Re-plans between regions search from the region last left, so the
        start's tree must hold where the robot is: measured in a random 8 m x 5 m world (estimate mode) the
        robot drove 1.7 m from a start 2 cm inside a wall estimate's safety buffer, the estimate then grew
        over the start, and the map's start had no edge left, so the mission stopped with no plan."""
        from htjax.planning import trees as T

        if self.last != self.start_name or self.headings != "straight":
            return None
        start = tuple(float(v) for v in pose)
        self.regions[self.start_name] = start
        self.vg = T.move_region(self.vg, self.start_name, start[:2])
        return start

    def add_obstacles(self, world: World, new) -> None:
        from htjax.planning import trees as T

        self.world = world
        if self.headings == "field":
            from htjax.harmonic_trees import revise_trees

            for sq in new:
                rep = revise_trees(self.ht, sq)
                self.ht = rep.trees
            self.vg, self.og = self.ht.graph, self.ht.oriented
        else:
            r = float(world.robot_radius)
            for sq in new:
                self.vg = T.revise(self.vg, sq.grown(r).boundary(256)).graph
            self.og = self._costed(self.vg)
        self.trees = T.RegionTrees(self.og)
        self.infeasible = self.trees.infeasible_regions() if self.headings == "field" else []
        self._cost = self.trees.edge_cost_function()

    def cost(self, a, b):
        return self._cost(a, b)

    def cost_matrix(self, poses) -> np.ndarray:
        """(M, M) tree costs between oriented poses (M, 3) in one go (∞: infeasible), as :meth:`cost`."""
        return self.trees.pose_costs(poses)

    def _region_at(self, q) -> str | None:
        best, name = self.at_region, None
        for n, (x, y, _) in self.regions.items():
            d = math.hypot(q[0] - x, q[1] - y)
            if d < best:
                best, name = d, n
        return name

    def path(self, pose, target):
        here = self._region_at(pose)
        to = self._region_at(target)
        if to is None or to == here:
            # already at the target region (a re-plan as the robot arrives): its tree path from itself would
            # be a loop out and back (measured: office, estimate mode, seed 1 circled through u1 six times)
            return np.asarray(target, np.float64)[None, :]
        src = here if here is not None else self.last
        theta_a = pose[2] if here is not None else self.regions[src][2]
        tp = self.trees.path(src, self.og.theta_index(theta_a), to, self.og.theta_index(target[2]))
        if tp is None:
            return None
        wps = np.asarray(tp.poses, np.float64)
        wps[-1] = np.asarray(target, np.float64)  # arrive with the planned heading exactly
        if here is not None:
            self.last = here
            return wps[1:] if len(wps) > 1 else wps
        # between regions: enter the path at its furthest waypoint visible along a free segment
        world = self.world
        for k in range(len(wps) - 1, 0, -1):
            seg = (np.linspace(0.0, 1.0, 50)[:, None] * (wps[k, :2] - np.asarray(pose[:2]))[None]
                   + np.asarray(pose[:2]))
            if bool(np.all(world.is_free_np(seg))):
                return wps[k:]
        # none of them is in sight (the robot was carried off the path, e.g. into a wall's pocket): a fresh
        # path from the robot's position through a vertex it sees (measured: office, estimate mode, seed 1
        # orbited for 190 s under a wall's arm, chasing a waypoint behind it)
        pts = self.vg.points
        seg = (np.linspace(0.0, 1.0, 50)[None, :, None] * (pts - np.asarray(pose[:2]))[:, None, :]
               + np.asarray(pose[:2]))
        visible = world.is_free_np(seg.reshape(-1, 2)).reshape(len(pts), -1).all(axis=1)
        fresh = self.trees.path_from_point(pose[:2], visible, to, self.og.theta_index(target[2]))
        if fresh is not None:
            out = np.asarray(fresh.poses, np.float64)
            out[-1] = np.asarray(target, np.float64)
            return out
        return wps[1:]


# ---------------------------------------------------------------------------------------------- control


#: how many times :func:`_control_steps` was traced (each trace is a compilation): tests count them
CONTROL_TRACES = [0]


@eqx.filter_jit
def _control_steps(robot: Robot, known: World, true_world: World, bounds, waypoints, index, pose, dt, hits,
                   hit_clearance, line, n_steps: int, oriented: bool = True):
    """``n_steps`` controller steps along ``waypoints`` (padded) in the known world; collisions and
    clearance against the true world. Returns the final (pose, index) and per-step (pose, v, ω, collided,
    clearance). ``oriented`` (static) picks the oriented-field law or the NF baseline's −∇φ law. ``hits``
    (n_rays, 2): the last scan's hit points, which the step guard also keeps ``hit_clearance`` clear of
    (:func:`htjax.rollouts.guarded_speed`). ``line`` (a traced bool, so no second compilation): drive the
    straight segment to the current waypoint instead (:func:`htjax.controller.line_control`, the stall
    fallback)."""
    CONTROL_TRACES[0] += 1
    law = track_control if oriented else gradient_control

    def body(carry, _):
        pose, index = carry
        v, w = waypoint_control(robot, known, waypoints, index, pose, law)
        v_l, w_l = line_control(robot, waypoints[index, :2], pose)
        v, w = jnp.where(line, v_l, v), jnp.where(line, w_l, w)
        v = guarded_speed(robot, known, pose, v, w, dt, points=hits, clearance=hit_clearance)
        new = unicycle_step(pose, v, w, dt)
        q = new[:2]
        free = free_margin(true_world, q) > 0
        clear = signed_clearance(true_world, bounds, q)
        return (new, next_index(robot, waypoints, index, q)), (new, v, w, ~free, clear)

    (pose, index), out = jax.lax.scan(body, (pose, index), None, length=n_steps)
    return pose, index, out


def default_capacity(n_true: int, mode: str) -> int:
    """Obstacle capacity of a mission's worlds: room for the true obstacles plus 4 (oracle: only true
    obstacles become known) or for twice as many plus 16 (estimate: clusters may split), rounded up to a
    power of two ≥ 32 — so the three built-ins share one compiled controller per mode (32 oracle, 64
    estimate), and the per-step cost (linear in the capacity) stays small."""
    need = n_true + 4 if mode == "oracle" else 2 * n_true + 16
    return max(32, 1 << (need - 1).bit_length())


def start_pose(sc: Scenario, cfg: MissionConfig) -> np.ndarray:
    """The mission's start: the scenario's for seed 0, else jittered reproducibly (and still free)."""
    start = np.asarray(sc.start, np.float64)
    if cfg.seed == 0 or cfg.start_jitter == 0:
        return start
    rng = np.random.default_rng(cfg.seed)
    for _ in range(100):
        r, a = cfg.start_jitter * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        cand = start + np.array([r * math.cos(a), r * math.sin(a), rng.uniform(-0.2, 0.2)])
        if bool(sc.world.is_free_np(cand[:2])):
            cand[2] = float(wrap_angle(cand[2]))
            return cand
    return start


def _pad_waypoints(wps: np.ndarray, capacity: int) -> np.ndarray:
    wps = np.asarray(wps, np.float64).reshape(-1, 3)
    if len(wps) > capacity:  # keep the last capacity−1 waypoints' spacing: drop the ones closest together
        keep = np.linspace(0, len(wps) - 1, capacity).round().astype(int)
        wps = wps[np.unique(keep)]
    pad = np.repeat(wps[-1:], capacity - len(wps), axis=0)
    return np.concatenate([wps, pad], axis=0)


# ---------------------------------------------------------------------------------------------- results


@dataclasses.dataclass
class MissionResult:
    """What a mission did. ``metrics`` is the JSON summary (see :func:`run_mission`)."""

    scenario: Scenario
    task: str
    config: MissionConfig
    times: np.ndarray  # (T,)
    poses: np.ndarray  # (T, 3)
    controls: np.ndarray  # (T, 2)
    visits: list[tuple[float, str]]  # (time, region) at every region entry
    plan_changes: list[dict]
    updates: list[dict]
    events: list[dict]
    known_obstacles: list[Squircle]
    final_paths: list[np.ndarray]
    metrics: dict
    scans: list[dict] = dataclasses.field(default_factory=list)


def _letters(regions: Sequence[str]) -> list[frozenset]:
    return [frozenset({r}) for r in regions]


# ---------------------------------------------------------------------------------------------- mission


def stalled(history: Sequence[tuple[float, np.ndarray]], goal: Sequence[float], cfg: MissionConfig) -> bool:
    """Whether the robot is stalled, from its (time, pose) samples over the last ``cfg.stall_window`` s
    (oldest first; the last is now): it moved less than ``stall_distance`` and turned less than 0.05 rad,
    or it circled: it kept within ``stall_radius`` of where it was and got no closer than ``stall_distance``
    to ``goal`` (while outside 2 ``pos_tol`` of it). Measured: office, estimate mode, seed 2 spun for 290 s
    on a 6 cm loop round a saddle of the field 0.45 m from d1, turning all the while, which the first test
    alone never caught."""
    (t_old, p_old), (t_now, pose) = history[0], history[-1]
    if t_now - t_old < cfg.stall_window - 1e-9:
        return False
    if (math.hypot(*(pose[:2] - p_old[:2])) < cfg.stall_distance
            and abs(float(wrap_angle(pose[2] - p_old[2]))) < 0.05):
        return True
    to_goal = lambda p: math.hypot(p[0] - goal[0], p[1] - goal[1])  # noqa: E731
    spread = max(math.hypot(*(p[:2] - p_old[:2])) for _, p in history)
    no_closer = to_goal(pose) > max(2 * cfg.pos_tol, to_goal(p_old) - cfg.stall_distance)
    return spread < cfg.stall_radius and no_closer


class _Mission:
    def __init__(self, sc: Scenario, task: str, cfg: MissionConfig, navigator: Navigator,
                 perception: Perception, progress):
        self.sc, self.cfg, self.nav, self.perc = sc, cfg, navigator, perception
        self.task = task
        self.robot = make_robot() if cfg.robot is None else cfg.robot
        cap = cfg.capacity if cfg.capacity is not None else default_capacity(len(sc.obstacles), cfg.mode)
        if cap < len(sc.obstacles):
            raise ValueError(f"capacity must be ≥ the scenario's {len(sc.obstacles)} obstacles, "
                             f"got capacity={cap}")
        params = {k: v for k, v in sc.params.items() if k != "capacity"}
        # the true world, padded like the known one (one compiled controller for every scenario)
        self.true_world = World.build(sc.workspace, sc.obstacles, sc.robot_radius, capacity=cap, **params)
        self.bounds = padded_boundaries(self.true_world)
        self.known = World.build(sc.workspace, [], sc.robot_radius, capacity=cap, **params)
        self.known_raw: list[Squircle] = []
        self.known_by_key: dict = {}
        self.progress = progress
        self.plan_changes: list[dict] = []
        self.updates: list[dict] = []
        self.events: list[dict] = []
        self.visits: list[tuple[float, str]] = []
        self.t = 0.0
        self.line = False  # driving the straight segment to ``self.path[0]`` (stall fallback)
        self.planning_s = 0.0
        self.tasks = [task]
        self.phase = "prefix"
        self.cycles_done = 0
        self._pending_new, self._pending_rebuild, self._pending_counts = [], False, [0, 0]
        self._pending_world_s = self._pending_sense_s = 0.0
        self._last_revision = -math.inf
        self._costs: dict = {}  # (region or start, region) → the cost last given to the map (update_costs)

    # ---- planning
    def _region_pose(self, node: NavNode) -> tuple[float, float, float]:
        return self.planner.nav.poses[node]

    def synthesise(self):
        t0 = time.perf_counter()
        self.nav.reset(self.known)
        regions = {n: r.center for n, r in self.sc.regions.items()}
        self.planner = Planner(regions, self.task, start=tuple(self.pose),
                               n_orientations=self.cfg.n_orientations, cost=self.nav.cost)
        plan = self.planner.plan()
        dt = time.perf_counter() - t0
        self.planning_s += dt
        if not plan.ok:
            raise ValueError(f"no initial plan for task {self.task!r}: {plan.message}")
        self._adopt(plan, "initial synthesis", dt)

    def _adopt(self, plan: Plan, reason: str, seconds: float):
        """Follow ``plan`` from its first state (the current product state)."""
        self.plan = plan
        # Tags: "p" prefix, "s" suffix, "e" the end of a suffix turn. Re-planned during the suffix, the new
        # prefix (current state → accepting state) completes the turn under way: it ends with "e" and one
        # turn fewer follows, so a re-plan never adds a suffix turn.
        prefix = list(plan.prefix[1:])
        turns = self.cfg.cycles - self.cycles_done
        if self.phase == "suffix" and prefix:
            ptags = ["s"] * (len(prefix) - 1) + ["e"]
            turns -= 1
        else:
            ptags = ["p"] * len(prefix)
        suffix = list(plan.suffix)
        stags = (["s"] * (len(suffix) - 1) + ["e"]) if suffix else []
        turns = max(turns, 0)
        self.queue = prefix + suffix * turns
        self.queue_tags = ptags + stags * turns
        self.state = plan.prefix[0]
        self.plan_changes.append(dict(time=self.t, reason=reason, seconds=seconds,
                                      prefix=[[s[0].region, s[0].theta] for s in plan.prefix],
                                      suffix=[[s[0].region, s[0].theta] for s in plan.suffix],
                                      cost=plan.cost))
        self._new_segment()

    def _replan(self, reason: str) -> bool:
        t0 = time.perf_counter()
        plan = self.planner.replan(self.state)
        # no plan left: first relax the trees' safety buffer (TreeNavigator.relax), re-cost and retry
        while not plan.ok and self._relax(reason):
            plan = self.planner.replan(self.state)
        dt = time.perf_counter() - t0
        self.planning_s += dt
        if not plan.ok:
            self.failure = plan.message
            self.plan_changes.append(dict(time=self.t, reason=f"{reason}: no plan", seconds=dt,
                                          message=plan.message))
            return False
        self._adopt(plan, reason, dt)
        return True

    def _new_segment(self):
        self.segment_t0 = self.t
        self.segment_retries = 0
        self._history = []
        self._set_path()

    def _set_path(self, via=None):
        """The waypoint path to the next planned node, from the robot's pose (or through ``via`` first)."""
        if not self.queue:
            self.wps = None
            return
        target = self._region_pose(self.queue[0][0])
        t0 = time.perf_counter()
        path = self.nav.path(tuple(self.pose) if via is None else tuple(via), target)
        # path queries are planning too (RRT* spends its time here)
        self.planning_s += time.perf_counter() - t0
        if path is not None and via is not None:
            path = np.concatenate([np.asarray(via, np.float64)[None, :], np.asarray(path, np.float64)])
        if path is None:  # the navigator says this region cannot be reached from here
            self.wps = None
            self.blocked = True
            return
        self.blocked = False
        self.line = False
        self.path = np.asarray(path, np.float64)
        self.wps = jnp.asarray(_pad_waypoints(self.path, self.cfg.waypoint_capacity))
        self.index = jnp.zeros((), jnp.int64)

    def update_costs(self) -> int:
        """Re-cost the navigation map from the navigator after a discovery: every orientation pair of the
        regions (a, b), a ≠ b, and of the start node to b, gets the cost between their poses with the
        scenario's default headings.

        Only pairs whose cost changed since the last update are touched (each change rewrites its product
        edges); returns how many changed. One cost per region pair (not per heading pair, as at the initial
        synthesis): with per-heading costs each discovery tipped the planned arrival heading while the robot
        approached, and it looped to meet it (measured in ``cluttered``: 44 m instead of 30 m)."""
        nav = self.planner.nav
        names = [nav.start.region] + list(self.sc.regions)
        poses = np.array([nav.poses[nav.start]]
                         + [nav.poses[nav.node(n, self.sc.regions[n].theta)] for n in names[1:]], np.float64)
        if hasattr(self.nav, "cost_matrix"):
            new = np.asarray(self.nav.cost_matrix(poses), np.float64)
        else:
            new = np.array([[math.inf if (c := self.nav.cost(pa, pb)) is None else c for pb in poses]
                            for pa in poses], np.float64)
        changed = 0
        for i, a in enumerate(names):
            for j, b in enumerate(names[1:], start=1):
                if i == j:
                    continue
                c = float(new[i, j])
                old = self._costs.get((a, b))
                if old is not None and (c == old or abs(c - old) <= 1e-9 * max(1.0, abs(c))):
                    continue
                self._costs[(a, b)] = c
                self.planner.set_edge_cost(nav.start if i == 0 else a, b, c if math.isfinite(c) else None)
                changed += 1
        return changed

    # ---- the loop
    def run(self):
        cfg = self.cfg
        self.pose = start_pose(self.sc, cfg)
        self.blocked = False
        self.failure = None
        self.synthesise()
        n_sub = int(round(cfg.tick / cfg.dt))
        self.hits = jnp.full((int(round(360.0 / cfg.lidar_resolution_deg)), 2), 1e6)  # no scan yet
        clear = self.sc.robot_radius + getattr(self.perc, "margin", 0.0)
        self.hit_clearance = jnp.asarray(clear, jnp.float64)
        pending = list(self.sc.events)
        times, poses, controls = [0.0], [self.pose.copy()], [np.zeros(2)]
        collided_prev, collisions, min_clear = False, 0, math.inf
        inside = {n: False for n in self.sc.regions}
        bar = self.progress(total=int(cfg.max_time / cfg.tick)) if self.progress else None
        while self.t < cfg.max_time - 1e-9:
            # sense and update
            t0 = time.perf_counter()
            new, seen = self.perc.sense(self.pose, self.t)
            sense_s = time.perf_counter() - t0
            if cfg.mode == "estimate" and "scan" in seen:
                # the step guard keeps the robot radius plus the estimates' margin clear of the last scan's
                # hits (guarded_speed): what the fits miss; the margin also covers most of the excess of an
                # inflated squircle's corner over the true one grown by the radius (in oracle mode the known
                # world is the truth, and the guard has nothing to add)
                sc = seen["scan"]
                self.hits = jnp.asarray(np.where(np.asarray(sc.hit)[:, None], np.asarray(sc.points), 1e6))
            if new:
                self._integrate(new, sense_s)
            if self._pending_counts != [0, 0] and self.t - self._last_revision >= cfg.revise_period - 1e-9:
                self._revise()
            while pending and pending[0].time <= self.t + 1e-9:
                self._contingent(pending.pop(0))
            if not self.queue or self.failure is not None:  # done, or no plan is left: stop and report
                break
            # no path to the next node: drop that map edge and re-plan, until a plan has a first path or
            # the planner reports that none is left (each try removes an edge, so this ends)
            while self.wps is None and self.blocked and self.failure is None:
                if not self._on_blocked():
                    break
            if self.wps is None:
                if self.failure is None:
                    self.failure = f"no path from the robot's pose to {self.queue[0][0].region}"
                break
            # control
            pose, index, out = _control_steps(self.robot, self.known, self.true_world, self.bounds, self.wps,
                                              self.index, jnp.asarray(self.pose), cfg.dt, self.hits,
                                              self.hit_clearance, jnp.asarray(self.line), n_sub,
                                              cfg.method != "nf")
            self.index = index
            out = jax.device_get(out)
            self.pose = np.asarray(pose)
            for k in range(n_sub):
                self.t = round(self.t + cfg.dt, 10)
                c = bool(out[3][k])
                collisions += int(c and not collided_prev)
                collided_prev = c
                min_clear = min(min_clear, float(out[4][k]))
                times.append(self.t)
                poses.append(np.asarray(out[0][k]))
                controls.append(np.array([out[1][k], out[2][k]]))
                q = out[0][k][:2]
                for n, r in self.sc.regions.items():
                    now = math.hypot(q[0] - r.center[0], q[1] - r.center[1]) < r.radius
                    if now and not inside[n]:
                        self.visits.append((self.t, n))
                    inside[n] = now
            if bar is not None:
                bar.update(1)
            if self.line and math.dist(self.pose[:2], self.path[0][:2]) < cfg.pos_tol:
                self._set_path()  # at the segment's end: back to the field, re-pathed from here
            self._check_target()
        if bar is not None:
            bar.close()
        self.times, self.poses, self.controls = np.array(times), np.array(poses), np.array(controls)
        self.collisions, self.min_clear = collisions, min_clear

    def _relax(self, reason: str) -> bool:
        """Halve the navigator's safety buffer if it can (:meth:`TreeNavigator.relax`) and re-cost the map;
        logged as an event. False when there is nothing left to relax."""
        relax = getattr(self.nav, "relax", None)
        if relax is None or not relax():
            return False
        self.events.append(dict(time=self.t, kind="safety buffer relaxed", buffer=self.nav.buffer,
                                reason=reason))
        self.update_costs()
        return True

    def _on_blocked(self) -> bool:
        """The navigator has no path to the next node: mark the map edge infeasible and re-plan."""
        target = self.queue[0][0]
        here = self.state[0]
        while self._relax(f"no path to {target.region}"):
            self._set_path()
            if self.wps is not None:
                return True
        self.planner.remove_edge(here, target.region)
        return self._replan(f"no path from {here.region} to {target.region}")

    def _check_target(self):
        target = self.queue[0][0]
        goal = self._region_pose(target)
        err = math.hypot(self.pose[0] - goal[0], self.pose[1] - goal[1])
        herr = abs(float(wrap_angle(self.pose[2] - goal[2]))) if self.cfg.method != "nf" else 0.0
        if err < self.cfg.pos_tol and herr < self.cfg.heading_tol:
            self.state = self.queue.pop(0)
            tag = self.queue_tags.pop(0)
            if tag == "e":
                self.cycles_done += 1
            if tag != "p" or not self.queue_tags or self.queue_tags[0] != "p":
                self.phase = "suffix"  # the prefix is done (we are at the accepting state) or a turn runs
            self._new_segment()
            return
        self._history.append((self.t, self.pose.copy()))
        while self._history and self._history[0][0] < self.t - self.cfg.stall_window - 1e-9:
            self._history.pop(0)
        still = stalled(self._history, goal, self.cfg)
        if still or self.t - self.segment_t0 > self.cfg.segment_timeout:
            self.segment_retries += 1
            self._history = []
            self.events.append(dict(time=self.t, kind="stall", target=target.region,
                                    retries=self.segment_retries))
            if self.segment_retries < self.cfg.max_stalls or self.cfg.method == "nf":
                self.segment_t0 = self.t
                if not (self.cfg.straight_fallback and self.segment_retries >= 2 and self._drive_line()):
                    self._recover(goal)
            else:
                # from every orientation of the region last left (from another one the tree path is the same
                # route: office, estimate mode, seed 3 stalled at one door from each of u1's 8 orientations in
                # turn, 70 s apiece, and ran out of time); to the target's every orientation, or only to the
                # target node when the robot stalled on its final approach (the heading is what failed)
                near = err < self.cfg.approach_radius
                self.planner.remove_edge(self.state[0].region, target if near else target.region)
                self._replan(f"stalled on the way to {target.region}")

    def _segment_clear(self, a, b, step: float = 0.02) -> bool:
        """Is the straight segment a → b free in the known world, and farther than the step guard's clearance
        from the last scan's hits?"""
        n = max(2, int(math.ceil(math.dist(a, b) / step)) + 1)
        seg = np.linspace(0.0, 1.0, n)[:, None] * (np.asarray(b) - np.asarray(a)) + np.asarray(a)
        return bool(self.known.is_free_np(seg).all() and self._clear_of_hits(seg).all())

    def _clear_of_hits(self, points) -> np.ndarray:
        """Per point (n, 2): farther than the step guard's clearance from every hit of the last scan?"""
        d = np.linalg.norm(np.asarray(points)[:, None, :] - np.asarray(self.hits)[None, :, :], axis=-1)
        return d.min(axis=1) > float(self.hit_clearance)

    def _drive_line(self) -> bool:
        """The fallback after a second stall on one segment: when the straight segment to the current
        waypoint is clear (:meth:`_segment_clear`), drive it (:func:`htjax.controller.line_control`), then
        follow the field again from there. The field can be untrackable near walls (SPEC §2: valleys a few
        cm wide hugging wall faces, where a goal near a wall puts a low-φ moat round the other walls; office,
        estimate mode, seed 0 circled at the corner of one 5 cm from its face). False (nothing done) when the
        segment is not clear."""
        wp = self.path[min(int(self.index), len(self.path) - 1)]
        here = self.pose[:2]
        if math.dist(here, wp[:2]) < self.cfg.pos_tol or not self._segment_clear(here, wp[:2]):
            return False
        self.path = np.asarray(wp, np.float64)[None, :]
        self.wps = jnp.asarray(_pad_waypoints(self.path, self.cfg.waypoint_capacity))
        self.index = jnp.zeros((), jnp.int64)
        self.line = True
        self.events.append(dict(time=self.t, kind="straight segment", to=[float(x) for x in wp]))
        return True

    def _recover(self, goal):
        """Back off to the freest point 0.25 m around the robot (known world), then re-path from there. The
        way there keeps the step guard's clearance from the last scan's hits (in estimate mode the known world
        can miss part of an obstacle, and its freest point can lie inside that part)."""
        q = self.pose[:2]
        ang = np.linspace(-math.pi, math.pi, 36, endpoint=False)
        cand = q[None, :] + 0.25 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        ws, obs = self.known.workspace(), self.known.obstacles()
        from htjax.shapes import beta_np

        def margin(p):
            vals = [-beta_np(p, ws)] + [beta_np(p, o) for o in obs]
            return np.min(np.stack(vals), axis=0)

        seg_ok = np.ones(len(cand), bool)
        for f in np.linspace(0.1, 1.0, 6):
            p = q[None, :] + f * (cand - q[None, :])
            seg_ok &= margin(p) > 0
            seg_ok &= self._clear_of_hits(p)
        score = np.where(seg_ok, margin(cand), -np.inf)
        k = int(np.argmax(score))
        if not np.isfinite(score[k]):
            self._set_path()
            return
        back = np.array([*cand[k], ang[k]])
        self._set_path(via=back)

    def _integrate(self, changes: list, sense_s: float):
        """Add new obstacles (fast path: same shapes) or, when an estimate was refined, rebuild the known
        world from all current estimates (same capacity: same shapes, no compilation)."""
        t0 = time.perf_counter()
        # (key, None) removes an obstacle (an estimate merged into another): the world is rebuilt
        added = [(k, sq) for k, sq in changes if k not in self.known_by_key and sq is not None]
        refined = [(k, sq) for k, sq in changes if k in self.known_by_key]
        known = self.known
        new = []
        try:
            if refined:
                trial = dict(self.known_by_key)
                trial.update(dict(changes))
                trial = {k: sq for k, sq in trial.items() if sq is not None}
                params = {k: v for k, v in self.sc.params.items() if k != "capacity"}
                known = World.build(self.sc.workspace, list(trial.values()), self.sc.robot_radius,
                                    capacity=self.known.capacity, **params)
                self.known_by_key = trial
            else:
                for k, sq in added:
                    known = known.add_obstacle(sq)
                    self.known_by_key[k] = sq
                    new.append(sq)
        except ValueError as err:  # e.g. estimates whose overlaps are no forest: keep the last valid world
            self.events.append(dict(time=self.t, kind="update rejected", reason=str(err)))
            if known is self.known:
                return
        self.known = known
        self.known_raw = list(self.known_by_key.values())
        t1 = time.perf_counter()
        self.planning_s += t1 - t0
        self._pending_new.extend(new)
        self._pending_rebuild |= bool(refined)
        self._pending_counts[0] += len(added)
        self._pending_counts[1] += len(refined)
        self._pending_world_s += t1 - t0
        self._pending_sense_s += sense_s

    def _revise(self):
        """Revise the trees, the map's costs and the plan for what was discovered since the last revision
        (discoveries within ``revise_period`` are handled together; the potential already has them)."""
        t1 = time.perf_counter()
        moved = getattr(self.nav, "follow_start", lambda pose: None)(tuple(self.pose))
        if moved is not None:  # the map's start node is where the robot is (TreeNavigator.follow_start)
            self.planner.nav.poses[self.planner.nav.start] = moved
        if self._pending_rebuild:
            getattr(self.nav, "rebuild", self.nav.reset)(self.known)
        else:
            self.nav.add_obstacles(self.known, self._pending_new)
        t2 = time.perf_counter()
        n_new, n_ref = self._pending_counts
        what = f"{n_new} new, {n_ref} refined obstacle(s)" if n_ref else f"{n_new} new obstacle(s)"
        row = dict(time=self.t, new=n_new, refined=n_ref, sense_s=self._pending_sense_s,
                   world_s=self._pending_world_s, trees_s=t2 - t1, known=len(self.known_raw))
        self._pending_new, self._pending_rebuild, self._pending_counts = [], False, [0, 0]
        self._pending_world_s = self._pending_sense_s = 0.0
        self._last_revision = self.t
        if self.cfg.method == "nf":  # no task adaptation: the potential changed, the plan does not
            self._set_path()
            self.planning_s += t2 - t1
            self.updates.append(dict(row, plan_s=0.0))
            return
        n_changed = self.update_costs()
        t3 = time.perf_counter()
        self.planning_s += t3 - t1
        if n_changed == 0 and not self.blocked:  # the map's costs are unchanged: so is the optimal plan
            self._set_path()  # (adds its own time to planning_s): the current segment's path may change
            self.updates.append(dict(row, plan_s=time.perf_counter() - t2, costs_changed=0))
            return
        old = [s[0] for s in self.queue]
        ok = self._replan(what)  # adds its own time to planning_s
        t4 = time.perf_counter()
        if ok and [s[0] for s in self.queue] == old:  # same plan: only the current segment's path changed
            self.plan_changes.pop()
        self.updates.append(dict(row, plan_s=t4 - t2, costs_changed=n_changed))

    def _contingent(self, ev):
        self.tasks.append(ev.task)
        if self.cfg.method == "nf":  # no task adaptation: the request is logged and not served
            self.events.append(dict(time=self.t, kind="contingent task ignored (no adaptation)",
                                    task=ev.task))
            return
        t0 = time.perf_counter()
        plan = self.planner.add_task(ev.task, self.state, first=True)
        dt = time.perf_counter() - t0
        self.planning_s += dt
        self.events.append(dict(time=self.t, kind="contingent task", task=ev.task, seconds=dt))
        if plan.ok:
            self._adopt(plan, f"contingent task {ev.task}", dt)
        else:
            self.failure = plan.message

    # ---- results
    def metrics(self) -> dict:
        regions = [r for _, r in self.visits]
        formula = as_formula(self.task) if len(self.tasks) == 1 else And(*[as_formula(t) for t in self.tasks])
        finished = not self.queue
        # the lasso: the last executed suffix turn is the cycle (a co-safety plan's suffix may be a stay)
        n_cycle = len(self.plan.suffix)
        if finished and self.cfg.cycles > 0 and n_cycle and len(regions) >= 1:
            cyc_regions = [s[0].region for s in self.plan.suffix]
            k = len(regions) - len(cyc_regions)
            if k >= 0 and regions[k:] == cyc_regions:
                prefix, cycle = regions[:k], regions[k:]
            else:
                prefix, cycle = regions, cyc_regions
        else:
            prefix, cycle = regions, regions[-1:] or []
        sat = bool(cycle) and satisfies(formula, _letters(prefix), _letters(cycle))
        steps = np.diff(self.poses[:, :2], axis=0)
        distance = float(np.sum(np.hypot(steps[:, 0], steps[:, 1])))
        w = self.controls[1:, 1]
        sig = np.abs(w) >= 0.2
        signs = np.sign(w[sig])
        reversals = int(np.sum(signs[1:] != signs[:-1])) if len(signs) > 1 else 0
        return dict(
            scenario=self.sc.name,
            task=self.task,
            tasks=self.tasks,
            mode=self.cfg.mode,
            seed=self.cfg.seed,
            finished=finished,
            task_satisfied=sat,
            trace=regions,
            trace_prefix=prefix,
            trace_cycle=cycle,
            distance_m=distance,
            execution_s=float(self.t),
            planning_s=float(self.planning_s),
            replans=len(self.plan_changes) - 1,
            collisions=int(self.collisions),
            min_clearance_m=float(self.min_clear),
            oscillation=reversals / max(distance, 1e-9),
            stalls=sum(e["kind"] == "stall" for e in self.events),
            straight_segments=sum(e["kind"] == "straight segment" for e in self.events),
            known_obstacles=len(self.known_raw),
            true_obstacles=len(self.sc.obstacles),
            updates=len(self.updates),
            update_ms_median=float(np.median([u["world_s"] + u["trees_s"] + u["plan_s"]
                                              for u in self.updates]) * 1e3) if self.updates else 0.0,
            failure=self.failure,
        )


def run_mission(scenario: str | Scenario, task: str | None = None, config: MissionConfig | None = None,
                navigator: Navigator | None = None, perception: Perception | None = None,
                progress: bool = False) -> MissionResult:
    """Run the hybrid online mission of the paper (§4.2) on a scenario.

    Args:
        scenario: a built-in name, a YAML path or a :class:`Scenario`.
        task: an LTL task over the region names (default: the scenario's).
        config: :class:`MissionConfig` (mode, seed, lidar, tolerances, ...).
        navigator: paths and costs on the known world (default: harmonic trees).
        perception: how scans become obstacles (default: the lidar in ``config.mode``).
        progress: show a tqdm bar over simulated time.

    Returns:
        A :class:`MissionResult`; its ``metrics`` has ``task_satisfied`` (the trace checked by the LTL
        evaluator), ``trace``, ``distance_m``, ``execution_s`` (simulated), ``planning_s`` (initial synthesis
        and every adaptation, wall clock), ``replans``, ``collisions``, ``min_clearance_m``, ``oscillation``
        (sign changes of ω above 0.2 rad/s per metre, as in :func:`htjax.rollout`), ``stalls`` and
        ``straight_segments`` (how often the robot stalled, and how often it fell back on driving a clear
        straight segment, :class:`MissionConfig` ``stall_window``).

    Raises:
        ValueError: for a bad task (naming it), a bad config field, a scenario without regions or task, or
            when no initial plan exists (e.g. an unreachable region).
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    cfg = (config or MissionConfig()).check()
    task = sc.task if task is None else task
    if not sc.regions:
        raise ValueError(f"scenario {sc.name} has no regions")
    if not task or not task.strip():
        raise ValueError(f"scenario {sc.name} has no task: give one with task=...")
    as_formula(task)  # raises LTLSyntaxError (a ValueError) with the column
    if navigator is None:
        navigator = default_navigator(sc, cfg)
    if perception is None:
        perception = default_perception(sc, cfg)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = lambda total: tqdm(total=total, desc=f"htjax run {sc.name}", unit="tick")  # noqa: E731
    m = _Mission(sc, task, cfg, navigator, perception, bar)
    m.run()
    return MissionResult(
        scenario=sc, task=task, config=cfg, times=m.times, poses=m.poses, controls=m.controls,
        visits=m.visits, plan_changes=m.plan_changes, updates=m.updates, events=m.events,
        known_obstacles=list(m.known_raw),
        final_paths=[m.path] if getattr(m, "path", None) is not None else [], metrics=m.metrics(),
    )


def default_navigator(sc: Scenario, cfg: MissionConfig) -> Navigator:
    """The navigator of ``cfg.method``: harmonic trees for ``ht``, RRT* for ``rrtstar`` (ValueError with the
    install hint without OMPL), :class:`DirectNavigator` otherwise."""
    if cfg.method == "rrtstar":
        from htjax.planning.rrtstar import RRTStarNavigator

        return RRTStarNavigator(seed=cfg.seed)
    if cfg.method == "ht":
        return TreeNavigator(sc, cfg, start_pose(sc, cfg))
    return DirectNavigator()


class LidarOracle:
    """Oracle perception (paper Assumption 2): an obstacle becomes known exactly once a lidar ray hits it.

    The lidar (:func:`htjax.lidar.scan`, eq. [5]) casts rays against the true, un-inflated squircles and
    the workspace boundary; rays stop at the first hit, so occluded obstacles stay unknown.
    """

    def __init__(self, sc: Scenario, cfg: MissionConfig):
        from htjax import lidar

        self._lidar = lidar
        self.obstacles = list(sc.obstacles)
        self.workspace = sc.workspace
        self.centers = np.array([o.center for o in self.obstacles]).reshape(-1, 2)
        self.radii = np.array([math.hypot(*o.half) for o in self.obstacles])  # circumradius
        self.known = np.zeros(len(self.obstacles), bool)
        self.cfg = cfg
        self.key = jax.random.key(cfg.seed)
        self._padded = {}  # culled index set -> its padded lidar.Obstacles (the true world never changes)

    def scan(self, pose):
        """A scan against the obstacles that can be within range (the others cannot be hit: culled on the
        host, so the ray × obstacle kernel stays small; padded to a power of two, few compilations).
        Returns the scan and the obstacle indices of its columns. The padded arrays of each culled set are
        built once (a mission meets a few dozen sets in ~1,000 scans; building them was 12% of an oracle
        office mission, 2026-12-23)."""
        self.key, sub = jax.random.split(self.key)
        near = np.nonzero(np.hypot(*(self.centers - np.asarray(pose[:2])).T) - self.radii
                          <= self.cfg.lidar_range + 1e-9)[0]
        culled = tuple(near.tolist())
        if culled not in self._padded:
            self._padded[culled] = self._lidar.Obstacles.from_squircles([self.obstacles[i] for i in near],
                                                                        self.workspace)
        obs = self._padded[culled]
        scan = self._lidar.scan(obs, pose, max_range=self.cfg.lidar_range,
                                resolution_deg=self.cfg.lidar_resolution_deg, noise=self.cfg.noise, key=sub)
        return scan, near

    def sense(self, pose, t):
        sc, near = self.scan(pose)
        idx = np.asarray(sc.obstacle)
        seen = near[np.unique(idx[idx >= 0])]
        fresh = [int(i) for i in seen if not self.known[i]]
        self.known[fresh] = True
        return [(i, self.obstacles[i]) for i in fresh], {"scan": sc}


class LidarEstimate(LidarOracle):
    """Estimate perception (SPEC §11): squircles fitted to the lidar points only
    (:class:`htjax.estimation.Mapper`: clustering, batched Levenberg–Marquardt fits, refinement, merging).

    Estimates never cover the regions or the robot (``keep_free`` discs). A track is reported when it is
    new, and again when its refined estimate reaches more than ``grow`` metres beyond the one reported
    last (a conservative estimate that only shrinks or shifts inside itself is kept: re-planning for every
    millimetre of refinement would cost a world rebuild per scan). Fitting runs every ``period`` seconds
    (default 0.5 s, 2 Hz): the robot moves at most v_max·period = 0.5 m between fits, half the lidar range.
    Estimates enter the known world grown by ``margin`` (3 cm: a side seen at a grazing angle or an unseen
    thickness is otherwise under-estimated by a few cm; measured in ``office``: −1.7 cm clearance without it).
    The known obstacles must stay a forest of stars: an estimate that would close an overlap cycle is cut
    back to touch all but one of the obstacles it overlaps (:func:`htjax.estimation.fit_into_forest`;
    counted in ``cut``; ``dropped`` when no cut works), and a track merged into another is reported as
    ``(key, None)``: the mission removes it from the known world. What enters the known world is also cut
    back (:func:`htjax.estimation.cut_back`) to leave the robot's centre ``robot_gap`` (2 cm, radially)
    outside it once grown by the robot's radius: the mapper keeps the raw estimates off a disc round the
    robot, but the margin and the growth (:meth:`htjax.shapes.Squircle.grown`, which exceeds the Minkowski
    sum at corners) reach further at a corner, and a robot inside a known obstacle has no field to follow
    (measured 2026-12-25: a random 8 m x 5 m world, the robot 10.4 cm from an estimate's corner, inside it
    grown, stood still from 26.5 s on until the mission gave its last region up).
    """

    def __init__(self, sc: Scenario, cfg: MissionConfig, grow: float = 0.02, period: float = 0.5,
                 margin: float = 0.03, robot_gap: float = 0.02):
        super().__init__(sc, cfg)
        self.margin = margin
        self.period = period
        self.next_t = 0.0
        from htjax.estimation import Mapper

        self.region_discs = [(r.center[0], r.center[1], r.radius) for r in sc.regions.values()]
        self.robot_radius = sc.robot_radius
        self.mapper = Mapper(workspace=sc.workspace, keep_free=self.region_discs)
        self.reported: dict[int, Squircle] = {}  # the estimate last reported per track
        self.in_world: dict[int, Squircle] = {}  # what it became in the known world (grown, maybe cut)
        from htjax.world import DEFAULT_DEPTH_CAPACITY

        self.depth_capacity = sc.params.get("depth_capacity", DEFAULT_DEPTH_CAPACITY)
        self.cut = self.dropped = 0  # estimates cut back / not reported to keep the known forest a forest
        self.grow = grow
        self.robot_gap = robot_gap

    def _extends(self, new: Squircle, old: Squircle) -> bool:
        from htjax.estimation import _distance_np

        return bool(np.max(_distance_np(new.boundary(128), old)) > self.grow)

    def sense(self, pose, t):
        from htjax.estimation import _distance_np, cut_back, fit_into_forest

        if t < self.next_t - 1e-9:  # the fits run at 1/period Hz (the robot moves ≤ v_max·period between)
            return [], {}
        self.next_t = t + self.period
        sc, _ = self.scan(pose)
        keep = self.region_discs + [(float(pose[0]), float(pose[1]), self.robot_radius + 0.05)]
        here = np.asarray(pose[:2], np.float64)

        def on_robot(s: Squircle) -> bool:  # the known world's obstacle (grown by the radius) near the robot
            return float(_distance_np(here, s.grown(self.robot_radius))) < self.robot_gap
        changed = self.mapper.update(sc, keep_free=keep)
        alive = {tr.id for tr in self.mapper.tracks}
        out = []
        for k in list(self.reported):  # merged-away tracks: their obstacle lives on in the merged one
            if k not in alive:
                del self.reported[k]
                if self.in_world.pop(k, None) is not None:
                    out.append((k, None))  # removed from the known world (it is rebuilt)
        for tr in changed:
            sq = tr.squircle
            old = self.reported.get(tr.id)
            if old is None or self._extends(sq, old):
                # the known obstacles must stay a forest: an estimate closing an overlap cycle is cut
                # back to touch all but one of the obstacles it overlaps (or, failing that, not reported)
                others = [v for key, v in self.in_world.items() if key != tr.id]

                def into_forest(s: Squircle, others=others) -> Squircle | None:
                    return fit_into_forest(s, others, self.workspace, self.robot_radius, self.depth_capacity)

                fit = into_forest(sq.inflated(self.margin))
                if fit is not None and on_robot(fit):
                    # off the robot, then into the forest again: a side pulled back bulges a rounded
                    # squircle's corners by the side it keeps, which can make an overlap the forest
                    # cannot hold (measured: a triangle of estimates, an update refused)
                    fit = cut_back(fit, on_robot)
                    fit = None if fit is None else into_forest(fit)
                    fit = None if fit is None or on_robot(fit) else fit
                if fit is None:
                    self.dropped += 1
                    continue
                self.cut += int(fit != sq.inflated(self.margin))
                self.reported[tr.id] = sq
                self.in_world[tr.id] = fit
                out.append((tr.id, fit))
        return out, {"scan": sc}


def default_perception(sc: Scenario, cfg: MissionConfig) -> Perception:
    """The lidar perception in ``cfg.mode``: :class:`LidarOracle` or :class:`LidarEstimate`."""
    return LidarEstimate(sc, cfg) if cfg.mode == "estimate" else LidarOracle(sc, cfg)
