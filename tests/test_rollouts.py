"""Rollouts (SPEC §7): reach rates and collisions in each scenario, metrics, validation, sharding."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import facing_obstacles, random_worlds

from htjax.cli_rollout import random_free_poses
from htjax.controller import make_robot
from htjax.rollouts import rollout

# office's reach is below issue #3's 97% (engine limitation, issue #2: its wall faces map near infinity in the
# point world, and robots crawl along them). Measured 2026-12-18, 0 collisions each: 29/256 (11.3%) at the
# default K = N + 1 = 7, 191/256 (74.6%) at K = 50 (htjax.world.default_K says why 50 is not the default);
# 2026-12-21, with purge supports of uniform width (htjax.world.purge_supports): 32/256 (12.5%) and 243/256
# (94.9%).
# Tried 2026-12-21, not kept: Υ built from the chain-metric gradient instead of ∇φ (the direction of
# J⁻¹ ∇φ_P, J = ∂Φ_T/∂q, scaled to ‖∇φ‖: the pulled-back model flow that reaches the goal from 98.8% of the
# descents, htjax.descent mode="model"): 4/64 (6.3%) at K = 7 and 7/64 (10.9%) at K = 50, 0 collisions. The
# unicycle cannot track that flow through the valleys along the walls, where J's singular values differ ~1e4x.
# Measured 2026-12-23: at K = 50 the 12 robots that miss 200 s all start round the T wall (x 1.8–3.8 m, y
# 2.1–3.4 m) and reach in 205–325 s (all 256 within 400 s): they slide along the wall faces at 0.05 m/s, 80%
# of the time under 0.1 m/s, 59–77 reversals/m, the field across the face's valley ~90° off their heading,
# so the safety factor a(e) nearly stops them. A weaker safety factor (alignment α = 0.9 / 0.85 / 0.75)
# reaches 100 / 100 / 98.4% at K = 50 (12.5 → 10.9 / 41.8 / 28.5% at K = 7), 0 collisions, but only because
# the step guard holds robots on the walls (minimum clearance 1e-7 m, median 1.4 / 0.4 / 0 cm, against 0.8
# mm and 2.7 cm at α = 1): not kept.
# 2026-12-23, with the step guard's clearance barrier (htjax.controller; γ = 4 /s, m = 2 mm; off by default):
# office 12.5% at K = 7, 94.9% at K = 50 (α = 1); at K = 50 with α = 0.9, 256/256 (100%), 0 collisions, no
# clearance below the start's (5th percentile 5.6 mm): the ``office-K50`` case below. The default stays K = 7
# and α = 1 (htjax.world.default_K; missions along tree segments are slower at K = 50 or α = 0.9).
# Measured later on 2026-12-23 over all six regions' goal poses (256 starts, seed 0; office.yaml lists them):
# K = 7 reaches 7–100% (mean 44%), K = 30 91.8–100% (mean 98%), K = 50 65.6–100%, so office's rollouts now
# run at K = 30 (office.yaml's ``rollout`` section, Scenario.rollout_world, what htjax rollout uses): 95.3%
# here (seed 1, 0 collisions), 96.1% since the face slide came (the default path unchanged but for
# round-off, which a chaotic slide along a wall amplifies). The misses are slow, not stuck: with 400 s every
# robot reaches p1 and p2 (the last at 286 s and 311 s; seed 0, 0 collisions). With the barrier (γ = 4) and
# α = 0.9 / 0.95: 100% to p1, p2, d1 and d2 at K = 30, but d3 63.3 / 62.9% and u1 87.1 / 87.5% (K = 50,
# α = 0.9: d3 62.1%, u1 78.9%, d2 91.0%): the valley that leads to d3 along the tilted obstacle's face lies
# within 0.01 mm of it (the 5th-percentile clearance without the barrier), the field points straight into
# the face 6–14 cm out, and the barrier stops the robots 2 mm off it (0.5 mm: 71.9%). Hence the barrier's
# face slide (htjax.controller): at K = 30, α = 0.95, 100 / 100 / 100 / 100 / 91.0 / 100% (d3's misses stall
# at the tree's concave junction). Tried, not kept: turning the field's direction onto the barrier's
# admissible cone (n·û ≥ −min(1, γ (h − m)/v), û on the cone's edge on the side of the field's tangential
# part): d3 62.1 → 70.7% but p1 100 → 7.4%, p2 36.3%, d1 55.9% (K = 20, α = 0.9): the tangential part is
# noise where the field meets a face head-on.
# Later still: d3's misses crept along the face with the heading ~0.01 rad into it, so the barrier let them
# move ever less (v → 0 at the margin), or shuttled where φ's comparison along the face flipped from step to
# step. With the slide's lift (its direction tilted up to ~17° off the face below half its layer) and its
# latch (the side kept while on the same face), K = 30, α = 0.95: 100% at all six regions (seed 0), so
# office.yaml's rollout robot has the barrier and α = 0.95 (the ``office`` case); α = 1 with the barrier:
# 96.5 / 86.7 / 100 / 99.6 / 74.6 / 100%. ``office-plain``: α = 1 without the barrier, 96.1%.
# The reach test's floors where a case is not held to the 97% (issue #3's target holds for each scenario's own
# rollout settings): office with make_robot's defaults, measured 96.1%, is guarded against regressions only.
REACH_FLOOR = {"office-plain": 0.93}


@pytest.fixture(scope="module")
def hardware_run(scenarios):
    sc = scenarios["hardware"]
    reg = sc.regions["d1"]
    goal = np.array([*reg.center, reg.theta])
    poses = random_free_poses(sc.world, 256, seed=1)
    return sc.world, goal, poses, rollout(sc.world, goal, poses, steps=4000, dt=0.05)


def _check_reach(res, name, robot=None):
    m = res.metrics
    print(f"{name}: reached {m['reached'].mean():.3f}, collisions {m['collided'].sum()}, oscillation median "
          f"{np.median(m['oscillation']):.2f}/m, time to reach median "
          f"{np.nanmedian(m['time_to_reach']):.1f} s")
    assert m["collided"].sum() == 0
    if robot is not None and float(robot.barrier_rate) > 0:  # the barrier keeps its margin
        assert np.percentile(m["min_clearance"], 5) >= float(robot.barrier_margin) - 1e-9
    if name in REACH_FLOOR:
        assert m["reached"].mean() >= REACH_FLOOR[name], f"{name}: below the recorded floor (a regression)"
        return
    assert m["reached"].mean() >= 0.97


@pytest.mark.slow
def test_hardware_reach_and_no_collisions(hardware_run):
    _check_reach(hardware_run[3], "hardware")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["office", "office-plain", "cluttered"])
def test_reach_and_no_collisions(scenarios, name):
    """≥ 97% of 256 random free poses reach the first region's goal pose within 200 s, 0 collisions
    (issue #3).
    cluttered, measured 2026-12-18 (compact purge switch): 256/256, oscillation median 7.3 reversals/m; at its
    rollout K = 20 (cluttered.yaml, 2026-12-23): 256/256, 5.4 reversals/m.
    office: K = 30 and the clearance barrier with α = 0.95 (office.yaml's rollout section), as htjax rollout;
    ``office-plain``: the same world with make_robot's defaults (α = 1, no barrier): 96.1%, held to a
    floor."""
    sc = scenarios[name.split("-")[0]]
    world, robot = sc.rollout_world, sc.rollout_robot
    if name == "office-plain":
        robot = make_robot()
    reg = next(iter(sc.regions.values()))
    goal = np.array([*reg.center, reg.theta])
    # record=True, as hardware_run: the same kernels (the batch's slices, the compacted batch), not two more
    res = rollout(world, goal, random_free_poses(world, 256, seed=1), steps=4000, record=True, robot=robot)
    _check_reach(res, name, robot)


@pytest.mark.slow
def test_metrics_are_consistent_with_the_trajectories(hardware_run):
    world, goal, poses, res = hardware_run
    m = res.metrics
    seg = np.linalg.norm(np.diff(res.poses[:, :, :2], axis=1), axis=-1).sum(axis=1)
    np.testing.assert_allclose(m["path_length"], seg, rtol=1e-2, atol=1e-6)  # arcs vs chords
    assert np.all(world.is_free_np(res.poses[:, :, :2]))
    assert np.all(m["min_clearance"] > 0)
    r = m["reached"]
    assert np.all(m["final_pos_err"][r] < 0.05) and np.all(m["final_heading_err"][r] < 0.1)
    assert np.all((m["time_to_reach"][r] > 0) & (m["time_to_reach"][r] <= 200.0))
    np.testing.assert_array_equal(res.poses[:, 0], poses)
    assert np.all(m["oscillation"] >= 0)


def test_invalid_inputs_are_rejected_before_tracing(scenarios):
    sc = scenarios["hardware"]
    w, goal = sc.world, np.array([0.6, 4.6, 0.0])
    ok = np.array([[0.6, 0.6, 0.0]])
    cases = [
        (dict(initial_poses=[[9.0, 0.6, 0.0]]), r"initial_poses\[0\] = \(9.0, 0.6, 0.0\) lies outside the"),
        (dict(initial_poses=[[0.6, 0.6, 0.0], [2.6, 2.6, 0.0]]),
         r"initial_poses\[1\] = \(2.6, 2.6, 0.0\) is in collision"),
        (dict(initial_poses=[[0.6, np.nan, 0.0]]), r"initial_poses\[0\] must be finite"),
        (dict(initial_poses=np.zeros((0, 3))), r"initial_poses must hold at least one pose, got shape"),
        (dict(steps=0), r"steps must be a positive int, got steps=0"),
        (dict(dt=0.0), r"dt must be finite and > 0, got dt=0.0"),
        (dict(goal=[2.6, 2.6, 0.0]), r"goal\[0\] = \(2.6, 2.6, 0.0\) is not in free space"),
        (dict(goal=[1.0, 1.0]), r"goal must be a pose"),
    ]
    for kw, match in cases:
        args = dict(goal=goal, initial_poses=ok) | kw
        with pytest.raises(ValueError, match=match):
            rollout(w, args.pop("goal"), args.pop("initial_poses"), **args)


_SHARD_SCRIPT = textwrap.dedent("""
    import os, sys
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=4"
    import jax, numpy as np, htjax
    from htjax.cli_rollout import random_free_poses
    assert len(jax.local_devices()) == 4, jax.local_devices()
    sc = htjax.load_scenario("hardware")
    poses = random_free_poses(sc.world, 20, 3)
    a = htjax.rollout(sc.world, np.array([4.6, 4.6, 0.0]), poses, steps=150, shard=True)
    np.savez(sys.argv[1], devices=a.devices, poses=a.poses, controls=a.controls,
             **{"metric_" + k: v for k, v in a.metrics.items()})
""")


@pytest.mark.slow
def test_sharded_and_unsharded_rollouts_agree(scenarios, tmp_path):
    """20 robots sharded over 4 forced host devices (a subprocess: the device count is fixed at start-up)
    against the same robots on this process's one device. The unsharded run is this process's: its kernel
    (16-robot slices, 100-step chunks) is the compacted batch's of hardware_run, already compiled."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    path = tmp_path / "sharded.npz"
    cmd = [sys.executable, "-c", _SHARD_SCRIPT, str(path)]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    a = np.load(path)
    w = scenarios["hardware"].world
    b = rollout(w, np.array([4.6, 4.6, 0.0]), random_free_poses(w, 20, 3), steps=150, shard=False)
    assert int(a["devices"]) == 4 and b.devices == 1
    ctrl_diff_1 = np.abs(a["controls"][:, 0] - b.controls[:, 0]).max()
    pose_diff_20 = np.abs(a["poses"][:, :21] - b.poses[:, :21]).max()
    print(f"first control {ctrl_diff_1:.1e}, poses over 20 steps {pose_diff_20:.1e}, over 150 steps "
          f"{np.abs(a['poses'] - b.poses).max():.1e}")
    # Round-off: the first control agrees to 1e-12 and 20 steps to 1e-9. Different batch layouts vectorise
    # differently, and the closed loop amplifies round-off near walls (the guard's halving is discrete), so
    # after 150 steps poses differ by up to ~0.1 m (8 cm, 2026-12-22); the discrete outcomes must still agree.
    assert ctrl_diff_1 < 1e-12 and pose_diff_20 < 1e-9
    for k in ("reached", "collided", "steps_run", "waypoint_index"):
        np.testing.assert_array_equal(a["metric_" + k], b.metrics[k], err_msg=k)


def test_batch_split_over_threads_agrees_with_one_call(scenarios, monkeypatch):
    """On one CPU device the batch runs in one slice per core from a thread pool (HTJAX_THREADS): the same
    robots as one call, to round-off (different batch shapes vectorise differently), same discrete
    outcomes."""
    from htjax import rollouts

    sc = scenarios["hardware"]
    goal = np.array([4.6, 4.6, 0.0])
    poses = random_free_poses(sc.world, 32, 5)
    out = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("HTJAX_THREADS", threads)
        assert rollouts._split_parts(32, 1) == int(threads)
        out[threads] = rollout(sc.world, goal, poses, steps=100, shard=False)  # 100-step chunks: shared
    a, b = out["1"], out["2"]
    assert np.abs(a.controls[:, 0] - b.controls[:, 0]).max() < 1e-12
    assert np.abs(a.poses[:, :21] - b.poses[:, :21]).max() < 1e-9
    for k in ("reached", "collided", "steps_run", "waypoint_index"):
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k])


