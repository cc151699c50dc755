"""Oriented harmonic trees: visibility graph, oriented vertices, A*, region-pair trees, local revision
(SPEC §8, paper eqs. (7), (8), (26), §4.1.1, §4.2.3).

**Free space with a safety buffer.** The keep-out set is every (robot-inflated) obstacle grown by the
safety buffer b (paper 0.15 m) plus everything within b of the (robot-deflated) workspace boundary; walls
attached to the boundary are obstacles like any other. The geometry comes in as plain polygons (NumPy
(P, 2) arrays: fine samples of the squircle boundaries) and is handled with **shapely** (GEOS): buffer,
union, difference, simplification and vectorised segment-in-polygon tests are exact polygon operations
there, robust to the degenerate cases (touching walls, disconnected free space) that hand code gets wrong,
and ~10× faster than a per-segment Python loop. Three nested distances are used:

* ``buffer`` b: the guarantee. Every edge stays ≥ b from the keep-out geometry, but the one edge out of
  a region centre that lies inside the buffer itself (:func:`escape_regions`: the robot's start next to a
  wall).
* ``buffer + margin`` (margin 5 mm): what edges are checked against. It covers the polygons' chord error
  (256-point squircle polygons and shapely's rounded buffers are inscribed in the true shapes, sagitta
  < 1 mm).
* ``buffer + offset`` (offset 5 cm): where candidate vertices sit, on the simplified boundary of the
  free space at that distance. The simplification tolerance (3 cm) is below offset − margin, so the chord
  between two neighbouring corners of one obstacle is still admissible.

**Vertices** (pluggable: any ``generator(free_space) -> (V, 2)``): :func:`corner_vertices`, the reflex
corners of the simplified free-space boundary (a few per obstacle: the vertices of a visibility graph,
Huang & Chung 2004), or :func:`sampled_vertices` (uniform samples, PRM-like). Edges join mutually visible
vertices through the checked free space.

**Oriented vertices** (eq. (7): V ⊂ W × (−π, π], oriented along their outgoing edge): the nodes of the
search graph are ``("via", u, w)`` (at corner u, heading to vertex w), ``("dep", a, k)`` (leaving region a
with heading θ_k) and ``("arr", b, k)`` (arriving at region b with heading θ_k); region vertices are never
passed through. An arc from pose v_n to pose v_{n+1} costs γ = d + wᵀQ (eq. (26),
:mod:`htjax.planning.edge_cost`), where Q needs θ_Υ(q_n), the oriented field of goal pose v_{n+1} at q_n.
Those headings come from the JAX layer (:mod:`htjax.harmonic_trees`) as a plain array answering
:meth:`OrientedGraph.requests`; :func:`straight_headings` is the field-free stand-in (−∇φ pointing at the
goal), used where no potential is at hand.

**Search.** A* (networkx, :func:`astar_path`) with the heuristic h(v) = ‖q_v − q_G‖. It is admissible: every
arc costs γ = d + wᵀQ ≥ d = ‖q_n − q_{n+1}‖ because w ≥ 0 and Q ≥ 0, so by the triangle inequality the cost of
any path from v to the goal is ≥ ‖q_v − q_G‖; A* therefore returns the Dijkstra-optimal cost (tested). The
trees of the navigation map are the shortest-path trees of one Dijkstra per departure node, all of them in one
call of SciPy's compiled multi-source Dijkstra (``scipy.sparse.csgraph``) on the sparse arc matrix: the
online mission re-solves them after every discovery, and networkx's pure-Python Dijkstra (~15 ms per tree,
56 trees in ``office``) plus building a ~10⁵-arc DiGraph made that seconds. :func:`region_path` uses the same
compiled Dijkstra; the networkx graph (:attr:`OrientedGraph.graph`) is built on demand for A* and inspection.

NumPy + SciPy + networkx + shapely only (never jax).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import nearest_points, unary_union

from htjax.planning.edge_cost import DEFAULT_WEIGHTS, check_weights, edge_cost, edge_features, wrap

#: The paper's safety buffer [m] (§5.1).
SAFETY_BUFFER = 0.15
CHECK_MARGIN = 0.005
VERTEX_OFFSET = 0.05
SIMPLIFY_TOLERANCE = 0.03

# --------------------------------------------------------------------------------------------- free space


@dataclass
class FreeSpace:
    """The free space with its safety buffer (see the module docstring).

    Attributes:
        workspace: (P, 2) polygon of the (deflated) workspace.
        obstacles: (P_i, 2) polygons of the (inflated) obstacles.
        buffer: b [m].
        check: shapely geometry edges must lie in (buffer + margin), prepared.
        corners: shapely geometry whose boundary carries the candidate vertices (buffer + offset).
    """

    workspace: np.ndarray
    obstacles: list[np.ndarray]
    buffer: float
    margin: float
    offset: float
    check: object
    corners: object
    core_centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    core_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _polygon(name: str, pts) -> Polygon:
    arr = np.asarray(pts, np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 3 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite polygon of shape (P >= 3, 2), got shape {arr.shape}")
    poly = shapely.make_valid(Polygon(arr))
    return poly


def _cores(obstacles: Sequence[Polygon]) -> tuple[np.ndarray, np.ndarray]:
    """A disc inside each obstacle polygon: centred at its vertices' mean when that lies inside, radius
    0.99 × the distance from there to the boundary (so the disc is in the polygon, and off the checked free
    space)."""
    cs, rs = [], []
    for o in obstacles:
        c = np.asarray(o.exterior.coords if isinstance(o, Polygon) else o.centroid.coords,
                       np.float64).mean(axis=0)
        pt = shapely.Point(*c)
        if o.contains(pt):
            cs.append(c)
            rs.append(0.99 * o.boundary.distance(pt))
    return np.asarray(cs, np.float64).reshape(-1, 2), np.asarray(rs, np.float64)


def _free(ws: Polygon, obstacles: Sequence[Polygon], dist: float):
    inner = ws.buffer(-dist)
    if not obstacles:
        return inner
    return inner.difference(unary_union([o.buffer(dist) for o in obstacles]))


def make_free_space(
    workspace: npt.ArrayLike,
    obstacles: Sequence[npt.ArrayLike],
    buffer: float = SAFETY_BUFFER,
    margin: float = CHECK_MARGIN,
    offset: float = VERTEX_OFFSET,
) -> FreeSpace:
    """The buffered free space of a workspace polygon (P, 2) and obstacle polygons [(P_i, 2)].

    Raises:
        ValueError: a malformed polygon, buffer < 0, or not 0 < margin < offset.
    """
    if not (math.isfinite(buffer) and buffer >= 0):
        raise ValueError(f"buffer must be finite and >= 0, got buffer={buffer!r}")
    if not (0 < margin < offset):
        raise ValueError(f"need 0 < margin < offset, got margin={margin!r}, offset={offset!r}")
    ws = _polygon("workspace", workspace)
    obs = [_polygon(f"obstacles[{i}]", o) for i, o in enumerate(obstacles)]
    check = _free(ws, obs, buffer + margin)
    shapely.prepare(check)
    corners = _free(ws, obs, buffer + offset)
    return FreeSpace(
        np.asarray(workspace, np.float64),
        [np.asarray(o, np.float64) for o in obstacles],
        float(buffer),
        float(margin),
        float(offset),
        check,
        corners,
        *_cores(obs),
    )


def free_space_of_squircles(
    workspace, obstacles: Sequence, buffer: float = SAFETY_BUFFER, n: int = 256, **kw
) -> FreeSpace:
    """:func:`make_free_space` of shapes with a ``boundary(n) -> (n, 2)`` method (e.g. the
    :class:`htjax.shapes.Squircle` values of ``World.workspace()`` and ``World.obstacles()``: the deflated
    workspace and the inflated obstacles)."""
    return make_free_space(workspace.boundary(n), [o.boundary(n) for o in obstacles], buffer, **kw)


def with_obstacle(fs: FreeSpace, obstacle: npt.ArrayLike) -> FreeSpace:
    """The same free space with one more obstacle polygon (P, 2)."""
    return make_free_space(fs.workspace, [*fs.obstacles, obstacle], fs.buffer, fs.margin, fs.offset)


def points_free(fs: FreeSpace, pts: npt.ArrayLike) -> np.ndarray:
    """(N,) True where a point of (N, 2) lies in the checked free space."""
    p = np.asarray(pts, np.float64).reshape(-1, 2)
    return np.asarray(shapely.contains_xy(fs.check, p[:, 0], p[:, 1]), bool)


def segments_free(fs: FreeSpace, a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """(N,) True where the segment a_i → b_i, (N, 2) each, lies in the checked free space (vectorised)."""
    a = np.asarray(a, np.float64).reshape(-1, 2)
    b = np.asarray(b, np.float64).reshape(-1, 2)
    if len(a) == 0:
        return np.zeros(0, bool)
    # A segment that enters a disc inside an obstacle is not free: rejected without shapely (same answers,
    # tested; about half of the visibility candidates in a cluttered mission, whose covers calls took 0.26 s)
    out = ~_enters_a_core(fs, a, b)
    if out.any():
        lines = shapely.linestrings(np.stack([a[out], b[out]], axis=1))
        out[out] = np.asarray(shapely.covers(fs.check, lines), bool)
    return out


def _enters_a_core(fs: FreeSpace, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) True where the segment a_i → b_i comes closer to a core centre than its radius."""
    c, r = fs.core_centers, fs.core_radii
    if len(c) == 0:
        return np.zeros(len(a), bool)
    d = b - a
    length2 = np.maximum(np.sum(d * d, axis=1), 1e-300)[:, None]
    ax, ay = c[None, :, 0] - a[:, None, 0], c[None, :, 1] - a[:, None, 1]
    t = np.clip((ax * d[:, None, 0] + ay * d[:, None, 1]) / length2, 0.0, 1.0)
    ex, ey = ax - t * d[:, None, 0], ay - t * d[:, None, 1]
    return np.any(ex * ex + ey * ey < r[None, :] ** 2, axis=1)


