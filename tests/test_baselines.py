"""Baselines of Table 1 (issue 9): the OMPL RRT* navigator plans collision-free oriented waypoint paths on
the known world and re-plans around new obstacles; a clear error without OMPL; the table's row schema."""

import builtins
import math

import numpy as np
import pytest
from conftest import benchmark_module

from htjax import mission as M
from htjax.shapes import Squircle
from htjax.world import World

WS = Squircle((2.0, 2.0), (4.0, 4.0), 0.0, 0.99)
WALL = Squircle((2.0, 2.0), (0.5, 2.6), 0.0, 0.9)  # across the straight line y = 2
START, GOAL = (0.6, 2.0, 0.0), (3.4, 2.0, 0.0)


@pytest.fixture(scope="module")
def nav_runs():
    """One navigator: a path in the empty world, then the same query after WALL became known."""
    pytest.importorskip("ompl")
    from htjax.planning.rrtstar import RRTStarNavigator

    empty = World.build(WS, [], 0.1, capacity=4)
    walled = empty.add_obstacle(WALL)
    nav = RRTStarNavigator(time_budget=0.5, cost_budget=0.3, seed=3)
    nav.reset(empty)
    first = nav.path(START, GOAL)
    dense_first = nav._current[1].copy()
    cost_empty = nav.cost(START, (*GOAL[:2], math.pi / 2))
    nav.add_obstacles(walled, [WALL])
    second = nav.path(START, GOAL)
    dense_second = nav._current[1].copy()
    cost_walled = nav.cost(START, (*GOAL[:2], math.pi / 2))
    n_log = len(nav.log)
    cost_again = nav.cost(START, GOAL)
    return dict(nav=nav, empty=empty, walled=walled, first=first, second=second, dense_first=dense_first,
                dense_second=dense_second, cost_empty=cost_empty, cost_walled=cost_walled, n_log=n_log,
                cost_again=cost_again)


def test_rrtstar_path_is_collision_free_oriented_waypoints(nav_runs):
    for wps, dense, world in ((nav_runs["first"], nav_runs["dense_first"], nav_runs["empty"]),
                              (nav_runs["second"], nav_runs["dense_second"], nav_runs["walled"])):
        assert wps is not None and wps.ndim == 2 and wps.shape[1] == 3
        np.testing.assert_allclose(wps[-1], GOAL, atol=1e-9)  # the last row is the target pose
        # the whole planned curve (2 cm states), not only the waypoints, is free in the inflated world
        assert np.all(world.is_free_np(dense[:, :2])) and np.all(world.is_free_np(wps[:, :2]))
        np.testing.assert_allclose(dense[0, :2], START[:2], atol=1e-6)
        gaps = np.hypot(*np.diff(np.vstack([START, wps])[:, :2], axis=0).T)
        # waypoints every `spacing` (0.3 m) of arc length, on 2 cm states (a chord is shorter); the last gap
        # < 1.5×
        assert np.all(gaps[:-1] < 0.3 + 0.025) and gaps[-1] < 0.45 + 0.025
        # headings of the inner waypoints: the direction of travel towards the next one (within a curve's
        # turn)
        d = np.diff(wps[:, :2], axis=0)
        turn = np.abs((np.arctan2(d[:, 1], d[:, 0]) - wps[:-1, 2] + np.pi) % (2 * np.pi) - np.pi)
        assert np.median(turn) < 0.5


def test_rrtstar_replans_around_a_new_obstacle(nav_runs):
    first, dense_first = nav_runs["first"], nav_runs["dense_first"]
    # in the empty world the direct (straight) curve is valid: ~ the chord
    assert abs(_length(dense_first) - 2.8) < 1e-6
    assert not np.all(nav_runs["walled"].is_free_np(dense_first[:, :2]))  # the wall blocks the old path
    dense = nav_runs["dense_second"]
    assert _length(dense) > 2.8 + 0.5  # it goes round the wall (1.4 m tall once inflated)
    assert np.max(np.abs(dense[:, 1] - 2.0)) > 1.4
    assert [e["outcome"] for e in nav_runs["nav"].log][:2] == ["direct", "direct"]
    assert "rrtstar" in [e["outcome"] for e in nav_runs["nav"].log]
    assert first.shape[0] < nav_runs["second"].shape[0]