def test_another_world_of_the_same_capacity_does_not_recompile(scenarios, monkeypatch):
    """The rollout kernel's shapes depend on the world's capacity only (the clearance polygons are padded
    to capacity + 1): the three built-ins (32 slots each) and a world with an added obstacle reuse the
    kernel of the test above (hardware, 32 robots, 100-step chunks, one slice)."""
    from htjax import Squircle, rollouts

    monkeypatch.setenv("HTJAX_THREADS", "1")
    hw = scenarios["hardware"]
    rollout(hw.world, np.array([4.6, 4.6, 0.0]), random_free_poses(hw.world, 32, 5), steps=100, shard=False)
    traces = rollouts.ADVANCE_TRACES[0]
    grown = hw.world.add_obstacle(Squircle((0.8, 2.7), (0.3, 0.3)))
    cases = [(scenarios["office"], scenarios["office"].world),
             (scenarios["cluttered"], scenarios["cluttered"].world), (hw, grown)]
    for sc, w in cases:
        assert w.capacity == hw.world.capacity
        reg = next(iter(sc.regions.values()))
        goal = np.array([*reg.center, reg.theta])
        res = rollout(w, goal, random_free_poses(w, 32, 6), steps=100, shard=False)
        assert res.metrics["collided"].sum() == 0
    assert rollouts.ADVANCE_TRACES[0] == traces, "a world of the same capacity recompiled the rollout kernel"


