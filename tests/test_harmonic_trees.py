"""Harmonic trees on the JAX engine: oriented vertices, execution along a tree path, measured edge costs,
and the paper's Remark 3 measured (tree waypoints against one potential straight to the far region).

Both worlds are built with the same capacity (32), so the θ_Υ kernel and the rollout kernel compile once
for office and cluttered together.
"""

import math

import numpy as np
import pytest

import htjax
from htjax import harmonic_trees as H
from htjax.planning import trees as T

PAIRS = {"office": ("p2", "d2"), "cluttered": ("d3", "d2")}  # far regions, through narrow passages
N_STARTS = 4
STEPS = 350  # 35 s at 10 Hz; tree runs arrive in 12-19 s


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name, (a, b) in PAIRS.items():
        sc = htjax.load_scenario(name)
        world = sc.build_world(capacity=32)
        ht = H.build_harmonic_trees(world, sc.regions)
        starts = H.start_poses(sc.regions[a].center, sc.regions[a].theta, N_STARTS, seed=1)
        cmp = H.compare_with_direct(ht, a, b, starts, steps=STEPS)
        out[name] = (sc, ht, starts, cmp)
    return out


@pytest.mark.slow
def test_oriented_vertices_use_the_oriented_field(runs):
    """Q₁ of every arc is |wrap(θ_Υ(q_n) − θ_n)|, θ_Υ from htjax.oriented_field of the goal v_{n+1}."""
    sc, ht, _, cmp = runs["cluttered"]
    og, path = ht.oriented, cmp["path"]
    assert len(path.nodes) >= 3
    for src, dst in zip(path.nodes[:-1], path.nodes[1:], strict=True):
        a, b = np.asarray(og.pose(src)), np.asarray(og.pose(dst))
        ups = np.asarray(htjax.oriented_field(ht.world, b, a[None, :2]))[0]
        Q, d = og.arc_features(src, dst)
        assert Q[0] == pytest.approx(abs(T.wrap(math.atan2(ups[1], ups[0]) - a[2])), abs=1e-9)
        assert d == pytest.approx(np.linalg.norm(b[:2] - a[:2]))
    # the waypoints are the A* optimum and keep the buffer
    assert path.cost == pytest.approx(T.dijkstra_cost(og, path.nodes[0], path.nodes[-1]), rel=1e-12)
    segs = np.stack([path.poses[:-1, :2], path.poses[1:, :2]], axis=1)
    assert T.segment_clearance(ht.free_space, segs[:, 0], segs[:, 1]).min() >= T.SAFETY_BUFFER
    regions = r"\['d1', 'd2', 'd3', 'd4'\]"
    with pytest.raises(ValueError, match=rf"no region 'zz': the trees' regions are {regions}"):
        ht.path("d1", "zz")


@pytest.mark.slow
@pytest.mark.parametrize("name", list(PAIRS))
def test_execution_visits_the_waypoints_in_order(runs, name):
    sc, ht, starts, cmp = runs[name]
    res, path = cmp["result"], cmp["path"]
    m = res.metrics
    tree = slice(0, N_STARTS)
    assert not m["collided"].any()
    assert m["reached"][tree].sum() >= N_STARTS - 1, m["final_pos_err"][tree]
    wps = path.poses[1:]
    eps = 0.1 + 1e-9  # the switching radius ε of eq. (25)
    for i in np.flatnonzero(m["reached"][tree]):
        assert m["waypoint_index"][i] == len(wps) - 1
        d = np.linalg.norm(res.poses[i][:, None, :2] - wps[None, :, :2], axis=-1)  # (T, W)
        first = [int(np.argmax(d[:, k] < eps)) if np.any(d[:, k] < eps) else -1 for k in range(len(wps))]
        assert min(first) >= 0 and first == sorted(first), first  # every waypoint's ε-vicinity, in order
        assert abs(T.wrap(m["final_pose"][i, 2] - wps[-1, 2])) < 0.1
        assert m["path_length"][i] >= path.length - 0.1 - 0.05  # start offset ≤ 0.1 m, pos_tol 0.05 m


@pytest.mark.slow
@pytest.mark.parametrize("name", list(PAIRS))
def test_tree_waypoints_oscillate_less_and_reach_more(runs, name):
    *_, cmp = runs[name]
    assert cmp["oscillation_with_tree"] < cmp["oscillation_direct"], cmp
    assert cmp["reached_with_tree"] >= cmp["reached_direct"], cmp


