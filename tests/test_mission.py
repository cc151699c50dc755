"""The hybrid online mission (htjax run): tasks completed without collisions, traces checked by the LTL
evaluator, contingent events served first, one compilation for every scenario, clear errors."""

import dataclasses
import json

import numpy as np
import pytest
from conftest import check_mission

from htjax import mission as M
from htjax.planning.ltl_eval import satisfies
from htjax.scenario import Event, load_scenario


@pytest.fixture(scope="module")
def hardware_run():
    return M.run_mission("hardware", config=M.MissionConfig(max_time=200.0))


def _letters(regions):
    return [frozenset({r}) for r in regions]


def test_hardware_mission_completes_safely(hardware_run):
    m = hardware_run.metrics
    assert m["finished"] and m["task_satisfied"], m
    assert m["collisions"] == 0 and m["min_clearance_m"] > 0
    # the trace, checked again here from the raw visits by the direct LTL evaluator
    trace = [r for _, r in hardware_run.visits]
    assert trace == m["trace"]
    assert satisfies(m["task"], _letters(trace), _letters(trace[-1:]))
    assert not satisfies(m["task"], _letters(trace[:-1]), _letters(trace[-2:-1]))  # the last visit mattered
    # the trajectory is continuous and sampled at dt; distance is its length
    steps = np.hypot(*np.diff(hardware_run.poses[:, :2], axis=0).T)
    assert steps.max() <= 1.0 * 0.05 + 1e-9  # v_max · dt
    assert m["distance_m"] == pytest.approx(steps.sum())
    assert m["execution_s"] == pytest.approx(hardware_run.times[-1])
    # obstacles near the path were discovered, and every discovery is logged with its cost
    assert 0 < m["known_obstacles"] <= m["true_obstacles"]
    assert all(u["world_s"] >= 0 and u["plan_s"] >= 0 for u in hardware_run.updates)
    kinds = [e["kind"] for e in hardware_run.events]
    assert (m["stalls"], m["straight_segments"]) == (kinds.count("stall"), kinds.count("straight segment"))
    assert m["straight_segments"] <= m["stalls"] // 2  # the fallback comes at a segment's second stall
    json.dumps(m)  # JSON-ready


def test_contingent_task_is_served_first():
    sc = load_scenario("hardware")
    sc = dataclasses.replace(sc, events=(Event(4.0, "F d3"),))
    res = M.run_mission(sc, config=M.MissionConfig(max_time=200.0))
    change = [p for p in res.plan_changes if p["reason"].startswith("contingent")]
    assert len(change) == 1 and change[0]["time"] == pytest.approx(4.0)
    assert change[0]["prefix"][1][0] == "d3"  # the next target after the event is the urgent region
    after = [r for t, r in res.visits if t > 4.0]
    assert after and after[0] == "d3", res.visits
    m = res.metrics
    assert m["tasks"] == [sc.task, "F d3"] and m["task_satisfied"] and m["collisions"] == 0


# the 6 m x 3 m room of the small test scenarios below
ROOM = """
workspace: {center: [3.0, 1.5], size: [6.0, 3.0], theta: 0.0, s: 0.99}
robot_radius: 0.1
"""

BLOCKED = """
name: blocked
""" + ROOM + """start: [0.5, 1.3, 0.0]
obstacles:
  - {center: [3.0, 0.45], size: [0.2, 1.1], theta: 0.0, s: 0.99}   # wall from the bottom
  - {center: [3.0, 1.9], size: [0.2, 0.7], theta: 0.0, s: 0.99}    # a free-standing piece
  - {center: [3.0, 1.25], size: [0.3, 0.7], theta: 0.0, s: 0.9}    # blocks the lower gap
regions:
  b: {center: [5.5, 1.3], radius: 0.2, theta: 0.0}
task: "F b"
"""

POCKET = """
name: pocket
""" + ROOM + """start: [0.5, 1.3, 0.0]
obstacles:
  - {center: [5.35, 2.35], size: [3.0, 0.1], theta: -0.7853981633974483, s: 0.99}  # cuts off a corner
regions:
  a: {center: [2.0, 1.0], radius: 0.2, theta: 0.0}
  b: {center: [5.65, 2.65], radius: 0.2, theta: 0.0}
task: "F a & F b"
"""