def test_rrtstar_costs_follow_the_known_map(nav_runs):
    w = nav_runs["nav"].w
    assert nav_runs["cost_empty"] == pytest.approx(2.8 + w * math.pi / 2, abs=1e-6)  # chord + w|Δθ|
    assert nav_runs["cost_walled"] > nav_runs["cost_empty"] + 0.5  # re-costed round the wall
    # cached per position pair: another heading costs only the turning term, without a new OMPL query
    assert nav_runs["cost_again"] == pytest.approx(nav_runs["cost_walled"] - w * math.pi / 2)
    assert len(nav_runs["nav"].log) == nav_runs["n_log"]


def test_rrtstar_keeps_a_path_that_stays_valid(nav_runs):
    pytest.importorskip("ompl")
    from htjax.planning.rrtstar import RRTStarNavigator

    nav = RRTStarNavigator(time_budget=0.3)
    far = Squircle((3.5, 3.6), (0.3, 0.3), 0.0, 0.5)
    nav.reset(nav_runs["walled"])
    a = nav.path(START, GOAL)
    nav.add_obstacles(nav_runs["walled"].add_obstacle(far), [far])
    b = nav.path(START, GOAL)
    assert nav.log[-1]["outcome"] == "kept" and np.array_equal(a, b)


def test_rrtstar_bad_arguments():
    pytest.importorskip("ompl")
    from htjax.planning.rrtstar import RRTStarNavigator

    with pytest.raises(ValueError, match=r"space must be one of \('reedsshepp', 'dubins'\), got space='sst'"):
        RRTStarNavigator(space="sst")
    with pytest.raises(ValueError, match=r"time_budget must be a positive number, got time_budget=0"):
        RRTStarNavigator(time_budget=0)


def test_rrtstar_without_ompl_says_how_to_install(monkeypatch):
    real_import = builtins.__import__

    def no_ompl(name, *args, **kwargs):
        if name == "ompl" or name.startswith("ompl."):
            raise ImportError("No module named 'ompl'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ompl)
    from htjax.planning.rrtstar import RRTStarNavigator

    with pytest.raises(ValueError, match=r'pip install "htjax\[baselines\]"'):
        RRTStarNavigator()
    sc = M.load_scenario("hardware")
    with pytest.raises(ValueError, match=r'method="rrtstar" needs OMPL'):
        M.default_navigator(sc, M.MissionConfig(method="rrtstar"))
    assert isinstance(M.default_navigator(sc, M.MissionConfig(method="ohpf")), M.DirectNavigator)


def test_table_rows_and_summary():
    t1 = benchmark_module("table1")
    metrics = dict(task_satisfied=True, trace=["a"], distance_m=10.0, execution_s=50.0, planning_s=1.5,
                   replans=2, collisions=0, min_clearance_m=0.05, oscillation=0.4, finished=True,
                   known_obstacles=7, update_ms_median=12.0, failure=None)
    rows = [t1.row_from_metrics("ht", "cluttered", 0, metrics, 9.0),
            t1.row_from_metrics("ht", "cluttered", 1, dict(metrics, distance_m=12.0, oscillation=0.6), 9.0),
            t1.row_from_metrics("nf", "cluttered", 0, dict(metrics, distance_m=8.0, task_satisfied=True),
                                5.0),
            t1.row_from_metrics("rrtstar", "cluttered", 0, None, 1.0, failure='method="rrtstar" needs OMPL')]
    required = {"method", "planning_s", "execution_s", "distance_m", "adaptation", "oscillation",
                "collisions", "task_satisfied"}
    assert all(required <= set(r) for r in rows) and all(list(r) == list(t1.ROW_KEYS) for r in rows)
    assert [r["adaptation"] for r in rows] == [True, True, False, True]
    assert (
        rows[3]["task_satisfied"] is False and rows[3]["distance_m"] is None and "OMPL" in rows[3]["failure"]
    )
    s = {x["method"]: x for x in t1.summarise(rows)}
    assert s["ht"]["distance_m"] == "11.00 ± 1.00" and s["ht"]["satisfied"] == 2 and s["ht"]["runs"] == 2
    assert s["rrtstar"]["distance_m"] == "–" and s["rrtstar"]["satisfied"] == 0
    md = t1.markdown(t1.summarise(rows))
    assert md.count("\n") == 1 + 3 and "| cluttered | nf |" in md
    notes = t1.ht_versus(rows)
    assert any("HT vs nf" in n and "FARTHER" in n for n in notes)  # 10 m vs 8 m on seed 0: HT does not win
    assert any("HT vs rrtstar" in n and "no seed" in n for n in notes)


def _length(states):
    d = np.diff(states[:, :2], axis=0)
    return float(np.sum(np.hypot(d[:, 0], d[:, 1])))