@pytest.mark.parametrize("name", ["office", "cluttered"])
def test_boundary_distance_equals_the_distance_to_every_segment(scenarios, name):
    """The nearest-boxes clearance equals the minimum over all segments (or is a lower bound), at random
    free points and at points 1 mm and 1 cm off every obstacle's boundary."""
    import jax
    import jax.numpy as jnp
    from conftest import free_samples

    from htjax.rollouts import boundary_distance, boundary_distance_exact, padded_boundaries

    w = scenarios[name].world
    b = padded_boundaries(w)
    rim = np.concatenate([o.boundary(64) for o in w.obstacles()])
    c = np.concatenate([np.repeat(np.asarray(o.center)[None], 64, 0) for o in w.obstacles()])
    out = (rim - c) / np.linalg.norm(rim - c, axis=1, keepdims=True)
    pts = np.concatenate([free_samples(w, 2000, seed=3), rim + 1e-3 * out, rim + 1e-2 * out])
    fast = np.asarray(jax.jit(jax.vmap(lambda q: boundary_distance(b, q)))(jnp.asarray(pts)))
    exact = np.asarray(jax.jit(jax.vmap(lambda q: boundary_distance_exact(b, q)))(jnp.asarray(pts)))
    assert np.all(fast <= exact + 1e-15)
    np.testing.assert_allclose(fast, exact, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["office", "cluttered", "office-barrier"])