NARROW = """
name: narrow
""" + ROOM + """start: [0.5, 1.5, 0.0]
obstacles:
  - {center: [3.0, 0.59], size: [0.2, 1.38], theta: 0.0, s: 0.99}   # wall from the bottom, up to y = 1.28
  - {center: [3.0, 2.41], size: [0.2, 1.38], theta: 0.0, s: 0.99}   # wall from the top, down to y = 1.72
regions:
  b: {center: [5.5, 1.5], radius: 0.2, theta: 0.0}
task: "F b"
"""


def _write(tmp_path, text, name):
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return str(path)


def test_a_blocked_passage_is_avoided_by_replanning(tmp_path):
    """The straight way to b runs through the lower gap, which an obstacle blocks that the robot only
    sees on approach: the revised trees send it through the upper gap, and it gets there."""
    res = M.run_mission(_write(tmp_path, BLOCKED, "blocked"), config=M.MissionConfig(max_time=120.0))
    m = res.metrics
    assert m["task_satisfied"] and m["collisions"] == 0, m
    x, y = res.poses[:, 0], res.poses[:, 1]
    k = int(np.argmax(x > 3.0))  # first crossing of the wall line
    assert y[k] > 2.2, f"crossed x = 3 at y = {y[k]:.2f}: not through the upper gap"
    assert m["known_obstacles"] == 3
    assert any(u["trees_s"] > 0 for u in res.updates)  # the trees were revised on discovery


def test_an_enclosed_region_is_reported_infeasible_and_the_robot_stops(tmp_path):
    """b lies behind a wall discovered on the way: the mission reports why no plan is left, and stops
    before touching anything."""
    res = M.run_mission(_write(tmp_path, POCKET, "pocket"), config=M.MissionConfig(max_time=120.0))
    m = res.metrics
    assert not m["task_satisfied"] and not m["finished"]
    assert "no accepting run" in m["failure"]
    assert m["collisions"] == 0 and m["min_clearance_m"] > 0.05
    assert m["execution_s"] < 60.0
    assert any("no plan" in p["reason"] for p in res.plan_changes)


def test_a_door_narrower_than_the_safety_buffers_is_passed_with_a_relaxed_buffer(tmp_path):
    """The only door is 0.44 m wide (0.24 m between the inflated walls): the trees' 0.15 m buffer shuts it,
    half of it does not. The mission relaxes the buffer instead of giving up, and goes through."""
    res = M.run_mission(_write(tmp_path, NARROW, "narrow"), config=M.MissionConfig(max_time=120.0))
    m = res.metrics
    assert m["task_satisfied"] and m["collisions"] == 0 and m["min_clearance_m"] > 0, m
    relaxed = [e for e in res.events if e["kind"] == "safety buffer relaxed"]
    assert relaxed and relaxed[0]["buffer"] == pytest.approx(0.075)
    x, y = res.poses[:, 0], res.poses[:, 1]
    k = int(np.argmax(x > 3.0))
    assert 1.28 < y[k] < 1.72, f"crossed x = 3 at y = {y[k]:.2f}"


def test_an_unreachable_region_at_the_start_is_a_clear_error(tmp_path):
    text = POCKET.replace("[5.65, 2.65]", "[5.77, 2.77]")  # too close to the corner for the safety buffer
    with pytest.raises(ValueError, match=r"no initial plan for task 'F a & F b': no accepting run"):
        M.run_mission(_write(tmp_path, text, "corner"), config=M.MissionConfig(max_time=10.0))


BY_A_WALL = """
name: by_a_wall
workspace: {center: [2.0, 1.5], size: [4.0, 3.0], theta: 0.0, s: 0.99}
robot_radius: 0.0
start: [1.82, 1.5, 0.0]   # 3 cm from the box's face: inside the trees' 0.15 m safety buffer
obstacles:
  - {center: [2.0, 1.5], size: [0.3, 2.0], theta: 0.0, s: 0.9}
regions:
  r0: {center: [3.2, 1.5], radius: 0.2, theta: 0.0}
task: "F r0"
"""


def test_a_robot_that_starts_next_to_an_obstacle_gets_a_plan(tmp_path):
    """A start inside the trees' safety buffer: the map's start node gets an edge out of the buffer
    (htjax.planning.trees.escape_regions), and the mission goes round the box to r0. Until 2026-12-25 the
    start had no edge and the mission stopped at t = 0 with "no accepting run" (in oracle and estimate
    mode alike)."""
    res = M.run_mission(_write(tmp_path, BY_A_WALL, "by_a_wall"), config=M.MissionConfig(max_time=120.0))
    check_mission(res)
    assert res.metrics["distance_m"] > 2.0  # round the box: r0 is 1.38 m away in a straight line


