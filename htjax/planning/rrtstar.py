"""Non-holonomic RRT* on the known world through OMPL: the sampling-based baseline of the paper's Table 1
(§5.2; Karaman & Frazzoli 2011; LaValle 2006; Park & Kuipers 2015).

:class:`RRTStarNavigator` satisfies the mission's ``Navigator`` protocol (:mod:`htjax.mission`):

* **State space**: OMPL's Reeds–Shepp space (the default) or Dubins space, with ``turning_radius`` [m] and
  the workspace's bounding box as bounds. OMPL's RRT* assumes a symmetric distance and interpolation (it
  warns otherwise: its rewiring compares costs in one direction only), which Reeds–Shepp has and Dubins
  has not. The unicycle can turn on the spot, so the waypoints' headings are the direction of travel along
  the curve (a reversing Reeds–Shepp segment is driven forwards) and the last one is the target's.
* **Validity**: a state is valid when its position lies inside the known world's (robot-deflated)
  workspace and outside every known (robot-inflated) obstacle, both shrunk/grown by a planning ``margin``:
  β_ws(q) < 0 and β_i(q) > 0 with the NumPy β of :func:`htjax.shapes.beta_np` (paper eq. [4]); obstacles
  whose bounding circle is farther than the margin are skipped. Motions are checked every ``resolution``
  metres. If the start (the robot, possibly within the margin of an obstacle) or the goal is invalid with
  the margin, the query is retried with margin 0 (the exact inflated geometry).
* **Planning** (:meth:`path`): one RRT* run (path-length objective) for ``time_budget`` seconds of wall
  clock from the robot's pose to the target pose; if the direct Dubins/Reeds–Shepp curve between them is
  already valid it is returned without sampling (the curve RRT* converges to). No exact solution: one
  retry with 4× the budget, then ``None`` (the mission marks the map edge infeasible). The solution is
  shortened by OMPL's path simplifier, densified to ~2 cm and cut into oriented waypoints (W, 3) every
  ``spacing`` metres (:func:`waypoints_from_states`); the last row is the target.
* **Re-planning** when the known map changes (:meth:`add_obstacles`): the current path is kept while its
  remainder (from the state nearest the robot) is still valid, else the next :meth:`path` re-plans.
* **Costs** (:meth:`cost`) of the navigation map: the length of the RRT* path between the two positions
  (states headed along the chord, so in free space it is the chord) plus ``w |Δθ|`` (the turning term of
  the paper's §4.1.1 cost), cached per position pair; a cached path that a new obstacle invalidates is
  re-planned at the next query.

Every OMPL call is wall-clock bounded, so the time a mission spends here is the baseline's planning time.
NumPy + OMPL only (never jax). OMPL is optional (``pip install "htjax[baselines]"``); without it the
constructor raises ValueError saying so.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from htjax.planning.trees import SAFETY_BUFFER
from htjax.shapes import Squircle, beta_np, max_ray_np

SPACES = ("reedsshepp", "dubins")
_SEEDED: list[int] = []  # the seed OMPL was given in this process, if any
INSTALL_HINT = ('method="rrtstar" needs OMPL\'s Python bindings: '
                'pip install "htjax[baselines]" (or pip install ompl)')


def import_ompl():
    """``(ompl.base, ompl.geometric, ompl.util)``, or ValueError with the install hint."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError as err:
        raise ValueError(f"{INSTALL_HINT} ({err})") from None
    return ob, og, ou