def _length_claim(name):
    marks = []
    if name == "office":
        marks = pytest.mark.xfail(  # strict: a pass means the claim now holds here too (update this)
            strict=True,
            reason=(
                "measured (4 starts at p2, to d2, 35 s): with the tree 7.8 m, 0.77 reversals/m, 4/4 reached; "
                "the direct potential stalls after 1.0 m (0/4 reached, 5.0 m short, 15.9 reversals/m), so "
                "its shorter length is no benefit: 'not longer' only holds where the direct run gets "
                "somewhere (cluttered: 5.8 m with the tree against 6.7 m direct, 1/4 reached)"
            ),
        )
    return pytest.param(name, marks=marks)


@pytest.mark.slow
@pytest.mark.parametrize("name", [_length_claim(n) for n in PAIRS])
def test_tree_paths_are_not_longer_on_average(runs, name):
    *_, cmp = runs[name]
    assert cmp["length_with_tree"] <= cmp["length_direct"], cmp


@pytest.mark.slow
def test_measured_edge_costs_and_least_squares(runs):
    """Edges of several office trees driven at once; γ* ≥ d (nobody arrives faster than straight), the
    least-squares w fits at least as well as the initial one, and the trees are re-costed with it."""
    sc, ht, *_ = runs["office"]
    paths = [ht.path(a, b) for a, b in (("p2", "d2"), ("p1", "d3"), ("u1", "d1"))]
    arcs = H.tree_arcs(ht, paths)[:16]
    meas = H.measure_edges(ht, arcs, steps=250)
    ok = meas.ok
    assert ok.sum() >= 8, meas.gamma
    assert np.all(meas.gamma[ok] >= meas.d[ok] - 1e-9)
    before = ht.trees.cost("p2", 0, "d2", 2)
    fit = H.learn_weights(ht, meas)
    assert np.all(fit.w >= 0)
    q, d, g = meas.Q[ok], meas.d[ok], meas.gamma[ok]
    res_ls = np.sum((d + q @ fit.w_lstsq - g) ** 2)
    res_init = np.sum((d + q @ np.array([0.1, 0.1]) - g) ** 2)
    assert res_ls <= res_init + 1e-12
    after = ht.trees.cost("p2", 0, "d2", 2)
    assert math.isfinite(after) and (after != before or np.allclose(fit.w, [0.1, 0.1]))
    ht.recost([0.1, 0.1])


def test_tree_cli_validates_before_any_work(capsys):
    from htjax.cli import main

    assert main(["tree", "office", "--from", "zz", "--to", "d1"]) == 2
    assert "--from 'zz': no such region in office" in capsys.readouterr().err
    assert main(["tree", "office", "--from", "d1", "--to", "d1"]) == 2
    assert main(["tree", "office", "--from", "p1", "--to", "d1", "--starts", "0"]) == 2


@pytest.mark.slow
def test_revision_in_the_engine_avoids_the_new_obstacle(runs):
    """An obstacle added above office's central table: the world gains it (same capacity: no recompilation
    of θ_Υ), the p1 → d1 tree path is re-searched around it, every pair stays feasible."""
    sc, ht, *_ = runs["office"]
    old = ht.path("p1", "d1")
    rep = H.revise_trees(ht, htjax.Squircle((2.56, 2.42), (0.4, 0.3), 0.0, 0.5))
    new = rep.trees
    assert new.world.n_obstacles == ht.world.n_obstacles + 1 and new.world.capacity == ht.world.capacity
    assert rep.newly_infeasible == [] and rep.revision.removed_edges > 0
    p = new.path("p1", "d1")
    assert p is not None and p.cost >= old.cost - 1e-9
    segs = np.stack([p.poses[:-1, :2], p.poses[1:, :2]], axis=1)
    assert T.segment_clearance(new.free_space, segs[:, 0], segs[:, 1]).min() >= T.SAFETY_BUFFER
    old_segs = np.stack([old.poses[:-1, :2], old.poses[1:, :2]], axis=1)
    assert (
        T.segment_clearance(new.free_space, old_segs[:, 0], old_segs[:, 1]).min() < T.SAFETY_BUFFER
    )  # it was blocked