def test_tiled_rollout_agrees_with_the_robot_by_robot_loop(scenarios, name):
    """rollout(tiled=True) (the controller for the whole batch, Morton-sorted tiles that skip far leaves'
    purge steps) against tiled=False (robot by robot): the same closed loop to round-off over 40 steps. It
    runs one 100-step chunk, so the tiled kernel is the thread-split test's; by step 100 the closed loop has
    amplified round-off to 2 mm (office) and 5 cm (cluttered, near a wall), as for the sharded rollouts.
    ``office-barrier``: the clearance barrier and its face slide on (their tiled form:
    htjax.rollouts.barrier_walls_batch), half the robots starting 12 cm from a face, heading into it."""

    sc = scenarios[name.split("-")[0]]
    reg = next(iter(sc.regions.values()))
    goal = np.array([*reg.center, reg.theta])
    poses, robot = random_free_poses(sc.world, 64, 7), None
    if name == "office-barrier":
        poses, robot = (np.concatenate([poses[:32], facing_obstacles(sc.world, 32)]),
                        make_robot(barrier_rate=4.0))
    a = rollout(sc.world, goal, poses, steps=100, tiled=False, robot=robot)
    b = rollout(sc.world, goal, poses, steps=100, tiled=True, robot=robot)
    assert np.abs(a.controls[:, 0] - b.controls[:, 0]).max() < 1e-12
    assert np.abs(a.poses[:, :21] - b.poses[:, :21]).max() < 1e-9
    assert np.abs(a.poses[:, :41] - b.poses[:, :41]).max() < 1e-6
    np.testing.assert_array_equal(a.metrics["collided"], b.metrics["collided"])
    if robot is not None:  # the barrier acted: robots held near its 2 mm margin, none below it
        low = a.metrics["min_clearance"]
        print(f"{name}: min clearance {low.min() * 1e3:.2f} mm, {np.sum(low < 0.012)} robots within 1 cm")
        assert low.min() >= robot.barrier_margin - 1e-9 and np.sum(low < 0.012) >= 4


