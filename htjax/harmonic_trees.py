"""Harmonic trees on the JAX engine: oriented vertices, measured edge costs, execution along a tree path
(SPEC §8, paper eqs. (7), (8), (25), (26), §4.1.1, §4.1.4, §4.2.3, Remark 3).

The graph side (visibility graph, oriented search graph, A*, region-pair trees, revision) is
:mod:`htjax.planning.trees` (NumPy + networkx + shapely). This module feeds it plain NumPy arrays:

* **θ_Υ at the vertices**: the heading of the oriented field (SPEC §6) of each goal pose v_{n+1} at each
  start q_n that an arc's cost (26) needs — one batched, jitted evaluation over (point, goal pose) pairs
  (:func:`oriented_headings`), in fixed-size chunks so one compiled kernel serves any graph.
* **Measured edge costs**: every requested edge is driven at once, one robot per edge from pose v_n to
  pose v_{n+1}, by :func:`rollout_waypoints`: the rollout engine's controller step
  (:func:`htjax.rollouts._step`, eqs. (24)–(25) with the step guard) vmapped over robots *and* their own
  waypoint lists (``htjax.rollout`` shares one list across the batch). The measured cost γ* of an edge is
  the distance actually travelled until the robot is within ε (the waypoint switching radius of (25))
  of q_{n+1}, plus ε: the metres the controller needs for that edge, in the units of d in (26).
  Then w is refitted by least squares (SPEC §8) and every tree is re-costed; R² says how well (26)
  predicts the measurements.
* **Execution along a tree path**: the controller switching waypoint to waypoint by (25)
  (:func:`execute_paths`); waypoint lists of different lengths are padded by repeating their last pose
  and the copies are skipped (the blend of (25) between equal waypoints is exact), so tree runs, direct
  runs and edge measurements share one compiled kernel per world capacity.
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

import htjax._config  # noqa: F401
from htjax.controller import make_robot
from htjax.numerics import safe_atan2
from htjax.oriented import DEFAULT_ETA_S, check_eta_s, check_world, oriented_point
from htjax.planning import trees as T
from htjax.planning.edge_cost import DEFAULT_WEIGHTS, check_weights, edge_cost, fit_weights_lstsq, r_squared
from htjax.planning.product import START
from htjax.rollouts import (  # noqa: F401  (pad_waypoints, padded_boundaries: re-exported, lived here)
    RolloutResult,
    pad_waypoints,
    padded_boundaries,
    rollout_waypoints,
)
from htjax.shapes import as_squircle
from htjax.world import World

HEADING_CHUNK = 2048  # θ_Υ evaluations per compiled call

# ------------------------------------------------------------------------------------------ θ_Υ


@eqx.filter_jit
def _heading_batch(world, qs, goals, eta_s):
    def one(q, g):
        ups = oriented_point(world, g, q, eta_s)
        return safe_atan2(ups[1], ups[0])

    return jax.vmap(one)(qs, goals)


def oriented_headings(
    world: World,
    points: npt.ArrayLike,
    goals: npt.ArrayLike,
    eta_s: float = DEFAULT_ETA_S,
    progress: bool = False,
) -> np.ndarray:
    """θ_Υ = atan2(Υ₂, Υ₁) of the oriented field of goal pose ``goals[i]`` at ``points[i]`` (SPEC §6).

    Args:
        world: the world.
        points: (N, 2) points [m].
        goals: (N, 3) goal poses (x, y, θ) [m, m, rad].
        eta_s: η_s of the switch s_d.
        progress: show a tqdm bar over the chunks.

    Returns:
        (N,) headings [rad]; 0 where Υ = 0 (at the goal itself, off free space).
    """
    check_world(world)
    eta = jnp.asarray(check_eta_s(eta_s), jnp.float64)
    p = np.asarray(points, np.float64).reshape(-1, 2)
    g = np.asarray(goals, np.float64).reshape(-1, 3)
    if len(p) != len(g):
        raise ValueError(f"points and goals need one row each per query, got {len(p)} and {len(g)}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(g))):
        raise ValueError("points and goals must be finite")
    n = len(p)
    if n == 0:
        return np.zeros(0)
    m = min(HEADING_CHUNK, max(64, 1 << (n - 1).bit_length()))
    total = -(-n // m) * m
    pp = np.concatenate([p, np.broadcast_to(g[:1, :2], (total - n, 2))])  # padding: a free point
    gg = np.concatenate([g, np.broadcast_to(g[:1], (total - n, 3))])
    ks = range(0, total, m)
    if progress:
        from tqdm import tqdm

        ks = tqdm(ks, desc="theta_ups", unit="chunk", file=sys.stderr)
    out = [
        np.asarray(_heading_batch(world, jnp.asarray(pp[k : k + m]), jnp.asarray(gg[k : k + m]), eta))
        for k in ks
    ]
    return np.concatenate(out)[:n]


# ------------------------------------------------------------------------------------------ the trees


@dataclasses.dataclass
class HarmonicTrees:
    """The harmonic trees of a world and its regions (the planning graph plus the JAX world it is costed in).

    Attributes:
        world: the world the oriented field is evaluated in.
        free_space: the buffered free space (:class:`htjax.planning.trees.FreeSpace`).
        graph: the visibility graph.
        oriented: the oriented search graph, costed by eq. (26).
        trees: the region-pair trees (one Dijkstra tree per departure node).
        region_thetas: region name → its default heading [rad].
        eta_s: η_s of the oriented field.
        timings: seconds spent per stage.
    """

    world: World
    free_space: T.FreeSpace
    graph: T.VisibilityGraph
    oriented: T.OrientedGraph
    trees: T.RegionTrees
    region_thetas: dict
    eta_s: float
    timings: dict

    def path(
        self, a: str, b: str, theta_a: float | None = None, theta_b: float | None = None
    ) -> "T.TreePath | None":
        """The A* tree path from region a to region b (headings default to the regions' own), or None."""
        unknown = [r for r in (a, b) if r not in self.region_thetas]
        if unknown:
            raise ValueError(f"no region {unknown[0]!r}: the trees' regions are {sorted(self.region_thetas)}")
        ta = self.region_thetas[a] if theta_a is None else theta_a
        tb = self.region_thetas[b] if theta_b is None else theta_b
        return T.region_path(self.oriented, a, b, ta, tb)

    def recost(self, w: npt.ArrayLike) -> "HarmonicTrees":
        """Re-cost every arc with w (2,) ≥ 0 and forget the cached trees."""
        self.oriented.recost(w)
        self.trees.invalidate()
        return self

    def edge_cost_function(self):
        """The navigation map's ``EdgeCost`` (:meth:`htjax.planning.trees.RegionTrees.edge_cost_function`)."""
        return self.trees.edge_cost_function()


def _regions(regions) -> tuple[dict, dict]:
    centres, thetas = {}, {}
    for name, r in regions.items():
        c = np.asarray(getattr(r, "center", r), np.float64).reshape(-1)
        centres[name] = c[:2]
        thetas[name] = float(getattr(r, "theta", c[2] if len(c) > 2 else 0.0))
    return centres, thetas


def build_harmonic_trees(
    world: World,
    regions,
    buffer: float = T.SAFETY_BUFFER,
    n_orientations: int = 8,
    w: npt.ArrayLike = DEFAULT_WEIGHTS,
    generator: T.Generator = T.corner_vertices,
    max_length: float = math.inf,
    eta_s: float = DEFAULT_ETA_S,
    progress: bool = False,
    start: npt.ArrayLike | None = None,
) -> HarmonicTrees:
    """Visibility graph, oriented vertices, θ_Υ and costs (26) for the regions of a world.

    Args:
        world: the world (its inflated obstacles and deflated workspace are the geometry).
        regions: name → region (``.center``, ``.theta``) or (x, y[, θ]).
        buffer: safety buffer [m] (paper 0.15).
        n_orientations: the navigation map's orientation count (Θ = {2πk/n}).
        w: initial weights (paper (0.1, 0.1)).
        generator: vertex generator (:func:`htjax.planning.trees.corner_vertices` or ``sampled_vertices``).
        max_length: longest visibility edge [m].
        eta_s: η_s of the oriented field.
        progress: tqdm bar over the θ_Υ chunks.
        start: the robot's start pose (x, y, θ): added as the pseudo-region ``"_start"``
            (:data:`htjax.planning.product.START`), so that the navigation map's start node gets tree costs
            too (its heading is snapped to Θ like every departure).

    Raises:
        ValueError: a region centre outside free space, w < 0, bad buffer.
    """
    check_world(world)
    w = check_weights(w)
    centres, thetas = _regions(regions)
    if start is not None:
        st = np.asarray(start, np.float64).reshape(-1)
        if st.shape != (3,) or not np.all(np.isfinite(st)):
            raise ValueError(f"start must be a finite pose (x, y, theta), got start={start!r}")
        centres[START], thetas[START] = st[:2], float(st[2])
    for name, c in centres.items():
        if not bool(world.is_free_np(c)):
            raise ValueError(f"region {name!r} centre {tuple(c.tolist())} is not in free space")
    t0 = time.perf_counter()
    fs = T.free_space_of_squircles(world.workspace(), world.obstacles(), buffer)
    vg = T.build_visibility_graph(fs, centres, generator, max_length)
    og = T.OrientedGraph(vg, T.nav_thetas(n_orientations))
    t1 = time.perf_counter()
    pts, goals = og.requests()
    heads = oriented_headings(world, pts, goals, eta_s, progress)
    t2 = time.perf_counter()
    og.set_headings(heads, w)
    t3 = time.perf_counter()
    timings = dict(graph_s=t1 - t0, theta_ups_s=t2 - t1, cost_s=t3 - t2, n_theta_ups=len(pts))
    return HarmonicTrees(world, fs, vg, og, T.RegionTrees(og), thetas, float(eta_s), timings)


@dataclasses.dataclass
class RevisionReport:
    """What :func:`revise_trees` did: the revised trees, the graph revision, newly infeasible region pairs."""

    trees: HarmonicTrees
    revision: T.Revision
    newly_infeasible: list
    infeasible: list


def revise_trees(ht: HarmonicTrees, obstacle, generator: T.Generator = T.corner_vertices) -> RevisionReport:
    """Local revision after an obstacle (a raw :class:`htjax.Squircle`) is added (paper §4.2.3).

    The world gains the obstacle (its potential changes everywhere, so θ_Υ is re-evaluated for every arc);
    the visibility graph is trimmed and regenerated around the obstacle (:func:`htjax.planning.trees.revise`),
    re-costed with the current w and re-searched.
    """
    before = set(ht.trees.infeasible_regions())
    world = ht.world.add_obstacle(obstacle)
    inflated = as_squircle(obstacle).grown(float(world.robot_radius))
    rev = T.revise(ht.graph, inflated.boundary(256), generator)
    og = T.OrientedGraph(rev.graph, ht.oriented.thetas)
    pts, goals = og.requests()
    t0 = time.perf_counter()
    og.set_headings(oriented_headings(world, pts, goals, ht.eta_s), ht.oriented.w)
    new = HarmonicTrees(
        world,
        rev.graph.free_space,
        rev.graph,
        og,
        T.RegionTrees(og),
        ht.region_thetas,
        ht.eta_s,
        dict(theta_ups_s=time.perf_counter() - t0, n_theta_ups=len(pts)),
    )
    after = new.trees.infeasible_regions()
    return RevisionReport(new, rev, sorted(set(after) - before), after)


# ------------------------------------------------------------------------------------------ rollouts


def execute_paths(
    world: World, paths, initial_poses: npt.ArrayLike, steps: int = 600, dt: float = 0.1, **kw
) -> RolloutResult:
    """Execution along harmonic-tree paths (paper §4.1.4): robot i starts at ``initial_poses[i]`` and follows
    the oriented waypoints ``paths[i]`` (a :class:`htjax.planning.trees.TreePath` or (W, 3) poses), switching
    from waypoint to waypoint by eq. (25). A TreePath's first pose (the start vertex) is skipped.
    A single (W, 3) path or TreePath is used for every start."""
    poses0 = np.asarray(initial_poses, np.float64).reshape(-1, 3)
    if isinstance(paths, T.TreePath) or (isinstance(paths, np.ndarray) and paths.ndim == 2):
        paths = [paths] * len(poses0)
    wl = [p.poses[1:] if isinstance(p, T.TreePath) else np.asarray(p, np.float64) for p in paths]
    return rollout_waypoints(world, wl, poses0, steps, dt, **kw)


# ------------------------------------------------------------------------------------------ edge costs


@dataclasses.dataclass
class EdgeMeasurement:
    """Measured edges: starts (H, 3), ends (H, 3), features Q (H, 2), d (H,), measured γ* (H,) (NaN where
    the robot did not reach the ε-vicinity), the rollout."""

    starts: np.ndarray
    ends: np.ndarray
    Q: np.ndarray
    d: np.ndarray
    gamma: np.ndarray
    result: RolloutResult

    @property
    def ok(self) -> np.ndarray:
        """(H,) edges with a measurement."""
        return np.isfinite(self.gamma)


def tree_arcs(ht: HarmonicTrees, paths) -> list:
    """The distinct arcs (node pairs) of some tree paths."""
    arcs = []
    for p in paths:
        if p is not None:
            arcs.extend(zip(p.nodes[:-1], p.nodes[1:], strict=True))
    return list(dict.fromkeys(arcs))


def measure_edges(ht: HarmonicTrees, arcs, steps: int = 400, dt: float = 0.1, robot=None) -> EdgeMeasurement:
    """Drive every arc at once (one robot per arc, from pose v_n to pose v_{n+1}) and measure γ*.

    γ* = distance travelled until within ε of q_{n+1} (ε of eq. (25)), plus ε (module docstring).
    """
    robot = make_robot() if robot is None else robot
    og = ht.oriented
    starts = np.array([og.pose(a) for a, _ in arcs]).reshape(-1, 3)
    ends = np.array([og.pose(b) for _, b in arcs]).reshape(-1, 3)
    feats = [og.arc_features(a, b) for a, b in arcs]
    Q = np.array([f[0] for f in feats]).reshape(-1, 2)
    d = np.array([f[1] for f in feats])
    eps = float(robot.eps)
    res = rollout_waypoints(
        ht.world,
        list(ends[:, None, :]),
        starts,
        steps,
        dt,
        robot,
        pos_tol=eps,
        heading_tol=math.pi,
        record=True,
    )  # record: the same kernel as execute_paths
    m = res.metrics
    gamma = np.where(m["reached"], m["path_length"] + eps, np.nan)
    return EdgeMeasurement(starts, ends, Q, d, gamma, res)


@dataclasses.dataclass
class CostFit:
    """Result of :func:`learn_weights`: raw least-squares w, the w used (clipped to ≥ 0), R² before/after."""

    w_lstsq: np.ndarray
    w: np.ndarray
    r2_initial: float
    r2_fitted: float
    n_edges: int
    n_measured: int


def learn_weights(ht: HarmonicTrees, measurement: EdgeMeasurement) -> CostFit:
    """Fit w by least squares (SPEC §8) on the measured edges, re-cost every tree with it (projected onto
    w ≥ 0, which keeps A* admissible), and report R² of eq. (26) with the old and the new w."""
    ok = measurement.ok
    Q, d, g = measurement.Q[ok], measurement.d[ok], measurement.gamma[ok]
    w_raw = fit_weights_lstsq(Q, d, g)
    w_old = ht.oriented.w
    w_new = np.maximum(w_raw, 0.0)
    r2_old = r_squared(edge_cost(Q, d, w_old), g)
    r2_new = r_squared(edge_cost(Q, d, w_new), g)
    ht.recost(w_new)
    return CostFit(w_raw, w_new, r2_old, r2_new, len(ok), int(ok.sum()))


# ------------------------------------------------------------------------------------------ the claim


def start_poses(
    center, theta: float, n: int, radius: float = 0.1, heading_spread: float = 0.3, seed: int = 0
) -> np.ndarray:
    """n start poses in a disk of ``radius`` around ``center`` with headings θ ± ``heading_spread``."""
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(-np.pi, np.pi, n)
    c = np.asarray(center, np.float64)[:2]
    th = theta + rng.uniform(-heading_spread, heading_spread, n)
    return np.column_stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a), np.angle(np.exp(1j * th))])