def test_the_start_vertex_follows_the_robot_until_it_reaches_a_region(tmp_path):
    """TreeNavigator.follow_start: re-plans before the first region search from the start vertex, so it moves
    with the robot. An obstacle found over where the robot started (an estimate grown over the start, as
    in a random world's mission on 2026-12-25) then leaves the start's costs finite; with the start left
    behind they are infinite, and the mission had no plan. Once a region is reached it no longer moves."""
    from htjax.shapes import Squircle

    sc = load_scenario(_write(tmp_path, BY_A_WALL, "by_a_wall"))
    target, pose = (3.2, 1.5, 0.0), (1.3, 1.5, 0.2)  # the robot has driven 0.5 m off the start
    over = Squircle((1.8, 1.5), (0.15, 0.3), 0.0, 0.9)  # over the start, overlapping the box
    world = sc.world.add_obstacle(over)
    costs = {}
    for follow in (True, False):
        nav = M.TreeNavigator(sc, M.MissionConfig(), sc.start)
        nav.reset(sc.world)
        if follow:
            assert nav.follow_start(pose) == pose
        nav.add_obstacles(world, [over])
        here = pose if follow else tuple(sc.start)
        costs[follow] = nav.cost_matrix(np.array([here, target]))[0, 1]
        assert (nav.path(pose, target) is not None) == follow
    assert np.isfinite(costs[True]) and costs[False] == np.inf
    nav.last = "r0"
    assert nav.follow_start(pose) is None


def test_tree_paths_from_anywhere_start_in_sight_and_never_loop_back():
    """TreeNavigator.path from poses off the tree (after a stall or a discovery): the first waypoint is in
    sight along a free segment of the known world (with the old fallback, 670 of 1,200 office queries from
    random poses were not), and a robot already at the target region goes straight for its pose (its tree
    path from itself is a loop)."""
    from htjax.cli_rollout import random_free_poses

    sc = load_scenario("office")
    nav = M.TreeNavigator(sc, M.MissionConfig(), sc.start)
    nav.reset(sc.world)
    targets = [(r.center[0], r.center[1], r.theta) for r in sc.regions.values()]
    for p in random_free_poses(sc.world, 40, seed=3):
        for t in targets:
            wps = nav.path(tuple(p), t)
            assert wps is not None
            seg = np.linspace(0, 1, 50)[:, None] * (wps[0, :2] - p[:2]) + p[:2]
            assert sc.world.is_free_np(seg).all(), (p, t, wps[0])
            np.testing.assert_allclose(wps[-1], t)
    for t in targets:
        here = (t[0] + 0.06, t[1] - 0.05, t[2] + 1.0)  # within 0.1 m of the region's centre
        np.testing.assert_array_equal(nav.path(here, t), np.asarray(t)[None, :])


def test_one_compilation_for_every_scenario_and_update(hardware_run):
    before = M.CONTROL_TRACES[0]
    M.run_mission("cluttered", config=M.MissionConfig(max_time=5.0))  # a new world, new obstacles, new plan
    M.run_mission("office", config=M.MissionConfig(max_time=5.0))
    assert M.CONTROL_TRACES[0] == before


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(task="F (d1"), r"col"),
        (dict(task="F nowhere"), r"no region: \['nowhere'\]"),
        (dict(config=M.MissionConfig(mode="psychic")),
         r"mode must be one of \('oracle', 'estimate'\), got mode='psychic'"),
        (dict(config=M.MissionConfig(tick=0.07)), r"tick must be a whole multiple of dt"),
        (dict(config=M.MissionConfig(cycles=-1)), r"cycles must be an integer ≥ 0, got cycles=-1"),
        (dict(config=M.MissionConfig(straight_fallback="yes")), r"straight_fallback must be True or False"),
    ],
)
def test_bad_input_is_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        M.run_mission("hardware", **kwargs)


def test_start_in_collision_is_rejected(tmp_path):
    import yaml

    from htjax.scenario import builtin_dir

    data = yaml.safe_load((builtin_dir() / "hardware.yaml").read_text())
    data["start"] = [1.2, 1.8, 0.0]  # inside an obstacle
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"start=\[1\.2, 1\.8, 0\.0\] is in collision"):
        M.run_mission(str(path))


