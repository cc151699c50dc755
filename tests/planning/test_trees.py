"""Harmonic trees, graph side (no jax): safety buffer of every edge against the true inflated geometry,
A* = Dijkstra, least squares recovers w, local revision, the navigation-map cost."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Polygon

from htjax.planning import trees as T
from htjax.planning.edge_cost import edge_cost, edge_features, fit_weights_lstsq, r_squared
from htjax.planning.product import NavigationMap
from htjax.scenario import load_scenario
from htjax.shapes import Squircle

DENSE = 8192  # boundary points of the reference polygons (Hausdorff error < 1e-6 m)
SAG = 1e-6


def _geometry(name):
    sc = load_scenario(name)
    r = sc.robot_radius
    return sc, sc.workspace.inflated(-r), [o.inflated(r) for o in sc.obstacles]


def _oriented(vg, w=(0.1, 0.1)):
    og = T.OrientedGraph(vg, T.nav_thetas(8))
    pts, goals = og.requests()
    return og.set_headings(T.straight_headings(pts, goals), w)


@pytest.fixture(scope="module")
def graphs():
    out = {}
    for name in ("office", "cluttered", "hardware"):
        sc, ws, obs = _geometry(name)
        fs = T.free_space_of_squircles(ws, obs)
        vg = T.build_visibility_graph(fs, {k: v.center for k, v in sc.regions.items()})
        out[name] = (sc, ws, obs, vg, _oriented(vg))
    return out


def _min_clearance(ws, obs, a, b):
    """Independent reference: exact segment distances to dense polygons of the true squircles.

    Polygons inscribed in a convex squircle: the distance to the true obstacle is ≥ the polygon distance −
    SAG; the workspace polygon lies inside the true workspace, so its boundary distance is a lower bound."""
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    ws_poly = Polygon(ws.boundary(DENSE))
    assert np.all(shapely.within(lines, ws_poly))
    d = np.asarray(shapely.distance(LineString(ws_poly.exterior.coords), lines))
    for o in obs:
        d = np.minimum(d, np.asarray(shapely.distance(Polygon(o.boundary(DENSE)), lines)) - SAG)
    return d


@pytest.mark.parametrize("name", ["office", "cluttered", "hardware"])
def test_every_edge_keeps_the_safety_buffer(graphs, name):
    sc, ws, obs, vg, og = graphs[name]
    e = vg.edges
    assert len(e) > 100
    d = _min_clearance(ws, obs, vg.points[e[:, 0]], vg.points[e[:, 1]])
    assert d.min() >= T.SAFETY_BUFFER, (name, d.min())
    # and so does every edge of every region-pair path
    rt = T.RegionTrees(og)
    segs = []
    for a in vg.regions:
        for b in vg.regions:
            if a != b:
                p = rt.path(a, 0, b, 0)
                if p is not None:
                    segs.append(np.stack([p.poses[:-1, :2], p.poses[1:, :2]], axis=1))
    s = np.concatenate(segs)
    assert _min_clearance(ws, obs, s[:, 0], s[:, 1]).min() >= T.SAFETY_BUFFER


def test_buffer_is_not_vacuous():
    """A segment grazing an obstacle closer than the buffer is refused; the same segment moved away is not."""
    ws = Squircle((0.0, 0.0), (6.0, 6.0), 0.0, 0.9)
    ob = Squircle((0.0, 0.0), (1.0, 1.0), 0.0, 0.5)
    fs = T.free_space_of_squircles(ws, [ob])
    y_edge = float(ob.boundary(DENSE)[:, 1].max())
    near = T.segments_free(fs, [[-2.0, y_edge + 0.14]], [[2.0, y_edge + 0.14]])
    far = T.segments_free(fs, [[-2.0, y_edge + 0.16]], [[2.0, y_edge + 0.16]])
    wall = T.segments_free(fs, [[-2.0, 2.9 - 0.1]], [[2.0, 2.9 - 0.1]])  # 0.1 m from the boundary y ≈ 3
    assert not near[0] and far[0] and not wall[0]


def test_sampled_generator_is_safe_and_connected(graphs):
    sc, ws, obs, vg, _ = graphs["hardware"]
    fs = vg.free_space
    svg = T.build_visibility_graph(
        fs,
        {k: v.center for k, v in sc.regions.items()},
        lambda f: T.sampled_vertices(f, 120, seed=1),
        max_length=1.5,
    )
    e = svg.edges
    assert _min_clearance(ws, obs, svg.points[e[:, 0]], svg.points[e[:, 1]]).min() >= T.SAFETY_BUFFER
    assert np.linalg.norm(svg.points[e[:, 1]] - svg.points[e[:, 0]], axis=1).max() <= 1.5
    og = _oriented(svg)
    assert T.RegionTrees(og).infeasible_regions() == []


def _reference_arcs(vg, thetas):
    """The arcs of the oriented graph by the module docstring's definition, one Python loop per vertex (the
    original construction): {(src, dst): (θ_n, θ_next)}."""
    r, pts, adj = vg.n_regions, vg.points, vg.adjacency
    nbrs = [[int(j) for j in np.flatnonzero(adj[u]) if j != u] for u in range(len(pts))]

    def heading(u, v):
        return math.atan2(*(pts[v] - pts[u])[::-1])

    arcs = {}
    for u in range(len(pts)):
        for v in nbrs[u]:
            if u < r:
                firsts = [(("dep", u, k), th) for k, th in enumerate(thetas)]
            else:
                firsts = [(("via", u, v), heading(u, v))]
            if v < r:
                seconds = [(("arr", v, kk), th) for kk, th in enumerate(thetas)]
            else:
                seconds = [(("via", v, w), heading(v, w)) for w in nbrs[v] if w != u]
            for src, th_n in firsts:
                for dst, th_next in seconds:
                    arcs[(src, dst)] = (th_n, th_next)
    return arcs


@pytest.mark.parametrize("name", ["cluttered", "hardware"])
def test_vectorised_arcs_match_the_definition_and_scipy_trees_match_networkx(graphs, name):
    *_, vg, og = graphs[name]
    ref = _reference_arcs(vg, og.thetas)
    arcs = {(og.node(s), og.node(t)): k for k, (s, t) in enumerate(zip(og._src, og._dst, strict=True))}
    assert arcs.keys() == ref.keys() and og.n_arcs == len(ref)
    for key, k in arcs.items():
        th_n, th_next = ref[key]
        assert abs(T.wrap(og._arc_theta_n[k] - th_n)) < 1e-12
        assert abs(T.wrap(og._arc_theta_next[k] - th_next)) < 1e-12
        assert og.pose(key[0])[:2] == pytest.approx(tuple(vg.points[key[0][1]]), abs=0)
    # every node's pose: at its vertex, heading θ_k or along its outgoing edge
    for i in range(0, og.n_nodes, 7):
        node = og.node(i)
        assert og.node_id(node) == i
        step = vg.points[node[2]] - vg.points[node[1]] if node[0] == "via" else None
        want = og.thetas[node[2]] if step is None else math.atan2(step[1], step[0])
        assert abs(T.wrap(og.pose(node)[2] - want)) < 1e-12
    # the compiled multi-source trees give networkx's Dijkstra costs, and their paths cost what they claim
    rt = T.RegionTrees(og)
    rng = np.random.default_rng(3)
    for _ in range(10):
        a, b = rng.choice(vg.regions, 2, replace=False)
        ka, kb = (int(v) for v in rng.integers(8, size=2))
        c = rt.cost(a, ka, b, kb)
        assert c == pytest.approx(T.dijkstra_cost(og, og.departure(a, ka), og.arrival(b, kb)), rel=1e-12)
        p = rt.path(a, ka, b, kb)
        assert p.nodes[0] == og.departure(a, ka) and p.nodes[-1] == og.arrival(b, kb)
        hops = zip(p.nodes, p.nodes[1:], strict=False)
        assert sum(og.graph[x][y]["weight"] for x, y in hops) == pytest.approx(c, rel=1e-12)
        assert T.region_path(og, a, b, og.thetas[ka], og.thetas[kb]).cost == pytest.approx(c, rel=1e-12)


def test_vectorised_pose_costs_match_the_edge_cost_function(graphs):
    *_, vg, og = graphs["cluttered"]
    rt = T.RegionTrees(og)
    cost = rt.edge_cost_function()
    rng = np.random.default_rng(5)
    poses = [(*vg.points[i], th) for i in range(vg.n_regions) for th in rng.uniform(-np.pi, np.pi, 3)]
    poses.append((0.123, 0.456, 0.0))  # no region vertex: infeasible everywhere
    got = rt.pose_costs(np.array(poses))
    for i, a in enumerate(poses):
        for j, b in enumerate(poses):
            c = cost(a, b)
            assert (
                (math.isinf(got[i, j]) and c is None) or got[i, j] == pytest.approx(c, rel=1e-12, abs=1e-15)
            )


@pytest.mark.parametrize("name", ["office", "cluttered"])
def test_astar_returns_the_dijkstra_cost(graphs, name):
    *_, vg, og = graphs[name]
    rng = np.random.default_rng(0)
    for w in ([0.1, 0.1], [0.0, 0.0], rng.uniform(0, 2, 2)):
        og.recost(w)
        for _ in range(12):
            a, b = rng.choice(vg.regions, 2, replace=False)
            src, dst = og.departure(a, rng.integers(8)), og.arrival(b, rng.integers(8))
            p = T.astar_path(og, src, dst)
            ref = T.dijkstra_cost(og, src, dst)
            assert p is not None and math.isfinite(ref)
            assert p.cost == pytest.approx(ref, rel=1e-12, abs=1e-12)
            assert (
                p.cost >= np.linalg.norm(vg.points[src[1]] - vg.points[dst[1]]) - 1e-12
            )  # the heuristic bound
            # the waypoints are oriented along their outgoing edge, the last one with the goal heading
            step = np.diff(p.poses[:, :2], axis=0)
            np.testing.assert_allclose(p.poses[1:-1, 2], np.arctan2(step[1:, 1], step[1:, 0]), atol=1e-12)
            assert abs(T.wrap(p.poses[-1, 2] - og.thetas[dst[2]])) < 1e-12
    og.recost([0.1, 0.1])


def test_edge_costs_follow_eq_26(graphs):
    *_, og = graphs["hardware"]
    cost = edge_cost(og.Q, og.d, og.w)
    for src, dst, data in list(og.graph.edges(data=True))[:200]:
        a, b = np.asarray(og.pose(src)), np.asarray(og.pose(dst))
        assert data["weight"] == pytest.approx(cost[data["arc"]])
        assert og.d[data["arc"]] == pytest.approx(np.linalg.norm(b[:2] - a[:2]))
        assert og.Q[data["arc"], 1] == pytest.approx(abs(T.wrap(math.atan2(*(b[1::-1] - a[1::-1])) - b[2])))


def test_least_squares_recovers_known_weights():
    rng = np.random.default_rng(3)
    h = 60
    Q = rng.uniform(0, np.pi, (h, 2))
    d = rng.uniform(0.2, 3.0, h)
    w_true = np.array([0.17, 0.23])  # the paper's Fig. 9 values
    gamma = d + Q @ w_true
    np.testing.assert_allclose(fit_weights_lstsq(Q, d, gamma), w_true, rtol=1e-12)
    noisy = gamma + rng.normal(0, 0.01, h)
    w = fit_weights_lstsq(Q, d, noisy)
    np.testing.assert_allclose(
        w, np.linalg.solve(Q.T @ Q, Q.T @ (noisy - d)), rtol=1e-10
    )  # the normal equations
    assert np.all(np.abs(w - w_true) < 0.02)
    assert r_squared(edge_cost(Q, d, np.clip(w, 0, None)), noisy) > 0.99
    with pytest.raises(ValueError, match="shape"):
        fit_weights_lstsq(Q[:, :1], d, gamma)
    with pytest.raises(ValueError, match="gamma_measured"):
        fit_weights_lstsq(Q, d, gamma[:-1])


def test_edge_features_of_a_simple_edge():
    Q, d = edge_features([0.5], [0.0], [[0.0, 0.0]], [[3.0, 4.0]], [0.0])
    assert d[0] == pytest.approx(5.0)
    np.testing.assert_allclose(Q[0], [0.5, math.atan2(4, 3)])
    with pytest.raises(ValueError, match="w must be"):
        edge_cost(Q, d, [-0.1, 0.1])


def _segments_of(p):
    return np.stack([p.poses[:-1, :2], p.poses[1:, :2]], axis=1)


def test_revision_avoids_a_blocking_obstacle_or_reports_infeasible(graphs):
    sc, ws, obs, vg, og = graphs["office"]
    r = sc.robot_radius
    p0 = T.RegionTrees(og).path("p1", 0, "d1", 0)
    assert p0 is not None
    # block the passage above the central table (x ≈ 2.0..3.1, between the table and the wall at y ≈ 2.8)
    blocker = Squircle((2.56, 2.45), (0.7, 0.5), 0.0, 0.5)
    inflated = blocker.inflated(r)
    s0 = _segments_of(p0)
    assert np.any(
        shapely.intersects(Polygon(inflated.boundary(256)).buffer(T.SAFETY_BUFFER), shapely.linestrings(s0))
    ), "the old path used that passage"
    rev = T.revise(vg, inflated.boundary(256))
    assert len(rev.added_vertices) > 0 and rev.removed_edges > 0
    og2 = _oriented(rev.graph)
    p1 = T.RegionTrees(og2).path("p1", 0, "d1", 0)
    assert p1 is not None, "an alternative passage exists (above the table)"
    s = _segments_of(p1)
    assert _min_clearance(ws, [*obs, inflated], s[:, 0], s[:, 1]).min() >= T.SAFETY_BUFFER
    assert p1.cost > p0.cost - 1e-9
    # agreement with a from-scratch graph on the new geometry: the same pairs are feasible
    fs = T.free_space_of_squircles(ws, [*obs, inflated])
    fresh = _oriented(T.build_visibility_graph(fs, {k: v.center for k, v in sc.regions.items()}))
    assert T.RegionTrees(og2).infeasible_regions() == T.RegionTrees(fresh).infeasible_regions() == []
    # now close the only door of d1's room (between the wall end at x ≈ 5.85 and the box at x = 6.77)
    door = Squircle((6.3, 1.1), (1.1, 0.25), 0.0, 0.9).inflated(r)
    rev2 = T.revise(rev.graph, door.boundary(256))
    rt2 = T.RegionTrees(_oriented(rev2.graph))
    bad = rt2.infeasible_regions()
    assert {(a, "d1") for a in sc.regions if a != "d1"} <= set(bad)
    assert {("d1", a) for a in sc.regions if a != "d1"} <= set(bad)
    assert all("d1" in pair for pair in bad)


def test_tree_costs_plug_into_the_navigation_map(graphs):
    sc, *_, og = graphs["cluttered"]
    rt = T.RegionTrees(og)
    nav = NavigationMap(
        {k: v.center for k, v in sc.regions.items()},
        start=(*sc.regions["d1"].center, 0.0),
        n_orientations=8,
        cost=rt.edge_cost_function(),
    )
    a, b = nav.node("d1", 0.0), nav.node("d3", math.pi / 2)
    assert nav.graph[a][b]["weight"] == pytest.approx(rt.cost("d1", 0, "d3", 2))
    assert nav.graph[a][b]["weight"] >= np.linalg.norm(
        np.subtract(sc.regions["d1"].center, sc.regions["d3"].center)
    )
    # the start node sits on region d1: it gets the same out-edges
    assert nav.graph[nav.start][b]["weight"] == pytest.approx(nav.graph[a][b]["weight"])


def test_a_passage_narrower_than_the_vertex_offset_gets_vertices():
    """A wall from the top leaves a 0.39 m gap at the bottom: open at buffer + margin (8 cm), shut at
    buffer + offset, so no corner lies in it; bridge_passages must place vertices there (cluttered,
    estimate mode, seed 0 stopped on this: the two sides met only through a region vertex)."""
    ws = Squircle((1.5, 1.0), (3.0, 2.0), 0.0, 0.99)
    wall = Squircle((1.5, 1.295), (0.3, 1.81), 0.0, 0.9)  # bottom face at y = 0.39, crosses the top
    fs = T.free_space_of_squircles(ws, [wall])
    regions = {"a": (0.5, 1.0), "b": (2.5, 1.0)}
    # the premise: the corners alone see no way through (two components, one per side)
    corners = T.corner_vertices(fs)
    pts = np.concatenate([np.array(list(regions.values())), corners])
    i, j = np.triu_indices(len(pts), 1)
    seen = T.segments_free(fs, pts[i], pts[j])
    g = nx.Graph([(a, b) for a, b, s in zip(i, j, seen, strict=True) if s and a >= 2 and b >= 2])
    g.add_nodes_from(range(2, len(pts)))
    assert nx.number_connected_components(g) == 2
    vg = T.build_visibility_graph(fs, regions)
    assert len(vg.points) > len(pts)
    path = T.RegionTrees(_oriented(vg)).path("a", 0, "b", 0)
    assert path is not None
    s = _segments_of(path)
    assert np.all(T.segments_free(fs, s[:, 0], s[:, 1]))
    assert _min_clearance(ws, [wall], s[:, 0], s[:, 1]).min() >= T.SAFETY_BUFFER
    assert np.min(path.poses[:, 1]) < 0.25  # it goes under the wall (bottom face at y = 0.39)
    # the same through a local revision: the wall added to an empty world
    empty = T.build_visibility_graph(T.free_space_of_squircles(ws, []), regions)
    rev = T.revise(empty, wall.boundary(256))
    assert T.RegionTrees(_oriented(rev.graph)).path("a", 0, "b", 0) is not None


@pytest.mark.parametrize("name", ["office", "cluttered"])
def test_core_disc_rejection_gives_shapely_s_answers(graphs, name):
    """segments_free rejects segments that enter a disc inside an obstacle before asking shapely: on 4,000
    random segments its answers equal shapely's covers on the checked free space, and the discs decide a good
    share."""
    sc, ws, obs, vg, _ = graphs[name]
    fs = vg.free_space
    rng = np.random.default_rng(5)
    lo, hi = np.asarray(ws.center) - np.asarray(ws.half), np.asarray(ws.center) + np.asarray(ws.half)
    a, b = rng.uniform(lo, hi, (4000, 2)), rng.uniform(lo, hi, (4000, 2))
    b[:2000] = a[:2000] + rng.normal(0.0, 0.3, (2000, 2))  # short ones too, many of them free
    ref = np.asarray(shapely.covers(fs.check, shapely.linestrings(np.stack([a, b], axis=1))), bool)
    got = T.segments_free(fs, a, b)
    np.testing.assert_array_equal(got, ref)
    cored = T._enters_a_core(fs, a, b)
    assert len(fs.core_radii) == len(obs) and np.all(fs.core_radii > 0)
    assert 0.2 < cored.mean() and not np.any(cored & ref) and ref.sum() > 200


def test_path_from_a_point_off_the_graph_is_the_cheapest_visible_entry(graphs):
    """RegionTrees.path_from_point (the mission's re-entry when no waypoint of the path is in sight) against a
    forward multi-source Dijkstra from every candidate entry node: min ‖q − q_u‖ + cost-to-go."""
    *_, vg, og = graphs["office"]
    trees = T.RegionTrees(og)
    rng = np.random.default_rng(3)
    q = np.array([4.3, 0.7])
    b, kb = "d1", 0
    target = og.node_id(og.arrival(b, kb))
    for _ in range(3):
        visible = rng.random(len(vg.points)) < 0.05
        p = trees.path_from_point(q, visible, b, kb)
        cand = [i for i in range(og.n_nodes) if og.node(i)[0] == "via" and visible[og.vertex(og.node(i))]]
        dist, _ = og.shortest(cand)
        ref = np.linalg.norm(og._poses[cand, :2] - q, axis=1) + dist[:, target]
        assert p is not None and p.cost == pytest.approx(ref.min(), rel=1e-12)
        assert p.nodes[0][0] == "via" and visible[og.vertex(p.nodes[0])] and p.nodes[-1] == og.node(target)
        along = sum(og.graph[u][v]["weight"] for u, v in zip(p.nodes[:-1], p.nodes[1:], strict=True))
        assert p.cost == pytest.approx(np.linalg.norm(p.poses[0, :2] - q) + along, rel=1e-12)
    assert trees.path_from_point(q, np.zeros(len(vg.points), bool), b, kb) is None
    with pytest.raises(ValueError, match="one flag per vertex"):
        trees.path_from_point(q, np.ones(3, bool), b, kb)


BOX_ROOM = Squircle((2.0, 1.5), (4.0, 3.0), 0.0, 0.99)
BOX = Squircle((2.0, 1.5), (0.3, 2.0), 0.0, 0.9)  # its left face at x = 1.85


def test_a_centre_inside_the_buffer_gets_one_edge_out_of_it():
    """A region centre 3 cm from an obstacle (inside the 0.15 m buffer; the robot's start by a wall) gets one
    edge, to a new vertex of the checked free space along a segment that crosses nothing, and a tree path
    on from there whose other edges keep the buffer; a centre inside the obstacle gets none. Without it the
    start had no edge and a mission no plan at t = 0 (2026-12-25)."""
    fs = T.free_space_of_squircles(BOX_ROOM, [BOX])
    vg = T.build_visibility_graph(fs, {"s": (1.82, 1.5), "r0": (3.2, 1.5), "in": (2.0, 1.5)})
    (nb,) = np.flatnonzero(vg.adjacency[0])
    assert nb >= vg.n_regions and T.points_free(fs, vg.points[nb])[0]
    first = LineString([vg.points[0], vg.points[nb]])
    assert not first.intersects(Polygon(BOX.boundary(DENSE))) and first.length <= 2 * (fs.buffer + fs.offset)
    assert not vg.adjacency[2].any()
    path = T.region_path(_oriented(vg), "s", "r0", 0.0, 0.0)
    assert path is not None and np.allclose(path.poses[1, :2], vg.points[nb])
    s = _segments_of(path)
    assert _min_clearance(BOX_ROOM, [BOX], s[1:, 0], s[1:, 1]).min() >= T.SAFETY_BUFFER


def test_a_revision_that_puts_a_centre_inside_the_buffer_leads_it_out():
    """The same through :func:`revise`: the box discovered next to a region that had edges everywhere."""
    fs = T.free_space_of_squircles(BOX_ROOM, [])
    vg = T.build_visibility_graph(fs, {"s": (1.82, 1.5), "r0": (3.2, 1.5)})
    assert vg.adjacency[0, 1]
    g = T.revise(vg, BOX.boundary(256)).graph
    (nb,) = np.flatnonzero(g.adjacency[0])
    assert nb >= g.n_regions and T.points_free(g.free_space, g.points[nb])[0]
    assert T.region_path(_oriented(g), "s", "r0", 0.0, 0.0) is not None


def test_moving_a_region_gives_the_graph_built_with_it_there(graphs):
    """move_region against a graph built from scratch with the region at its new place (office: p1 moved to
    a free point with room round it, then into the buffer of the wall above p1's room)."""
    sc, ws, obs, vg, og = graphs["office"]
    regions = {k: v.center for k, v in sc.regions.items()}
    moved = T.move_region(vg, "p1", (1.5, 0.6))
    fresh = T.build_visibility_graph(vg.free_space, {**regions, "p1": (1.5, 0.6)})
    np.testing.assert_array_equal(moved.points, fresh.points)
    np.testing.assert_array_equal(moved.adjacency, fresh.adjacency)
    assert moved.adjacency[0].sum() > 3
    near = T.move_region(vg, "p1", (0.45, 1.25))  # 5 cm under office's wall 19 (inflated)
    assert not T.points_free(vg.free_space, [0.45, 1.25])[0]
    assert len(near.points) == len(vg.points) + 1 and np.flatnonzero(near.adjacency[0]) == [len(vg.points)]