def compare_with_direct(
    ht: HarmonicTrees, a: str, b: str, starts: npt.ArrayLike, steps: int = 600, dt: float = 0.1, robot=None
) -> dict:
    """Remark 3, measured: from the same starts, follow the tree path a → b, or one potential straight to b.

    One batch (both modes share a compiled kernel). Returns a dict with the path, its cost, the results of
    both modes and the means of path length and oscillation over the starts (keys ``length_with_tree``,
    ``length_direct``, ``oscillation_with_tree``, ``oscillation_direct``, ``reached_with_tree``,
    ``reached_direct``).
    """
    path = ht.path(a, b)
    if path is None:
        raise ValueError(f"no tree path from {a!r} to {b!r}: the pair is infeasible")
    starts = np.asarray(starts, np.float64).reshape(-1, 3)
    n = len(starts)
    goal = path.poses[-1:]
    res = execute_paths(
        ht.world, [path.poses[1:]] * n + [goal] * n, np.concatenate([starts, starts]), steps, dt, robot=robot
    )
    m = res.metrics
    tree, direct = slice(0, n), slice(n, 2 * n)
    out = dict(path=path, result=res, n=n)
    for key, sl in (("with_tree", tree), ("direct", direct)):
        out[f"length_{key}"] = float(np.mean(m["path_length"][sl]))
        out[f"oscillation_{key}"] = float(np.mean(m["oscillation"][sl]))
        out[f"reached_{key}"] = int(np.sum(m["reached"][sl]))
        out[f"collided_{key}"] = int(np.sum(m["collided"][sl]))
        out[f"min_clearance_{key}"] = float(np.min(m["min_clearance"][sl]))
    return out