def _positive(name: str, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {name}={v!r}") from None
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"{name} must be a positive number, got {name}={v!r}")
    return f


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class RRTStarNavigator:
    """Non-holonomic RRT* paths and costs on the known world (see the module docstring).

    Args:
        space: ``"reedsshepp"`` (default) or ``"dubins"``.
        turning_radius: minimum turning radius of the planned curves [m].
        time_budget: RRT* wall-clock budget per path query [s].
        cost_budget: RRT* budget per navigation-map cost query [s].
        spacing: arc length between consecutive waypoints [m].
        margin: extra clearance the planner keeps from the inflated obstacles and the workspace [m]; default
            the harmonic trees' safety buffer (paper 0.15 m), so both plan in the same free space (measured
            in ``cluttered``: with 3 cm the tracked paths graze obstacles and stall on the way to d2).
        resolution: motion-checking step [m].
        simplify_s: wall-clock budget of OMPL's path simplifier [s].
        w: turning weight of the cost, as in the paper's initial cost ``‖Δq‖ + w|Δθ|``.
        seed: seed of OMPL's random number generator; OMPL takes one seed per process (the first navigator's
            counts, later ones are ignored), so a run is reproducible only in a fresh process. None: random.

    Attributes:
        log: one dict per OMPL query (kind, seconds, outcome), for benchmarks.
    """

    def __init__(self, space: str = "reedsshepp", turning_radius: float = 0.15, time_budget: float = 1.0,
                 cost_budget: float = 0.3, spacing: float = 0.3, margin: float = SAFETY_BUFFER,
                 resolution: float = 0.01, simplify_s: float = 0.2, w: float = 0.2, seed: int | None = None):
        if space not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got space={space!r}")
        self.space_name = space
        self.turning_radius = _positive("turning_radius", turning_radius)
        self.time_budget = _positive("time_budget", time_budget)
        self.cost_budget = _positive("cost_budget", cost_budget)
        self.spacing = _positive("spacing", spacing)
        self.resolution = _positive("resolution", resolution)
        self.simplify_s = _positive("simplify_s", simplify_s)
        if not (math.isfinite(float(margin)) and margin >= 0):
            raise ValueError(f"margin must be a number ≥ 0, got margin={margin!r}")
        self.margin = float(margin)
        if not (math.isfinite(float(w)) and w >= 0):
            raise ValueError(f"w must be a number ≥ 0, got w={w!r}")
        self.w = float(w)
        self._ob, self._og, ou = import_ompl()
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
        if seed is not None:
            if not isinstance(seed, int | np.integer) or seed < 0:
                raise ValueError(f"seed must be an integer ≥ 0 or None, got seed={seed!r}")
            if not _SEEDED:  # OMPL seeds its generators once per process (later calls only complain)
                ou.RNG.setSeed(int(seed) + 1)  # OMPL reads seed 0 as "random"
                _SEEDED.append(int(seed))
        self.log: list[dict] = []
        self._costs: dict = {}
        self._current: tuple | None = None  # (target, dense states (N, 3)) of the path being followed
        self._ws: Squircle | None = None
        self._obstacles: list[Squircle] = []

    # ------------------------------------------------------------------ the known world

    def reset(self, world) -> None:
        """Start from this known world (forgets every cached path and cost)."""
        self._set_world(world)
        self._costs.clear()
        self._current = None

    def add_obstacles(self, world, new: Sequence[Squircle]) -> None:
        """The known world gained ``new`` obstacles: drop the cached paths they invalidate."""
        self._set_world(world)
        # an infeasible pair stays infeasible: obstacles are only ever added
        self._costs = {k: v for k, v in self._costs.items() if v is None or self._states_valid(v[1], 0.0)}

    def _set_world(self, world) -> None:
        self._ws = world.workspace()
        self._obstacles = list(world.obstacles())
        self._bound_r = np.array([max_ray_np(o) for o in self._obstacles])
        self._bound_c = np.array([o.center for o in self._obstacles]).reshape(-1, 2)
        c, r = np.asarray(self._ws.center), max_ray_np(self._ws)
        self._box = (c - r, c + r)

    def is_valid(self, q: Sequence[float], margin: float | None = None) -> bool:
        """Whether position q (x, y) is at least ``margin`` (default: the planner's) inside free space."""
        return bool(self._valid_xy(np.asarray(q, np.float64)[None, :2],
                                   self.margin if margin is None else margin)[0])

    def _valid_xy(self, q: np.ndarray, margin: float) -> np.ndarray:
        """Validity of positions q (N, 2) against the known world grown by ``margin``."""
        ok = beta_np(q, self._ws.inflated(-margin) if margin else self._ws) < 0
        for i, o in enumerate(self._obstacles):
            near = np.hypot(*(q - self._bound_c[i]).T) <= self._bound_r[i] + margin + 1e-9
            if np.any(near & ok):
                oo = o.inflated(margin) if margin else o
                ok[near] &= beta_np(q[near], oo) > 0
        return ok

    def _states_valid(self, states: np.ndarray, margin: float) -> bool:
        return bool(np.all(self._valid_xy(np.asarray(states)[:, :2], margin)))

    # ------------------------------------------------------------------ OMPL

    def _setup(self, margin: float):
        ob, og = self._ob, self._og
        space = (ob.DubinsStateSpace(self.turning_radius) if self.space_name == "dubins"
                 else ob.ReedsSheppStateSpace(self.turning_radius))
        bounds = ob.RealVectorBounds(2)
        for k in range(2):
            bounds.setLow(k, float(self._box[0][k]))
            bounds.setHigh(k, float(self._box[1][k]))
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        ws = self._ws.inflated(-margin) if margin else self._ws
        obs = [(o.inflated(margin) if margin else o, float(c[0]), float(c[1]), float(r + margin))
               for o, c, r in zip(self._obstacles, self._bound_c, self._bound_r, strict=True)]
        point = np.zeros(2)

        def valid(s) -> bool:
            x, y = s.getX(), s.getY()
            point[0], point[1] = x, y
            if beta_np(point, ws) >= 0:
                return False
            for o, cx, cy, r in obs:
                if (x - cx) ** 2 + (y - cy) ** 2 <= r * r and beta_np(point, o) <= 0:
                    return False
            return True

        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(min(0.5, self.resolution / max(space.getMaximumExtent(), 1e-9)))
        return space, ss, si

    def _state(self, space, pose):
        s = space.allocState()
        s.setX(float(pose[0]))
        s.setY(float(pose[1]))
        s.setYaw(float(pose[2]))
        return s

    def _dense(self, space, path) -> np.ndarray:
        path.interpolate(max(2, int(math.ceil(path.length() / 0.02)) + 1))
        return np.array([(s.getX(), s.getY(), s.getYaw()) for s in path.getStates()])

    def _solve(self, start, goal, budget: float, kind: str) -> np.ndarray | None:
        """Dense states (N, 3) of a valid curve from ``start`` to ``goal``, or None."""
        t0 = time.perf_counter()
        margins = [self.margin, 0.0] if self.margin > 0 else [0.0]
        for margin in margins:
            if not (self.is_valid(start, margin) and self.is_valid(goal, margin)):
                continue
            space, ss, si = self._setup(margin)
            a, b = self._state(space, start), self._state(space, goal)
            ss.setStartAndGoalStates(a, b, 1e-3)
            ss.setup()
            if si.checkMotion(a, b):  # the direct curve is valid: what RRT* converges to
                path = self._og.PathGeometric(si)
                path.append(a)
                path.append(b)
                dense = self._dense(space, path)
                self.log.append(dict(kind=kind, seconds=time.perf_counter() - t0, outcome="direct"))
                return dense
            ss.setPlanner(self._og.RRTstar(si))
            for attempt in (budget, 4 * budget):
                ss.solve(attempt)
                if ss.haveExactSolutionPath():
                    ss.simplifySolution(self.simplify_s)
                    dense = self._dense(space, ss.getSolutionPath())
                    dense[-1] = goal
                    self.log.append(dict(kind=kind, seconds=time.perf_counter() - t0, outcome="rrtstar"))
                    return dense
            break  # valid endpoints but no path in the budget: a smaller margin would not be fairer
        self.log.append(dict(kind=kind, seconds=time.perf_counter() - t0, outcome="failed"))
        return None

    # ------------------------------------------------------------------ Navigator protocol

    def path(self, pose: Sequence[float], target: Sequence[float]) -> np.ndarray | None:
        """Oriented waypoints (W, 3) from ``pose`` to ``target`` (the last row), or None if RRT* found
        none."""
        if self._ws is None:
            raise ValueError("RRTStarNavigator.path called before reset(world)")
        pose = tuple(float(x) for x in pose)
        target = tuple(float(x) for x in target)
        dense = None
        if self._current is not None and np.allclose(self._current[0], target):
            states = self._current[1]
            k = int(np.argmin(np.hypot(*(states[:, :2] - pose[:2]).T)))
            rest = states[k:]
            if len(rest) >= 2 and self._states_valid(rest, 0.0):
                dense = rest
                self.log.append(dict(kind="path", seconds=0.0, outcome="kept"))
        if dense is None:
            dense = self._solve(pose, target, self.time_budget, "path")
        if dense is None:
            self._current = None
            return None
        self._current = (target, dense)
        return waypoints_from_states(dense, self.spacing)

    def cost(self, a: Sequence[float], b: Sequence[float]) -> float | None:
        """RRT* path length between the positions of a and b (chord headings) + w |θ_b − θ_a|; None if
        none."""
        if self._ws is None:
            raise ValueError("RRTStarNavigator.cost called before reset(world)")
        pa, pb = ((round(float(a[0]), 6), round(float(a[1]), 6)),
                  (round(float(b[0]), 6), round(float(b[1]), 6)))
        turn = self.w * abs(_wrap(float(b[2]) - float(a[2])))
        if pa == pb:
            return turn
        key = (pa, pb) if pa <= pb else (pb, pa)
        if key not in self._costs:
            (x0, y0), (x1, y1) = key
            h = math.atan2(y1 - y0, x1 - x0)
            dense = self._solve((x0, y0, h), (x1, y1, h), self.cost_budget, "cost")
            self._costs[key] = None if dense is None else (_length(dense), dense)
        entry = self._costs[key]
        return None if entry is None else entry[0] + turn


def _length(states: np.ndarray) -> float:
    d = np.diff(np.asarray(states)[:, :2], axis=0)
    return float(np.sum(np.hypot(d[:, 0], d[:, 1])))


def waypoints_from_states(states: np.ndarray, spacing: float) -> np.ndarray:
    """Oriented waypoints (W, 3) every ``spacing`` metres of arc length along dense states (N, 3): the first
    state (the start) left out, the last one (the target pose) always the last row, the others headed in
    the direction of travel there (forwards along a reversing segment: the unicycle turns on the spot)."""
    states = np.asarray(states, np.float64)
    d = np.diff(states[:, :2], axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])
    if s[-1] <= spacing:
        return states[-1:].copy()
    marks = np.arange(spacing, s[-1] - 0.5 * spacing, spacing)
    idx = np.minimum(np.searchsorted(s, marks), len(states) - 2)
    heading = np.arctan2(d[idx, 1], d[idx, 0])
    mid = np.column_stack([states[idx, :2], heading])
    return np.concatenate([mid, states[-1:]], axis=0)