def test_step_guard_keeps_clear_of_measured_points(scenarios):
    """guarded_speed with lidar hit points: a step that would end within the robot radius of a measured point
    is halved until it does not (the mission's guard against obstacle parts its estimates miss), unless it
    gets no nearer to them than the pose already is; far-away points change nothing."""
    import jax.numpy as jnp

    from htjax.controller import make_robot
    from htjax.rollouts import guarded_speed

    world = scenarios["hardware"].world  # robot radius 0.2 m
    robot, dt, v = make_robot(), 0.05, 1.0  # a 5 cm step along +x
    pose = jnp.array([0.6, 0.6, 0.0])
    far = jnp.full((8, 2), 1e6)
    assert float(guarded_speed(robot, world, pose, v, 0.0, dt, points=far)) == v
    assert float(guarded_speed(robot, world, pose, v, 0.0, dt)) == v
    wall = far.at[3].set(jnp.array([0.6 + 0.23, 0.6]))  # 23 cm ahead: only a step < 3 cm keeps 20 cm clear
    scale = float(guarded_speed(robot, world, pose, v, 0.0, dt, points=wall)) / v
    assert scale == 0.5**1  # 2.5 cm: ends 20.5 cm from the point (5 cm would end 18 cm from it)
    touching = far.at[0].set(jnp.array([0.6 + 0.2, 0.6]))  # already at the radius: no step forward at all
    assert float(guarded_speed(robot, world, pose, v, 0.0, dt, points=touching)) == 0.0
    # with the mission's estimate-mode clearance (radius + 3 cm) the point 28 cm ahead allows 2.5 cm, not 5
    ahead = far.at[5].set(jnp.array([0.6 + 0.28, 0.6]))
    assert float(guarded_speed(robot, world, pose, v, 0.0, dt, points=ahead)) == v
    assert float(guarded_speed(robot, world, pose, v, 0.0, dt, points=ahead, clearance=0.23)) == 0.5 * v
    # a new scan's hit nearer than the clearance (12 cm behind, 10 cm to the side): steps that get no nearer
    # to it are allowed, so the robot can leave; a step towards it is still refused
    behind = far.at[2].set(jnp.array([0.6 - 0.12, 0.6]))
    assert float(guarded_speed(robot, world, pose, v, 0.0, dt, points=behind)) == v  # away from it
    assert float(guarded_speed(robot, world, pose, -v, 0.0, dt, points=behind)) == 0.0  # towards it
    side = far.at[2].set(jnp.array([0.6, 0.6 + 0.1]))
    assert float(guarded_speed(robot, world, pose.at[2].set(-1.0), v, 0.0, dt, points=side)) == v
    assert float(guarded_speed(robot, world, pose.at[2].set(1.0), v, 0.0, dt, points=side)) == 0.0


@pytest.mark.slow
def test_rollouts_in_random_worlds_never_collide():
    """The tracking controller's safety in 12 random worlds of rotated, overlapping squircles that also cross
    the boundary at random angles (conftest.random_worlds): 16 unicycles each, from random free poses to a
    random free goal pose, never touch an (inflated) obstacle, and most arrive. Measured 2026-12-25: no
    collision, 93% arriving (62.5% in two of the worlds); in 40 other such worlds (640 robots) no collision,
    97% arriving, the worst world's robots stalled on the face of a bar whose other face lies 5 mm from the
    goal (the plain descents' valleys along faces; the point-world descent reaches the goal from every start
    there)."""
    rng = np.random.default_rng(3)
    reached = []
    for w, q in random_worlds(11, 12):
        goal = (float(q[0, 0]), float(q[0, 1]), float(rng.uniform(-np.pi, np.pi)))
        starts = np.c_[q[1:17], rng.uniform(-np.pi, np.pi, len(q[1:17]))]
        m = rollout(w, goal, starts, steps=2000, progress=False).metrics
        assert m["collided"].sum() == 0 and np.all(m["min_clearance"] > 0), m["min_clearance"].min()
        reached.append(m["reached"].mean())
    print("reached per world:", np.round(reached, 3).tolist())
    assert np.mean(reached) >= 0.85, reached
