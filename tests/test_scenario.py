"""Scenario files: built-ins load and are valid; bad files give errors that name the field and value."""

import subprocess
import sys

import jax
import numpy as np
import pytest
import yaml

import htjax
from htjax.scenario import parse_scenario

BASE = {
    "workspace": {"center": [2.5, 2.5], "size": [5.0, 5.0], "theta": 0.0, "s": 0.99},
    "robot_radius": 0.1,
    "start": [0.5, 0.5, 0.0],
    "obstacles": [{"center": [2.5, 2.5], "size": [1.0, 0.5], "theta": 0.0, "s": 0.9}],
    "regions": {"a": {"center": [4.0, 4.0], "radius": 0.2, "theta": 0.0}},
    "task": "F a",
}


def test_builtins(scenarios):
    assert set(htjax.list_scenarios()) == {"office", "cluttered", "hardware"}
    office = scenarios["office"]
    assert len(office.obstacles) == 22 and office.robot_radius == 0.1
    assert set(office.regions) == {"p1", "p2", "d1", "d2", "d3", "u1"}
    assert office.start == pytest.approx((3.2, 0.4, np.pi))
    cl = scenarios["cluttered"]
    assert len(cl.obstacles) == 20 and cl.world.max_depth == 4
    hw = scenarios["hardware"]
    assert hw.robot_radius == 0.2 and len(hw.obstacles) == 8
    for sc in scenarios.values():
        for reg in sc.regions.values():
            assert sc.world.is_free_np(reg.center)


def test_build_world_applies_overrides_to_the_scenario_params(scenarios):
    office = scenarios["office"]
    w = office.build_world(K=50.0, capacity=40)
    assert float(w.K) == 50.0 and w.capacity == 40 and float(office.world.K) == 7.0
    assert w.n_obstacles == office.world.n_obstacles and float(w.lam) == float(office.world.lam)
    assert office.build_world().capacity == office.world.capacity


def test_params_recentre_reaches_the_world():
    """``params: {recentre: true}`` builds the world with World.build(recentre=True); the default is False."""
    data = yaml.safe_load(yaml.safe_dump(BASE))
    assert not bool(parse_scenario(data).world.recentre)
    data["params"] = {"recentre": True}
    assert bool(parse_scenario(data).world.recentre)