# --------------------------------------------------------------------------------------- vertex generators


def _polygons(geom) -> list[Polygon]:
    if isinstance(geom, Polygon):
        return [] if geom.is_empty else [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]


def _reflex_vertices(ring_coords: np.ndarray, min_turn: float) -> np.ndarray:
    """Vertices of a closed ring (free space on the left) where it turns right by > min_turn [rad]."""
    p = ring_coords[:-1]
    if len(p) < 3:
        return np.zeros((0, 2))
    prev = p - np.roll(p, 1, axis=0)
    nxt = np.roll(p, -1, axis=0) - p
    cross = prev[:, 0] * nxt[:, 1] - prev[:, 1] * nxt[:, 0]
    dot = np.sum(prev * nxt, axis=1)
    turn = np.arctan2(cross, dot)  # > 0: left turn (convex corner of free space); < 0: reflex
    return p[turn < -min_turn]


def corner_vertices(
    fs: FreeSpace, tolerance: float = SIMPLIFY_TOLERANCE, min_turn: float = 0.05, region: object | None = None
) -> np.ndarray:
    """Visibility-graph vertices: the reflex corners of the free space at distance buffer + offset, after
    Douglas–Peucker simplification (a few per obstacle), (V, 2).

    Args:
        fs: the free space.
        tolerance: simplification tolerance [m] (must be < offset − margin, see the module docstring).
        min_turn: corners turning by less than this [rad] are dropped.
        region: optional shapely geometry: keep only corners within it (local regeneration).
    """
    if not 0 < tolerance < fs.offset - fs.margin:
        raise ValueError(
            f"tolerance must lie in (0, offset - margin) = (0, {fs.offset - fs.margin:g}), "
            f"got tolerance={tolerance!r}"
        )
    out = []
    for poly in _polygons(fs.corners.simplify(tolerance, preserve_topology=True)):
        poly = orient(poly, 1.0)  # exterior CCW, holes CW: free space on the left of every ring
        for ring in [poly.exterior, *poly.interiors]:
            out.append(_reflex_vertices(np.asarray(ring.coords), min_turn))
    pts = np.concatenate(out) if out else np.zeros((0, 2))
    pts = pts[points_free(fs, pts)]
    if region is not None and len(pts):
        pts = pts[np.asarray(shapely.contains_xy(region, pts[:, 0], pts[:, 1]), bool)]
    return pts