@pytest.mark.slow
def test_quickstart_notebook_executes(hardware_run):
    """notebooks/quickstart.ipynb runs top to bottom (field, rollouts, plan, mission) and shows its figures;
    in this process (conftest.run_notebook), so it calls the kernels this module's tests compiled."""
    from pathlib import Path

    from conftest import run_notebook

    pytest.importorskip("nbformat")
    text, images = run_notebook(Path(__file__).resolve().parents[1] / "notebooks" / "quickstart.ipynb")
    assert images >= 3
    assert "'task_satisfied': True" in text and "collisions: 0" in text


# The mission matrix of issue 8: every built-in scenario completes its task without collisions, seeds 0–4
# (seed k > 0 jitters the start). Estimate mode runs on `hardware` here; `office` and `cluttered` in estimate
# mode are the matrix of tests/test_mission_estimate.py.
MATRIX = ([("hardware", mode, seed) for mode in ("oracle", "estimate") for seed in range(5)]
          + [(name, "oracle", seed) for name in ("office", "cluttered") for seed in range(5)])


@pytest.mark.slow
@pytest.mark.parametrize("name, mode, seed", MATRIX)
def test_mission_matrix(name, mode, seed):
    check_mission(M.run_mission(name, config=M.MissionConfig(mode=mode, seed=seed, max_time=400.0)))


def test_cli_run_writes_metrics_figure_and_animation(tmp_path, capsys, hardware_run):
    from htjax.cli import main
    from htjax.cli_run import METRIC_KEYS

    js, png, gif = tmp_path / "m.json", tmp_path / "m.png", tmp_path / "m.gif"
    rc = main(["run", "hardware", "--quiet", "--max-time", "60", "--json", str(js), "--out", str(png),
               "--animate", str(gif)])
    assert rc == 0
    m = json.loads(js.read_text())
    assert set(METRIC_KEYS) <= set(m) and m["task_satisfied"] is True and m["collisions"] == 0
    assert png.stat().st_size > 10_000 and gif.stat().st_size > 10_000
    out = capsys.readouterr().out
    assert f"metrics: {js}" in out and f"figure: {png}" in out
    assert main(["run", "hardware", "--quiet", "--task", "F (d1"]) == 2
    assert "htjax run: error:" in capsys.readouterr().err


def test_stall_detection_catches_a_robot_still_or_circling_and_nothing_else():
    """mission.stalled on synthetic 5-s histories (0.1 s ticks): a robot that stands, or spins on a 3 cm
    loop 0.45 m from the goal (office estimate seed 2's failure), is stalled; one driving on, turning in
    place at the goal, or circling in towards the goal is not."""
    cfg = M.MissionConfig()
    goal = (6.3, 0.5, 0.0)
    t = np.arange(51) * 0.1

    def hist(xy, th):
        return [(float(a), np.array([x, y, h])) for a, (x, y), h in zip(t, xy, th, strict=True)]

    spin = 2.0 * t
    c = np.array([6.0, 0.86])
    loop = c + 0.03 * np.stack([np.cos(spin), np.sin(spin)], 1)
    assert M.stalled(hist(np.broadcast_to(c, (51, 2)), np.zeros(51)), goal, cfg)  # standing still
    assert M.stalled(hist(loop, spin), goal, cfg)  # circling on the spot
    assert not M.stalled(hist(loop, spin)[:40], goal, cfg)  # not for a full window yet
    drive = c + np.outer(t, [0.1, 0.0])
    assert not M.stalled(hist(drive, np.zeros(51)), goal, cfg)  # moving on (0.5 m in 5 s)
    at_goal = np.broadcast_to(np.array(goal[:2]) + 0.03, (51, 2))
    assert not M.stalled(hist(at_goal, spin), goal, cfg)  # turning in place within 2 pos_tol of the goal
    unit = (np.array(goal[:2]) - c) / np.linalg.norm(np.array(goal[:2]) - c)
    inward = c + np.outer(0.01 * t, unit) + 0.015 * np.stack([np.cos(spin), np.sin(spin)], 1)  # 5 cm closer
    assert max(np.linalg.norm(inward - inward[0], axis=1)) < cfg.stall_radius
    assert not M.stalled(hist(inward, spin), goal, cfg)  # circling but closing in on the goal