def test_rollout_overrides_change_values_not_shapes(scenarios):
    """office.yaml's ``rollout: {K: 30}``: the world of single-potential rollouts differs from the scenario's
    only in K (so no rollout kernel is compiled again); a scenario without the section rolls out in its own
    world."""
    office = scenarios["office"]
    w, base = office.rollout_world, office.world
    assert office.rollout_params == {"K": 30.0} and float(w.K) == 30.0 and float(base.K) == 7.0
    shapes = lambda t: [(a.shape, a.dtype) for a in jax.tree_util.tree_leaves(t)]  # noqa: E731
    assert jax.tree_util.tree_structure(w) == jax.tree_util.tree_structure(base) and shapes(w) == shapes(base)
    assert scenarios["hardware"].rollout_world is scenarios["hardware"].world
    for bad, match in [
        ({"K": -1}, r"rollout\.K must be > 0\.0, got rollout\.K=-1"),
        ({"capacity": 40}, r"rollout\.capacity=40: rollouts keep the world's shapes"),
        ({"kk": 1}, r"unknown rollout\.kk"),
        ([30], r"rollout must be a mapping, got rollout=\[30\]"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_scenario({**BASE, "rollout": bad})
    few = parse_scenario({**BASE, "rollout": {"K": 0.5}})  # K ≤ N is caught where the world is built
    with pytest.raises(ValueError, match=r"rollout=\{'K': 0\.5\}: K must exceed the number of trees N=1"):
        few.rollout_world  # noqa: B018


def test_rollout_robot_settings(scenarios):
    """``rollout.robot``: make_robot's arguments for single-potential rollouts (office: the clearance barrier,
    α = 0.95); names and numbers are checked when the file is read, ranges when the robot is made; the
    scenario format's list of names is make_robot's."""
    import inspect

    from htjax.controller import make_robot
    from htjax.scenario import _ROBOT

    assert _ROBOT == tuple(inspect.signature(make_robot).parameters)
    office = scenarios["office"]
    assert office.rollout_robot_params == {"alignment": 0.95, "barrier_rate": 4.0}
    r = office.rollout_robot
    assert float(r.alignment) == 0.95 and float(r.barrier_rate) == 4.0 and float(r.k_v) == 1.0
    assert float(scenarios["hardware"].rollout_robot.barrier_rate) == 0.0  # no section: make_robot's defaults
    for bad, match in [
        ({"robot": {"speed": 1}}, r"unknown rollout\.robot\.speed"),
        ({"robot": {"alignment": "x"}}, r"rollout\.robot\.alignment must be a number, got .*alignment='x'"),
        ({"robot": [1]}, r"rollout\.robot must be a mapping of make_robot arguments, got .*robot=\[1\]"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_scenario({**BASE, "rollout": bad})
    far = parse_scenario({**BASE, "rollout": {"robot": {"alignment": 1.5}}})
    match = r"rollout\.robot=\{'alignment': 1\.5\}: .*alignment must lie in \[0, 1\]"
    with pytest.raises(ValueError, match=match):
        far.rollout_robot  # noqa: B018


@pytest.mark.parametrize(
    "path, value, match",
    [
        (("obstacles", 0, "size"), [0.0, 1.0], r"obstacles\[0\]\.size\[0\] must be > 0"),
        (("obstacles", 0, "s"), 1.0, r"obstacles\[0\]\.s must lie in \[0, 1\), got obstacles\[0\]\.s=1\.0"),
        (("start",), [2.5, 2.5, 0.0],
         r"start=\[2\.5, 2\.5, 0\.0\] is in collision: it lies inside obstacles\[0\]"),
        (("regions", "a", "center"), [9.0, 9.0],
         r"regions\.a\.center=\[9\.0, 9\.0\] is in collision: it lies outside"),
        (("regions", "a", "radius"), -1, r"regions\.a\.radius must be > 0"),
        (("robot_radius",), "big", r"robot_radius must be a number, got robot_radius='big'"),
        (("workspace", "center"), [1.0], r"workspace\.center must be a list of 2 numbers"),
        (("params",), {"recentre": 1}, r"params\.recentre must be true or false, got params\.recentre=1"),
        (("task",), "F (a", r"task='F \(a' is not LTL: malformed LTL formula at column"),  # it loaded
        (("task",), "F a & G !zz", r"task='F a & G !zz' names propositions that are no region: \['zz'\]"),
    ],
)
def test_bad_fields_are_named(path, value, match):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    d = data
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    with pytest.raises(ValueError, match=match):
        parse_scenario(data)


def test_events_are_validated_and_sorted(scenarios):
    assert [(e.time, e.task) for e in scenarios["office"].events] == [(78.6, "F u1")]
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["events"] = [{"time": 5, "task": "F a"}, {"time": 1.5, "task": "G F a"}]
    assert [e.time for e in parse_scenario(data).events] == [1.5, 5.0]
    for bad, match in [
        ([{"time": -1, "task": "F a"}], r"events\[0\]\.time must be ≥ 0"),
        ([{"time": 1, "task": "F zz"}],
         r"events\[0\]\.task='F zz' names propositions that are no region: \['zz'\]"),
        ([{"time": 1}], r"events\[0\] must be a mapping with exactly time and task"),
        ([{"time": 1, "task": "F (a"}], r"col"),
        ("soon", r"events must be a list"),
    ]:
        data["events"] = bad
        with pytest.raises(ValueError, match=match):
            parse_scenario(data)


def test_unknown_fields_and_missing_files(tmp_path):
    with pytest.raises(ValueError, match=r"unknown scenario field\(s\) \['obstacle'\]"):
        parse_scenario({**BASE, "obstacle": []})
    with pytest.raises(FileNotFoundError, match="no built-in scenario 'nope'"):
        htjax.load_scenario("nope")
    with pytest.raises(ValueError, match="is not a file"):  # a directory (it raised IsADirectoryError)
        htjax.load_scenario(tmp_path)
    p = tmp_path / "mine.yaml"
    p.write_text(yaml.safe_dump(BASE))
    sc = htjax.load_scenario(p)
    assert sc.name == "mine" and sc.world.n_obstacles == 1


def test_reading_a_scenario_does_not_import_jax():
    code = "import sys, htjax; htjax.load_scenario('office'); print('jax' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize(
    "name, n_walls, regions", [("one_wall", 1, {"low", "high"}), ("two_walls", 2, {"low", "far"})]
)
def test_benchmark_scenarios_load(name, n_walls, regions):
    """The diagnostic worlds under benchmarks/scenarios stay valid scenario files: their walls are children of
    the workspace (purged into the boundary), their regions lie in free space."""
    import pathlib

    from htjax.forest import WORKSPACE

    path = pathlib.Path(__file__).parents[1] / "benchmarks" / "scenarios" / f"{name}.yaml"
    sc = htjax.load_scenario(path)
    assert sc.world.n_obstacles == n_walls
    assert np.all(np.asarray(sc.world.parent)[:n_walls] == WORKSPACE)
    assert set(sc.regions) == regions
    assert all(sc.world.is_free_np(r.center) for r in sc.regions.values())


def test_a_scenario_world_first_used_inside_a_trace_is_concrete():
    """Scenario.world is built on first use and cached: built inside a jit trace it once held tracers (World
    .build's jnp operations were traced), and every later use raised a TracerArrayConversionError. It is now
    built concretely wherever it is first used."""
    import jax
    import jax.numpy as jnp

    import htjax.world  # noqa: F401  (float64 on before the trace, as any JAX module of htjax does)

    sc = htjax.load_scenario("hardware")
    total = jax.jit(lambda x: x + jnp.sum(sc.world.centers))(1.0)
    assert float(total) == pytest.approx(1.0 + float(np.sum(np.asarray(sc.world.centers))))
    assert isinstance(sc.world.active, jax.Array) and not isinstance(sc.world.active, jax.core.Tracer)
    assert 0.0 < float(htjax.potential(sc.world, (0.6, 4.6), [[1.0, 1.0]])[0]) < 1.0