def sampled_vertices(fs: FreeSpace, n: int = 150, seed: int = 0, region: object | None = None) -> np.ndarray:
    """The sampling alternative: n uniform random points of the checked free space (or of its part inside
    ``region``), (n, 2). Deterministic for a seed."""
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got n={n!r}")
    area = fs.check if region is None else fs.check.intersection(region)
    if area.is_empty:
        return np.zeros((0, 2))
    lo, hi = np.asarray(area.bounds[:2]), np.asarray(area.bounds[2:])
    rng = np.random.default_rng(seed)
    pts = np.zeros((0, 2))
    for _ in range(200):
        cand = rng.uniform(lo, hi, (4 * n, 2))
        pts = np.concatenate([pts, cand[np.asarray(shapely.contains_xy(area, cand[:, 0], cand[:, 1]), bool)]])
        if len(pts) >= n:
            break
    return pts[:n]


Generator = Callable[[FreeSpace], np.ndarray]

# --------------------------------------------------------------------------------------- visibility graph


@dataclass
class VisibilityGraph:
    """Vertices and visibility edges: the first ``len(regions)`` vertices are the regions' centres.

    Attributes:
        points: (V, 2) vertex positions [m].
        regions: region names, in vertex order.
        adjacency: (V, V) bool, symmetric: mutually visible through the checked free space (max_length).
        free_space: the geometry it was built on.
    """

    points: np.ndarray
    regions: list[str]
    adjacency: np.ndarray
    free_space: FreeSpace
    max_length: float = math.inf

    @property
    def n_regions(self) -> int:
        """Number of region vertices."""
        return len(self.regions)

    @property
    def edges(self) -> np.ndarray:
        """(E, 2) undirected edges i < j."""
        i, j = np.nonzero(np.triu(self.adjacency, 1))
        return np.stack([i, j], axis=1)

    def region_index(self, name: str) -> int:
        """Vertex index of a region. Raises KeyError for an unknown one."""
        if name not in self.regions:
            raise KeyError(f"no region {name!r} in the tree graph (regions: {self.regions})")
        return self.regions.index(name)


def _visibility(fs: FreeSpace, pts: np.ndarray, pairs: np.ndarray, max_length: float) -> np.ndarray:
    a, b = pts[pairs[:, 0]], pts[pairs[:, 1]]
    ok = np.linalg.norm(b - a, axis=1) <= max_length
    ok[ok] = segments_free(fs, a[ok], b[ok])
    return ok


def _add_vertices(fs: FreeSpace, pts: np.ndarray, adj: np.ndarray, fresh: np.ndarray, max_length: float):
    """Append vertices ``fresh`` (F, 2) to (pts, adj), connected to every vertex they see."""
    n_old, n = len(pts), len(pts) + len(fresh)
    all_pts = np.concatenate([pts, fresh])
    big = np.zeros((n, n), bool)
    big[:n_old, :n_old] = adj
    if len(fresh):
        ii, jj = np.meshgrid(np.arange(n_old, n), np.arange(n), indexing="ij")
        pairs = np.stack([ii.ravel(), jj.ravel()], axis=1)
        pairs = pairs[(pairs[:, 1] < n_old) | (pairs[:, 1] > pairs[:, 0])]
        ok = _visibility(fs, all_pts, pairs, max_length)
        big[pairs[ok, 0], pairs[ok, 1]] = True
        big |= big.T
    return all_pts, big


def _passage_point(fs: FreeSpace, a: np.ndarray, b: np.ndarray, reach: float) -> np.ndarray | None:
    """A vertex inside the passage between a and b: the middle of the piece of checked free space that the
    perpendicular bisector of ab crosses nearest to ab's midpoint (None if it crosses none)."""
    mid, d = 0.5 * (a + b), b - a
    n = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12)
    cut = fs.check.intersection(LineString([mid - reach * n, mid + reach * n]))
    pieces = [g for g in getattr(cut, "geoms", [cut]) if g.geom_type == "LineString" and g.length > 0]
    if not pieces:
        return None
    best = min(pieces, key=lambda g: g.distance(shapely.Point(*mid)))
    m = best.interpolate(0.5, normalized=True)
    return np.array([m.x, m.y])