def test_straight_segment_fallback_drives_only_a_clear_segment(hardware_run):
    """The fallback after a second stall on a segment (_Mission._drive_line): it is taken only when the
    straight segment to the current waypoint is free in the known world and clear of the last scan's hits,
    and the controller then drives that segment (within 1 cm of it) to the waypoint."""
    import jax.numpy as jnp

    sc = load_scenario("hardware")
    cfg = M.MissionConfig().check()
    m = M._Mission(sc, sc.task, cfg, M.default_navigator(sc, cfg), M.default_perception(sc, cfg), None)
    m.pose = M.start_pose(sc, cfg)
    m.hits = jnp.full((int(round(360.0 / cfg.lidar_resolution_deg)), 2), 1e6)
    m.hit_clearance = jnp.asarray(sc.robot_radius, jnp.float64)
    m.synthesise()  # the known world holds no obstacle yet: every segment inside the workspace is free
    a, wp = m.pose.copy(), m.path[0].copy()
    assert m._segment_clear(a[:2], wp[:2])
    mid = 0.5 * (a[:2] + wp[:2])
    assert not m._segment_clear(a[:2], wp[:2] + 20.0 * (wp[:2] - a[:2]))  # leaves the workspace
    m.hits = m.hits.at[0].set(jnp.asarray(mid + [0.0, 0.05]))  # a measured point 5 cm off the segment
    assert not m._segment_clear(a[:2], wp[:2]) and not m._drive_line() and not m.line
    m.hits = m.hits.at[0].set(1e6)
    c = np.asarray(sc.obstacles[0].center)
    across = (c - [0.4, 0.0], c + [0.4, 0.0])  # through the first obstacle's centre
    assert m._segment_clear(*across)  # not known yet
    known, m.known = m.known, m.true_world
    assert not m._segment_clear(*across)
    m.known = known
    assert m._drive_line() and m.line and m.events[-1]["kind"] == "straight segment"
    np.testing.assert_array_equal(m.path, wp[None, :])
    pose, _, out = M._control_steps(m.robot, m.known, m.true_world, m.bounds, m.wps, m.index, jnp.asarray(a),
                                    cfg.dt, m.hits, m.hit_clearance, jnp.asarray(True), 400)
    q = np.asarray(out[0])[:, :2]
    u = (wp[:2] - a[:2]) / np.linalg.norm(wp[:2] - a[:2])
    off = np.abs((q - a[:2]) @ np.array([-u[1], u[0]]))
    assert off.max() < 0.01 and np.linalg.norm(np.asarray(pose)[:2] - wp[:2]) < 0.01, (off.max(), pose, wp)


def test_a_third_stall_marks_infeasible_the_edges_that_failed():
    """At a segment's max_stalls-th stall the map edges to the target are marked infeasible from every
    orientation of the region last left; to the target's every orientation when the robot stalled on the way,
    to the target node only when it stalled within approach_radius of it (its heading failed), so that the
    re-plan can take the same region at another heading."""
    import jax.numpy as jnp

    sc = load_scenario("hardware")
    cfg = M.MissionConfig().check()

    def stall_at(offset: float):
        m = M._Mission(sc, sc.task, cfg, M.default_navigator(sc, cfg), M.default_perception(sc, cfg), None)
        m.pose = M.start_pose(sc, cfg)
        m.hits = jnp.full((int(round(360.0 / cfg.lidar_resolution_deg)), 2), 1e6)
        m.hit_clearance = jnp.asarray(sc.robot_radius, jnp.float64)
        m.synthesise()
        m.state, m.queue_tags = m.queue.pop(0), m.queue_tags[1:]  # as if at the first region: 8 orientations
        source, target = m.state[0], m.queue[0][0]
        graph, nodes = m.planner.nav.graph, m.planner.nav.nodes
        assert len(nodes(source.region)) == cfg.n_orientations
        edges = lambda b: sum(graph.has_edge(x, y) for x in nodes(source.region) for y in nodes(b))  # noqa: E731
        before = (edges(target), edges(target.region))
        assert before[0] > 0 and before[1] > before[0]
        goal = np.asarray(m._region_pose(target))
        m.pose = np.array([goal[0] + offset, goal[1], goal[2]])
        m.t = 50.0
        m._history = [(m.t - 5.0 + 0.1 * k, m.pose.copy()) for k in range(50)]  # standing still for 5 s
        m.segment_retries = cfg.max_stalls - 1
        m._check_target()
        assert m.events[-1]["kind"] == "stall" and m.plan_changes[-1]["reason"].startswith("stalled")
        return before, (edges(target), edges(target.region))

    (node0, region0), (node1, region1) = stall_at(0.3)  # on the final approach: that heading only
    assert node1 == 0 and region1 == region0 - node0
    _, (node1, region1) = stall_at(1.0)  # on the way: the whole region
    assert node1 == 0 and region1 == 0