def bridge_passages(
    fs: FreeSpace, pts: np.ndarray, adj: np.ndarray, n_regions: int, max_length: float = math.inf,
    rounds: int = 8, pairs: int = 3, reach: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Join corner vertices that lie in one piece of the checked free space but in different components of
    the corner-only visibility graph, with vertices placed inside the passages between them.

    Corners sit at buffer + offset (5 cm) from the keep-out set, so a passage narrower than that (open at
    buffer + margin) gets no vertex, and its two sides are joined, if at all, only through a region vertex,
    which a tree never passes (measured: cluttered, estimate mode, seed 0: the robot's side of the map
    reached d4 only through d2's centre, and the mission stopped). Each round takes the ``pairs`` closest
    vertex pairs between every two such components, puts a vertex in the middle of the passage crossing
    their perpendicular bisector (:func:`_passage_point`) and connects it to every visible vertex; a curved
    passage takes a few rounds. Returns the extended (points, adjacency).
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    polys = _polygons(fs.check)
    if len(polys) == 0:
        return pts, adj
    for _ in range(rounds):
        corner = np.arange(n_regions, len(pts))
        if len(corner) < 2:
            break
        _, label = connected_components(csr_matrix(adj[np.ix_(corner, corner)]), directed=False)
        piece = np.full(len(corner), -1)
        for k, poly in enumerate(polys):
            piece[np.asarray(shapely.contains_xy(poly, pts[corner, 0], pts[corner, 1]), bool)] = k
        fresh = []
        for k in range(len(polys)):
            comps = np.unique(label[piece == k])
            for ia in range(len(comps)):
                for ib in range(ia + 1, len(comps)):
                    A = corner[(piece == k) & (label == comps[ia])]
                    B = corner[(piece == k) & (label == comps[ib])]
                    dist = np.linalg.norm(pts[A][:, None] - pts[B][None], axis=-1)
                    for flat in np.argsort(dist, axis=None)[:pairs]:
                        i, j = np.unravel_index(flat, dist.shape)
                        m = _passage_point(fs, pts[A[i]], pts[B[j]], reach)
                        if m is not None:
                            fresh.append(m)
        if not fresh:
            break
        fresh = np.asarray(fresh)
        fresh = fresh[points_free(fs, fresh)]
        if len(pts):
            fresh = fresh[np.min(np.linalg.norm(fresh[:, None] - pts[None], axis=-1), axis=1) > 1e-6]
        if len(fresh) == 0:
            break
        pts, adj = _add_vertices(fs, pts, adj, fresh, max_length)
    return pts, adj


def escape_regions(
    fs: FreeSpace, pts: np.ndarray, adj: np.ndarray, n_regions: int, max_length: float = math.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Join each region centre that lies inside the safety buffer (outside the checked free space, yet
    outside every obstacle) and has no edge straight out to the buffered free space: one new vertex, the
    nearest point of the vertices' free space (at buffer + offset) whose segment from the centre crosses
    no obstacle and stays in the workspace, at most 2 (buffer + offset) away, connected to the centre and
    to every vertex it sees. The robot's start is such a centre when it stands next to an obstacle
    (measured: a random 8 m x 5 m world, estimate mode, the start 2 cm inside the buffer of its first
    estimate; with no edge the mission had no plan at t = 0). So this one edge may run closer to the
    obstacles than the buffer, as close as the centre itself; every other edge keeps it. A centre inside
    an obstacle stays without edges (its pairs infeasible). Returns the extended (points, adjacency)."""
    if n_regions == 0 or fs.corners.is_empty:
        return pts, adj
    stuck = [i for i in range(n_regions) if not adj[i].any() and not points_free(fs, pts[i])[0]]
    if not stuck:
        return pts, adj
    ws = Polygon(fs.workspace)
    obstacles = [shapely.make_valid(Polygon(o)) for o in fs.obstacles]
    reach = 2.0 * (fs.buffer + fs.offset)
    for i in stuck:
        c = shapely.Point(*pts[i])
        if not ws.contains(c) or any(o.contains(c) for o in obstacles):
            continue
        pieces = sorted(_polygons(fs.corners), key=lambda g: g.distance(c))
        for piece in pieces:
            if piece.distance(c) > min(reach, max_length):
                break
            e = np.asarray(nearest_points(piece, c)[0].coords[0], np.float64)
            d = e - pts[i]
            e = e + 1e-3 * d / max(float(np.hypot(*d)), 1e-12)  # just inside the piece
            line = LineString([pts[i], e])
            if not points_free(fs, e)[0] or not ws.covers(line) or any(o.intersects(line) for o in obstacles):
                continue
            pts, adj = _add_vertices(fs, pts, adj, e[None], max_length)
            adj[i, -1] = adj[-1, i] = True
            break
    return pts, adj


def build_visibility_graph(
    fs: FreeSpace,
    regions: Mapping[str, npt.ArrayLike],
    generator: Generator = corner_vertices,
    max_length: float = math.inf,
) -> VisibilityGraph:
    """The visibility graph of the regions' centres and the generator's vertices.

    Args:
        fs: the buffered free space.
        regions: name → centre (x, y) (or anything with ``.center``); a centre inside the safety buffer
            gets one edge straight out of it (:func:`escape_regions`), one inside an obstacle none (every
            pair with it is infeasible).
        generator: ``fs -> (V, 2)`` vertex generator (:func:`corner_vertices`, :func:`sampled_vertices`).
        max_length: longest edge [m] (∞: a full visibility graph; finite for sampled vertices).
    """
    names = list(regions)
    centres = np.array([np.asarray(getattr(v, "center", v), np.float64).reshape(2) for v in regions.values()])
    corners = np.asarray(generator(fs), np.float64).reshape(-1, 2)
    pts = np.concatenate([centres.reshape(-1, 2), corners])
    n = len(pts)
    i, j = np.triu_indices(n, 1)
    pairs = np.stack([i, j], axis=1)
    ok = _visibility(fs, pts, pairs, max_length)
    adj = np.zeros((n, n), bool)
    adj[i[ok], j[ok]] = True
    adj |= adj.T
    pts, adj = bridge_passages(fs, pts, adj, len(names), max_length)
    pts, adj = escape_regions(fs, pts, adj, len(names), max_length)
    return VisibilityGraph(pts, names, adj, fs, max_length)


def move_region(vg: VisibilityGraph, name: str, xy: npt.ArrayLike) -> VisibilityGraph:
    """The same graph with region ``name``'s vertex moved to ``xy`` and its edges found again (to every
    vertex it sees, or one out of the safety buffer, :func:`escape_regions`). The online mission moves its
    start vertex with the robot until the robot reaches a region (:meth:`htjax.mission.TreeNavigator.
    follow_start`)."""
    i = vg.region_index(name)
    pts, adj = vg.points.copy(), vg.adjacency.copy()
    pts[i] = np.asarray(xy, np.float64).reshape(2)
    adj[i, :] = adj[:, i] = False
    others = np.delete(np.arange(len(pts)), i)
    pairs = np.stack([np.full(len(others), i), others], axis=1)
    ok = _visibility(vg.free_space, pts, pairs, vg.max_length)
    adj[i, others[ok]] = adj[others[ok], i] = True
    pts, adj = escape_regions(vg.free_space, pts, adj, vg.n_regions, vg.max_length)
    return VisibilityGraph(pts, list(vg.regions), adj, vg.free_space, vg.max_length)


@dataclass
class Revision:
    """What :func:`revise` changed."""

    graph: VisibilityGraph
    removed_vertices: np.ndarray  # indices into the old graph
    removed_edges: int
    added_vertices: np.ndarray  # indices into the new graph
    old_to_new: np.ndarray  # (V_old,) new index or −1


def revise(
    vg: VisibilityGraph,
    obstacle: npt.ArrayLike,
    generator: Generator = corner_vertices,
    vicinity: float = 0.5,
) -> Revision:
    """Local revision after an obstacle polygon (P, 2) is added (paper §4.2.3, steps I–II).

    I. Trimming: corner vertices now in the keep-out set are dropped, and every edge that is no longer
    admissible (only edges near the new obstacle are re-checked). II. Regeneration: the generator's
    vertices within ``vicinity`` [m] of the new obstacle are added and connected to every visible vertex.
    Region vertices are kept (a region swallowed by the obstacle keeps no edge: its pairs become
    infeasible; one the obstacle's buffer reaches gets an edge out of it, :func:`escape_regions`). Step
    III (re-costing and re-search) is :meth:`OrientedGraph` + :func:`region_pair_costs` on the result.
    """
    fs = with_obstacle(vg.free_space, obstacle)
    new_poly = _polygon("obstacle", obstacle)
    r = vg.n_regions
    keep = np.ones(len(vg.points), bool)
    keep[r:] = points_free(fs, vg.points[r:])
    old_idx = np.flatnonzero(keep)
    old_to_new = np.full(len(vg.points), -1)
    old_to_new[old_idx] = np.arange(len(old_idx))
    adj = vg.adjacency[np.ix_(old_idx, old_idx)].copy()
    pts = vg.points[old_idx]
    # re-check only the edges that come near the new obstacle
    near = new_poly.buffer(fs.buffer + fs.offset)
    e = np.stack(np.nonzero(np.triu(adj, 1)), axis=1)
    removed_edges = int(len(vg.edges) - len(e))
    if len(e):
        lines = shapely.linestrings(np.stack([pts[e[:, 0]], pts[e[:, 1]]], axis=1))
        touch = np.asarray(shapely.intersects(near, lines), bool)
        bad = np.zeros(len(e), bool)
        bad[touch] = ~segments_free(fs, pts[e[touch, 0]], pts[e[touch, 1]])
        adj[e[bad, 0], e[bad, 1]] = adj[e[bad, 1], e[bad, 0]] = False
        removed_edges += int(bad.sum())
    region = new_poly.buffer(fs.buffer + fs.offset + vicinity)
    try:
        fresh = np.asarray(generator(fs, region=region), np.float64).reshape(-1, 2)
    except TypeError:  # a generator without the region argument: keep what falls near the obstacle
        fresh = np.asarray(generator(fs), np.float64).reshape(-1, 2)
        fresh = fresh[np.asarray(shapely.contains_xy(region, fresh[:, 0], fresh[:, 1]), bool)]
    if len(pts) and len(fresh):  # drop duplicates of kept vertices
        dmin = np.min(np.linalg.norm(fresh[:, None] - pts[None], axis=-1), axis=1)
        fresh = fresh[dmin > 1e-6]
    n_old = len(pts)
    all_pts, big = _add_vertices(fs, pts, adj, fresh, vg.max_length)
    all_pts, big = bridge_passages(fs, all_pts, big, r, vg.max_length)
    all_pts, big = escape_regions(fs, all_pts, big, r, vg.max_length)
    new = VisibilityGraph(all_pts, list(vg.regions), big, fs, vg.max_length)
    return Revision(new, np.flatnonzero(~keep), removed_edges, np.arange(n_old, len(all_pts)), old_to_new)


# --------------------------------------------------------------------------------------- oriented graph

Node = tuple


def nav_thetas(n: int = 8) -> np.ndarray:
    """The navigation map's orientation set Θ = {2πk/n} (as :class:`htjax.planning.product.NavigationMap`)."""
    return 2 * np.pi * np.arange(int(n)) / int(n)


@dataclass
class OrientedGraph:
    """The oriented search graph of a visibility graph (see the module docstring).

    Build in two steps: ``og = OrientedGraph(vg, thetas)``; the JAX layer answers ``og.requests()``
    (points (N, 2), goal poses (N, 3)) with θ_Υ (N,); ``og.set_headings(theta_ups, w)`` fills the
    features of eq. (26) and costs every arc. ``og.recost(w)`` re-costs every arc.

    The arcs are enumerated with NumPy (no Python loop over the ~10⁵ arcs of ``office``) and held as
    integer arrays: node ids are ``dep`` (a·n + k), ``arr`` (r·n + b·n + k) and ``via`` (2·r·n + the index
    of the directed visibility edge (u, w), u a corner), for r regions and n orientations.
    :attr:`matrix` is the sparse weighted adjacency the region trees search (SciPy's compiled Dijkstra);
    :attr:`graph` is the same graph as a networkx DiGraph on the tuple nodes, built on first use (for A*
    and inspection).
    """

    vg: VisibilityGraph
    thetas: np.ndarray
    w: np.ndarray = field(default_factory=lambda: np.asarray(DEFAULT_WEIGHTS, np.float64))

    def __post_init__(self):
        self.thetas = np.asarray(self.thetas, np.float64).reshape(-1)
        vg, r, n = self.vg, self.vg.n_regions, len(self.thetas)
        pts = np.asarray(vg.points, np.float64).reshape(-1, 2)
        n_pts = len(pts)
        adj = np.asarray(vg.adjacency, bool).copy()
        np.fill_diagonal(adj, False)
        eu, ev = np.nonzero(adj)  # directed edges, sorted by eu (then ev)
        start = np.searchsorted(eu, np.arange(n_pts + 1))  # out-edges of vertex v: start[v]:start[v+1]
        deg = np.diff(start)
        self._n, self._r, self._n_pts = n, r, n_pts
        self._via0 = start[r]  # directed edges from corners (u ≥ r) are the suffix from here
        self._via_key = eu[self._via0:] * n_pts + ev[self._via0:]  # ascending
        self._base_arr, self._base_via = r * n, 2 * r * n
        self.n_nodes = self._base_via + len(self._via_key)
        d = pts[ev] - pts[eu]
        head = np.arctan2(d[:, 1], d[:, 0])  # heading of each directed edge

        # second hop of each edge e1 = (u, v): arrive at region v with θ_kk, or go on along (v, w), w ≠ u
        to_reg = ev < r
        cnt = np.where(to_reg, n, deg[ev])
        e1 = np.repeat(np.arange(len(eu)), cnt)
        off = np.arange(len(e1)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        u1, v1, reg = eu[e1], ev[e1], to_reg[e1]
        e2 = np.where(reg, 0, start[v1] + off)
        w2 = np.where(reg, -1, ev[e2] if len(e2) else e2)
        keep = reg | (w2 != u1)
        e1, off, u1, v1, reg, e2, w2 = (a[keep] for a in (e1, off, u1, v1, reg, e2, w2))
        dst = np.where(reg, self._base_arr + v1 * n + off, self._base_via + e2 - self._via0)
        theta_next = np.where(reg, self.thetas[np.minimum(off, n - 1)], head[e2])
        code = np.where(reg, off, n + w2)  # the goal pose: (q_v, θ_kk) or (q_v, heading(v, w))
        key = (u1 * n_pts + v1) * (n + n_pts) + code
        _, first, req_of = np.unique(key, return_index=True, return_inverse=True)
        self._req = (u1[first], v1[first], theta_next[first])

        # first hop: leave region u with each θ_k, or be at corner u heading along (u, v)
        from_reg = u1 < r
        cnt1 = np.where(from_reg, n, 1)
        i = np.repeat(np.arange(len(e1)), cnt1)
        k = np.arange(len(i)) - np.repeat(np.cumsum(cnt1) - cnt1, cnt1)
        src = np.where(from_reg[i], u1[i] * n + k, self._base_via + e1[i] - self._via0)
        self._src, self._dst = src.astype(np.int64), dst[i].astype(np.int64)
        self._arc_req = req_of.reshape(-1)[i].astype(np.int64)
        self._arc_theta_n = np.where(from_reg[i], self.thetas[np.minimum(k, n - 1)], head[e1[i]])
        self._arc_u, self._arc_v, self._arc_theta_next = u1[i], v1[i], theta_next[i]

        # the pose of every node
        poses = np.empty((self.n_nodes, 3))
        reg_pts = np.repeat(pts[:r], n, axis=0)
        poses[: 2 * r * n, :2] = np.concatenate([reg_pts, reg_pts])
        poses[: 2 * r * n, 2] = np.tile(wrap(self.thetas), 2 * r)
        poses[self._base_via :, :2] = pts[eu[self._via0 :]]
        poses[self._base_via :, 2] = head[self._via0 :]
        self._poses = poses
        self._via_uw = np.stack([eu[self._via0 :], ev[self._via0 :]], axis=1)
        self.Q = np.zeros((len(self._src), 2))
        self.d = np.zeros(len(self._src))
        self.weights = np.zeros(len(self._src))
        self._graph = None
        self._arc_index = None
        self.matrix = None

    # -------------------------------------------------------------- headings and costs

    def requests(self) -> tuple[np.ndarray, np.ndarray]:
        """The θ_Υ the costs need: points (N, 2) and goal poses (N, 3); answer with θ_Υ of the oriented
        field of goal pose i at point i."""
        u, v, th = self._req
        pts = self.vg.points
        return pts[u].reshape(-1, 2), np.concatenate([pts[v].reshape(-1, 2), th.reshape(-1, 1)], axis=1)

    @property
    def n_arcs(self) -> int:
        """Number of arcs."""
        return len(self._src)

    def set_headings(self, theta_ups: npt.ArrayLike, w: npt.ArrayLike | None = None) -> OrientedGraph:
        """Fill Q, d (eq. (26)) from θ_Υ (N,) answering :meth:`requests`, then cost every arc."""
        t = np.asarray(theta_ups, np.float64).reshape(-1)
        n_req = len(self._req[0])
        if t.shape != (n_req,) or not np.all(np.isfinite(t)):
            raise ValueError(
                f"theta_ups must be {n_req} finite headings answering requests(), got shape {t.shape}"
            )
        pts = self.vg.points
        self.Q, self.d = edge_features(
            t[self._arc_req], self._arc_theta_n, pts[self._arc_u], pts[self._arc_v], self._arc_theta_next
        )
        return self.recost(self.w if w is None else w)

    def recost(self, w: npt.ArrayLike) -> OrientedGraph:
        """Re-cost every arc with weights w (2,) ≥ 0: γ = d + wᵀQ."""
        from scipy.sparse import csr_matrix

        self.w = check_weights(w)
        self.weights = np.asarray(edge_cost(self.Q, self.d, self.w), np.float64).reshape(-1)
        # γ ≥ d > 0 (distinct vertices): no arc is an implicit zero of the sparse matrix
        self.matrix = csr_matrix((self.weights, (self._src, self._dst)), shape=(self.n_nodes, self.n_nodes))
        self._graph = None
        return self

    @property
    def graph(self) -> nx.DiGraph:
        """The graph as a networkx DiGraph on the tuple nodes, edges carrying ``arc`` (index) and ``weight``
        (built on first use after each re-costing)."""
        if self._graph is None:
            g = nx.DiGraph()
            nodes = [self.node(i) for i in range(self.n_nodes)]
            g.add_edges_from(
                (nodes[s], nodes[t], {"arc": k, "weight": float(c)})
                for k, (s, t, c) in enumerate(
                    zip(self._src.tolist(), self._dst.tolist(), self.weights.tolist(), strict=True)
                )
            )
            self._graph = g
        return self._graph

    # -------------------------------------------------------------- nodes and poses

    def node_id(self, node: Node) -> int:
        """The integer id of a tuple node (KeyError if the graph has no such node)."""
        kind, a, b = node
        n, r = self._n, self._r
        if kind in ("dep", "arr") and 0 <= int(a) < r and 0 <= int(b) < n:
            return (0 if kind == "dep" else self._base_arr) + int(a) * n + int(b)
        if kind == "via":
            key = int(a) * self._n_pts + int(b)
            j = int(np.searchsorted(self._via_key, key))
            if j < len(self._via_key) and self._via_key[j] == key:
                return self._base_via + j
        raise KeyError(f"no node {node!r} in the oriented graph")

    def node(self, i: int) -> Node:
        """The tuple node of an integer id."""
        i = int(i)
        if i < self._base_arr:
            return ("dep", i // self._n, i % self._n)
        if i < self._base_via:
            j = i - self._base_arr
            return ("arr", j // self._n, j % self._n)
        u, w = self._via_uw[i - self._base_via]
        return ("via", int(u), int(w))

    def vertex(self, node: Node) -> int:
        """The visibility-graph vertex of an oriented node."""
        return int(node[1])

    def pose(self, node: Node) -> tuple[float, float, float]:
        """The oriented pose (x, y, θ) of a node."""
        p = self._poses[self.node_id(node)]
        return (float(p[0]), float(p[1]), float(p[2]))

    def heuristic(self, target: Node) -> Callable[[Node, Node], float]:
        """The admissible A* heuristic towards ``target``: h(v) = ‖q_v − q_target‖ (module docstring)."""
        qt = self.vg.points[target[1]]

        def h(a, _b):
            q = self.vg.points[a[1]]
            return float(math.hypot(q[0] - qt[0], q[1] - qt[1]))

        return h

    def arc_features(self, src: Node, dst: Node) -> tuple[np.ndarray, float]:
        """(Q (2,), d) of one arc (KeyError if there is no such arc)."""
        if self._arc_index is None:
            pairs = zip(self._src.tolist(), self._dst.tolist(), strict=True)
            self._arc_index = {(s, t): k for k, (s, t) in enumerate(pairs)}
        k = self._arc_index[(self.node_id(src), self.node_id(dst))]
        return self.Q[k], float(self.d[k])

    def departure(self, region: str, k: int) -> Node:
        """The node leaving ``region`` with heading θ_k."""
        return ("dep", self.vg.region_index(region), int(k))

    def arrival(self, region: str, k: int) -> Node:
        """The node arriving at ``region`` with heading θ_k."""
        return ("arr", self.vg.region_index(region), int(k))

    def theta_index(self, theta: float) -> int:
        """Index of the orientation of Θ closest to θ."""
        return int(np.argmin(np.abs(wrap(self.thetas - theta))))

    def shortest(self, sources: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra from node ids ``sources`` (S,) to every node: (costs (S, N), predecessors (S, N);
        ∞ and −9999 where unreachable). SciPy's compiled Dijkstra on :attr:`matrix`."""
        from scipy.sparse.csgraph import dijkstra

        if self.matrix is None:
            raise ValueError("the oriented graph has no costs yet: call set_headings(...) first")
        dist, pred = dijkstra(self.matrix, directed=True, indices=np.asarray(sources, np.int64),
                              return_predecessors=True)
        return np.atleast_2d(dist), np.atleast_2d(pred)

    def path_of(self, pred: np.ndarray, target: int, cost: float) -> TreePath | None:
        """The tree path to node id ``target`` from a predecessor row of :meth:`shortest`."""
        if not math.isfinite(cost):
            return None
        ids = [int(target)]
        while pred[ids[-1]] >= 0:
            ids.append(int(pred[ids[-1]]))
        ids.reverse()
        return TreePath([self.node(i) for i in ids], self._poses[ids].copy(), float(cost))


@dataclass
class TreePath:
    """A harmonic-tree path (eq. (8)): its nodes, oriented waypoints (N, 3) and cost."""

    nodes: list
    poses: np.ndarray
    cost: float

    @property
    def length(self) -> float:
        """Σ of the straight segments [m]."""
        return float(np.sum(np.linalg.norm(np.diff(self.poses[:, :2], axis=0), axis=1)))


def _path(og: OrientedGraph, nodes: list) -> TreePath:
    cost = float(sum(og.graph[a][b]["weight"] for a, b in zip(nodes[:-1], nodes[1:], strict=True)))
    return TreePath(list(nodes), np.array([og.pose(n) for n in nodes]), cost)


def astar_path(og: OrientedGraph, source: Node, target: Node) -> TreePath | None:
    """The cheapest path by A* (networkx) with the admissible heuristic; None if unreachable."""
    if source not in og.graph or target not in og.graph:
        return None
    try:
        nodes = nx.astar_path(og.graph, source, target, heuristic=og.heuristic(target), weight="weight")
    except nx.NetworkXNoPath:
        return None
    return _path(og, nodes)


def dijkstra_cost(og: OrientedGraph, source: Node, target: Node) -> float:
    """The Dijkstra cost from source to target by networkx (∞ if unreachable): the reference for A* and
    for the SciPy trees."""
    try:
        return float(nx.dijkstra_path_length(og.graph, source, target, weight="weight"))
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return math.inf


def region_path(og: OrientedGraph, a: str, b: str, theta_a: float, theta_b: float) -> TreePath | None:
    """The cheapest path from region a with heading θ_a to region b with heading θ_b (headings snapped to
    Θ): one compiled Dijkstra from the departure node (it returns the A* cost, :func:`astar_path`, tested;
    A* through networkx would first need the ~10⁵-arc graph in Python)."""
    src = og.node_id(og.departure(a, og.theta_index(theta_a)))
    dst = og.node_id(og.arrival(b, og.theta_index(theta_b)))
    dist, pred = og.shortest([src])
    return og.path_of(pred[0], dst, float(dist[0, dst]))


# --------------------------------------------------------------------------------------- navigation map


@dataclass
class RegionTrees:
    """The harmonic trees of the navigation map: one shortest-path tree per departure node (a, θ_k),
    giving the path cost to every arrival node (b, θ_k′) (∞: infeasible). All of them come from one
    compiled multi-source Dijkstra (:meth:`OrientedGraph.shortest`) on first use, cached until
    :meth:`invalidate`."""

    og: OrientedGraph
    _cache: dict = field(default_factory=dict)

    def invalidate(self) -> None:
        """Forget every tree (after re-costing or revision)."""
        self._cache.clear()

    def _solved(self) -> tuple[np.ndarray, np.ndarray]:
        if "dist" not in self._cache:
            og = self.og
            self._cache["dist"], self._cache["pred"] = og.shortest(np.arange(og._base_arr))
        return self._cache["dist"], self._cache["pred"]

    def _ids(self, a: str, ka: int, b: str, kb: int) -> tuple[int, int]:
        return self.og.node_id(self.og.departure(a, ka)), self.og.node_id(self.og.arrival(b, kb))

    def cost(self, a: str, ka: int, b: str, kb: int) -> float:
        """Path cost from (a, θ_ka) to (b, θ_kb); ∞ if infeasible."""
        s, t = self._ids(a, ka, b, kb)
        return float(self._solved()[0][s, t])

    def path(self, a: str, ka: int, b: str, kb: int) -> TreePath | None:
        """The tree path (from the cached tree), or None."""
        s, t = self._ids(a, ka, b, kb)
        dist, pred = self._solved()
        return self.og.path_of(pred[s], t, float(dist[s, t]))

    def path_from_point(self, q: npt.ArrayLike, visible: npt.ArrayLike, b: str, kb: int) -> TreePath | None:
        """The cheapest way from a point q off the graph into arrival (b, θ_kb): a straight segment from q to
        a corner node whose vertex is marked in ``visible`` ((V,) bool over the visibility graph's vertices,
        judged by the caller), then the tree path. Minimises ‖q − q_u‖ + the node's cost-to-go (one Dijkstra
        on the transposed graph from the target). None if no visible corner reaches the target. The path's
        first pose is the entry node (q itself is not in it). Regions' departure nodes are no entries: a
        path out of b's own departure is a loop back into b (measured: office, estimate mode, seed 1, it
        then circled through u1 six times)."""
        from scipy.sparse.csgraph import dijkstra

        og = self.og
        visible = np.asarray(visible, bool).reshape(-1)
        if visible.shape != (len(og.vg.points),):
            raise ValueError(f"visible must have one flag per vertex ({len(og.vg.points)}), "
                             f"got {visible.shape}")
        t = og.node_id(og.arrival(b, kb))
        dist, succ = dijkstra(og.matrix.T.tocsr(), directed=True, indices=[t], return_predecessors=True)
        dist, succ = dist[0], succ[0]  # the transposed search's predecessor is the forward successor
        ids, verts = np.arange(og._base_via, og.n_nodes), og._via_uw[:, 0]
        q = np.asarray(q, np.float64).reshape(2)
        total = np.linalg.norm(og._poses[ids, :2] - q, axis=1) + dist[ids]
        total = np.where(visible[verts], total, np.inf)
        j = int(np.argmin(total))
        if not math.isfinite(total[j]):
            return None
        chain = [int(ids[j])]
        while chain[-1] != t:
            chain.append(int(succ[chain[-1]]))
        return TreePath([og.node(i) for i in chain], og._poses[chain].copy(), float(total[j]))

    def cost_matrix(self) -> np.ndarray:
        """(r, n, r, n) costs from (a, θ_ka) to (b, θ_kb), regions in the graph's order; ∞: infeasible
        (the diagonal a = b too: region vertices are never passed through)."""
        og = self.og
        r, n = og._r, og._n
        arr = self._solved()[0][:, og._base_arr : og._base_via]
        return arr.reshape(r, n, r, n)

    def costs(self, pairs: Sequence[tuple[str, int, str, int]] | None = None) -> dict:
        """(a, ka, b, kb) → cost for the given pairs (default: every ordered pair of distinct regions)."""
        regions = self.og.vg.regions
        n = len(self.og.thetas)
        if pairs is None:
            pairs = [
                (a, i, b, j) for a in regions for b in regions if a != b for i in range(n) for j in range(n)
            ]
        return {p: self.cost(*p) for p in pairs}

    def infeasible_regions(self) -> list[tuple[str, str]]:
        """Ordered region pairs (a, b), a ≠ b, with no path for any pair of headings."""
        regions = self.og.vg.regions
        c = self.cost_matrix()
        feasible = np.isfinite(c).any(axis=(1, 3))
        return [
            (a, b) for i, a in enumerate(regions) for j, b in enumerate(regions)
            if i != j and not feasible[i, j]
        ]

    def pose_costs(self, poses: npt.ArrayLike, tol: float = 1e-6) -> np.ndarray:
        """(M, M) costs between oriented poses (M, 3), vectorised: entry (i, j) is what
        :meth:`edge_cost_function` gives for (poses[i], poses[j]), ∞ where that is ``None``."""
        og = self.og
        p = np.asarray(poses, np.float64).reshape(-1, 3)
        pts = og.vg.points[: og._r]
        d = np.hypot(p[:, None, 0] - pts[None, :, 0], p[:, None, 1] - pts[None, :, 1])
        reg = np.argmin(d, axis=1) if len(pts) else np.zeros(len(p), np.int64)
        at = d[np.arange(len(p)), reg] <= tol if len(pts) else np.zeros(len(p), bool)
        k = np.argmin(np.abs(wrap(og.thetas[None, :] - p[:, 2:3])), axis=1)
        dist = self._solved()[0]
        out = dist[(reg * og._n + k)[:, None], (og._base_arr + reg * og._n + k)[None, :]]
        same = reg[:, None] == reg[None, :]
        turn = og.w[0] * np.abs(wrap(p[None, :, 2] - p[:, None, 2]))
        out = np.where(same, turn, out)
        return np.where(at[:, None] & at[None, :], out, np.inf)

    def edge_cost_function(self, tol: float = 1e-6) -> Callable:
        """A cost for :class:`htjax.planning.product.NavigationMap` (its ``EdgeCost``): ``cost(pose_a,
        pose_b)`` is the tree path cost between the region nodes at those poses, ``None`` if infeasible.
        Staying at a region and turning costs w₁·|θ − θ′| (the rotation term of eq. (26)); a pose that is
        no region vertex (e.g. the robot's start, unless it was given as a region) is infeasible."""
        pts = self.og.vg.points[: self.og.vg.n_regions]
        names = self.og.vg.regions

        def region_of(p):
            d = np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1])
            i = int(np.argmin(d)) if len(d) else -1
            return names[i] if i >= 0 and d[i] <= tol else None

        def cost(pa, pb):
            a, b = region_of(pa), region_of(pb)
            if a is None or b is None:
                return None
            if a == b:
                return float(self.og.w[0] * abs(wrap(pb[2] - pa[2])))
            c = self.cost(a, self.og.theta_index(pa[2]), b, self.og.theta_index(pb[2]))
            return None if math.isinf(c) else c

        return cost


def straight_headings(points: npt.ArrayLike, goals: npt.ArrayLike) -> np.ndarray:
    """A field-free stand-in for θ_Υ: the heading from each point (N, 2) straight at its goal (N, 3), the
    direction of −∇φ where no obstacle bends it. For tests and planning without the JAX engine."""
    p = np.asarray(points, np.float64).reshape(-1, 2)
    g = np.asarray(goals, np.float64).reshape(-1, 3)
    return np.arctan2(g[:, 1] - p[:, 1], g[:, 0] - p[:, 0])


def segment_clearance(fs: FreeSpace, a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """(N,) distance of each segment to the keep-out boundary before buffering: min over the obstacle
    polygons and the workspace boundary (negative never happens for admissible edges)."""
    a = np.asarray(a, np.float64).reshape(-1, 2)
    b = np.asarray(b, np.float64).reshape(-1, 2)
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    d = shapely.distance(LineString(fs.workspace[list(range(len(fs.workspace))) + [0]]), lines)
    for o in fs.obstacles:
        d = np.minimum(d, shapely.distance(Polygon(o), lines))
    return np.asarray(d, np.float64)


__all__ = [
    "FreeSpace",
    "OrientedGraph",
    "RegionTrees",
    "Revision",
    "TreePath",
    "VisibilityGraph",
    "astar_path",
    "build_visibility_graph",
    "bridge_passages",
    "corner_vertices",
    "dijkstra_cost",
    "free_space_of_squircles",
    "make_free_space",
    "nav_thetas",
    "points_free",
    "region_path",
    "revise",
    "sampled_vertices",
    "segment_clearance",
    "segments_free",
    "straight_headings",
    "with_obstacle",
]
