"""The controller (SPEC §7): gains as PyTree leaves, validation, the safety change, waypoint switching."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import facing_obstacles

import htjax
from htjax.controller import Robot, gradient_control, make_robot, track_control
from htjax.oriented import oriented_point
from htjax.rollouts import boundary_distance, padded_boundaries, rollout

# The point functions jitted once for this module: called eagerly, each dispatches its thousands of operations
# one by one (an eager oriented_point took 13 s on hardware; the eager gain gradient 21 s, jitted 15 s)
_oriented_point, _gradient_control = jax.jit(oriented_point), jax.jit(gradient_control)


@jax.jit
def _control_and_gain_gradient(robot, world, goal, pose):
    """((v, ω), ∂(v + ω)/∂gains) at a pose: one kernel for the two tests below (reverse mode through J_Υ)."""
    def f(r):
        v, w = track_control(r, world, goal, pose)
        return v + w, (v, w)

    (_, vw), g = jax.value_and_grad(f, has_aux=True)(robot)
    return vw, g


@pytest.fixture(scope="module")
def hw(scenarios):
    sc = scenarios["hardware"]
    reg = sc.regions["p1"]
    return sc.world, np.array([*reg.center, reg.theta])


def test_gains_are_pytree_leaves_and_differentiable(hw):
    world, goal = hw
    robot = make_robot()
    assert len(jax.tree_util.tree_leaves(robot)) == len(Robot.__dataclass_fields__)
    q = jnp.array([2.0, 4.0])
    ups = _oriented_point(world, jnp.asarray(goal), q)
    pose = jnp.array([2.0, 4.0, float(np.arctan2(ups[1], ups[0])) + 0.3])  # aligned enough that v > 0
    _, g = _control_and_gain_gradient(robot, world, jnp.asarray(goal), pose)
    assert all(np.isfinite(x) for x in jax.tree_util.tree_leaves(g))
    assert float(g.k_v) != 0.0


def test_control_is_finite_at_the_goal(hw):
    world, goal = hw
    (v, w), g = _control_and_gain_gradient(make_robot(), world, jnp.asarray(goal), jnp.asarray(goal))
    assert float(v) == 0.0 and np.isfinite(float(w))
    assert all(np.isfinite(x) for x in jax.tree_util.tree_leaves(g))  # reverse mode is NaN-free there too


def test_gradient_law_steers_down_the_gradient_and_ignores_the_goal_heading(hw):
    """The NF baseline's law: ω = −k_ω wrap(θ − atan2(−∇φ)) (no feed-forward), finite at the goal."""
    world, goal = hw
    robot = make_robot()
    q = np.array([2.0, 2.0])
    grad = np.asarray(htjax.gradient(world, goal[:2], q))
    ref = np.arctan2(-grad[1], -grad[0])
    for theta in (ref + 0.3, ref - 1.0):
        for heading in (0.0, 2.0):  # the goal heading does not matter
            v, w = _gradient_control(robot, world, jnp.asarray([*goal[:2], heading]),
                                     jnp.asarray([*q, theta]))
            err = (theta - ref + np.pi) % (2 * np.pi) - np.pi
            assert float(w) == pytest.approx(np.clip(-0.8 * err, -3, 3), rel=1e-9)
            assert float(v) == pytest.approx(np.tanh(np.hypot(*(q - goal[:2]))) * max(np.cos(err), 0),
                                             rel=1e-9)
    v, w = _gradient_control(robot, world, jnp.asarray(goal), jnp.asarray(goal))
    assert float(v) == 0.0 and np.isfinite(float(w))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(k_v=float("nan")), r"robot parameter k_v must be finite, got k_v=nan"),
        (dict(k_w=float("inf")), r"robot parameter k_w must be finite"),
        (dict(v_max=0.0), r"robot parameter v_max must be > 0, got v_max=0.0"),
        (dict(eta_s=1.0), r"eta_s must lie in \(0, 1\)"),
        (dict(alignment=2.0), r"alignment must lie in \[0, 1\]"),
        (dict(barrier_rate=-1.0), r"barrier_rate must be ≥ 0, got barrier_rate=-1.0"),
        (dict(barrier_margin=float("nan")), r"barrier_margin must be finite"),
    ],
)
def test_invalid_gains_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_robot(**kwargs)


@pytest.mark.slow
def test_safety_change_prevents_driving_into_an_obstacle(hw):
    world, goal = hw
    poses = facing_obstacles(world)
    assert len(poses) == 16
    # record=True: the kernel of test_rollouts' compacted batches (16 robots, 100-step chunks), no other
    plain = rollout(world, goal, poses, steps=100, robot=make_robot(alignment=0.0, guard=0.0), record=True)
    safe = rollout(world, goal, poses, steps=100, record=True)
    print("plain law collisions:", int(plain.metrics["collided"].sum()), "of", len(poses))
    assert plain.metrics["collided"].sum() >= 4  # the plain law of eq. [24] drives into them
    assert safe.metrics["collided"].sum() == 0
    assert safe.metrics["min_clearance"].min() > 0


@pytest.mark.slow
def test_clearance_barrier_keeps_the_margin(hw):
    """The step guard's clearance barrier (htjax.controller): with the plain law (α = 0) aimed at obstacles
    12 cm away, no robot's clearance falls below min(its start's, m), m = 5 cm here; the guard alone lets
    them closer."""
    world, goal = hw
    poses = facing_obstacles(world)
    bounds = padded_boundaries(world)
    floor = np.minimum([float(boundary_distance(bounds, jnp.asarray(p[:2]))) for p in poses], 0.05)
    # the kernel of test_safety_change_prevents_driving_into_an_obstacle (the barrier's values: PyTree leaves)
    guard_only = rollout(world, goal, poses, steps=100, robot=make_robot(alignment=0.0), record=True)
    barrier = rollout(world, goal, poses, steps=100, robot=make_robot(alignment=0.0, barrier_rate=4.0,
                                                                      barrier_margin=0.05), record=True)
    assert guard_only.metrics["collided"].sum() == 0 and barrier.metrics["collided"].sum() == 0
    assert np.sum(guard_only.metrics["min_clearance"] < floor - 0.01) >= 4
    np.testing.assert_array_less(floor - 1e-12, barrier.metrics["min_clearance"] + 1e-300)
    assert np.median(barrier.metrics["path_length"]) > 0.05  # the robots moved (they turn away and drive on)


def test_slide_filter_turns_a_head_on_field_along_the_face():
    """The barrier's face slide (htjax.controller.slide_filter): within the layer above the margin a field
    pointing into the face within ~45° of its normal turns onto the tangent of the chosen side (fully within
    half the layer, the feed-forward faded out), lifted off the face below half the layer (slope SLIDE_LIFT at
    the margin); an oblique or a distant field, and the barrier off, are returned bit for bit."""
    from htjax.controller import SLIDE_LAYER, SLIDE_LIFT, slide_filter

    n, j = jnp.array([0.0, 1.0]), jnp.array([0.3, 0.1])
    head_on = jnp.array([0.0, -2.0])
    u, du = slide_filter(head_on, j, (jnp.asarray(0.5 * SLIDE_LAYER), n, jnp.asarray(1.0)))
    np.testing.assert_allclose(np.asarray(u), [-1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.asarray(du), 0.0, atol=1e-15)
    for side in (1.0, -1.0):  # at the margin: the tangent lifted by SLIDE_LIFT
        u, _ = slide_filter(head_on, j, (jnp.asarray(0.0), n, jnp.asarray(side)))
        np.testing.assert_allclose(np.asarray(u), np.array([-side, SLIDE_LIFT]) / np.hypot(1.0, SLIDE_LIFT),
                                   atol=1e-15)
    u, du = slide_filter(head_on, j, (jnp.asarray(0.75 * SLIDE_LAYER), n, jnp.asarray(1.0)))  # half blended
    np.testing.assert_allclose(np.asarray(u), [-0.5, -0.5], atol=1e-15)
    np.testing.assert_allclose(np.asarray(du), 0.5 * np.asarray(j) / 2.0, atol=1e-15)
    for ups, wall in [
        (jnp.array([1.0, -0.5]), (jnp.asarray(0.001), n, jnp.asarray(1.0))),  # oblique: −n·Υ̂ = 0.45
        (head_on, (jnp.asarray(SLIDE_LAYER), n, jnp.asarray(1.0))),  # above the layer
        (head_on, (jnp.asarray(1.0), jnp.zeros(2), jnp.asarray(0.0))),  # the barrier off
    ]:
        u, du = slide_filter(ups, j, wall)
        assert np.array_equal(np.asarray(u), np.asarray(ups))
        assert np.array_equal(np.asarray(du), np.asarray(j))


def test_barrier_wall_measures_the_face_and_picks_the_lower_side(hw):
    """barrier_wall: (h − m, ∇h, side) with the barrier on, side the direction along the face where φ (the
    public grid API) is lower 2 cm away, within the slide's layer (side 1 above it, where the slide does not
    act), unless the latch keeps the previous step's side; (1, 0, 0) with it off. barrier_walls_batch (tiled
    probes, skipped per tile) gives the same."""
    from htjax.controller import SLIDE_LAYER
    from htjax.rollouts import SLIDE_PROBE, barrier_wall, barrier_walls_batch, nearest_runs

    wall = jax.jit(barrier_wall)  # one compilation for both robots (their values are PyTree leaves)
    world, goal = hw
    g = jnp.asarray(goal[:2])
    bounds = padded_boundaries(world)
    on, off = make_robot(barrier_rate=4.0), make_robot()
    starts = facing_obstacles(world)[:, :2]
    near = []
    for q in starts:  # a point 5 mm above the margin, straight towards the face from each start
        hm, n, side = (np.asarray(v) for v in wall(on, world, bounds, g, jnp.asarray(q)))
        assert abs(np.linalg.norm(n) - 1.0) < 1e-9
        assert hm >= SLIDE_LAYER and side == 1.0
        near.append(q - (hm - 0.005) * n)
    near = np.array(near)
    inside = 0
    for q in near:
        hm, n, side = (np.asarray(v) for v in wall(on, world, bounds, g, jnp.asarray(q)))
        assert abs(hm + on.barrier_margin - float(boundary_distance(bounds, jnp.asarray(q)))) < 1e-12
        assert abs(np.linalg.norm(n) - 1.0) < 1e-9 and side in (-1.0, 1.0)
        if hm < SLIDE_LAYER:
            inside += 1
            t = side * np.array([-n[1], n[0]])
            probes = np.stack([q + SLIDE_PROBE * t, q - SLIDE_PROBE * t])
            free = np.asarray(htjax.is_free(world, probes))
            ahead, behind = np.where(free, np.asarray(htjax.potential(world, goal[:2], probes)), 2.0)
            assert ahead <= behind + 1e-12
        hm, n, side = wall(off, world, bounds, g, jnp.asarray(q))
        assert float(hm) == 1.0 and not np.any(np.asarray(n)) and float(side) == 0.0
    assert inside >= len(near) - 1
    # the latch: a previous slide direction on about the same face (|cos| > 0.5) keeps its side, even against
    # phi's comparison; one across it (a new face) does not
    rng = np.random.default_rng(0)
    prevs = []
    for q in near:
        hm, n, side = (np.asarray(v) for v in wall(on, world, bounds, g, jnp.asarray(q)))
        t = np.array([-n[1], n[0]])
        against = -side * (0.8 * t + 0.6 * n)
        assert float(wall(on, world, bounds, g, jnp.asarray(q), None, jnp.asarray(against))[2]) == (
            -side if hm < SLIDE_LAYER else 1.0)
        across = 0.3 * t + np.sqrt(1 - 0.09) * n
        assert float(wall(on, world, bounds, g, jnp.asarray(q), None, jnp.asarray(across))[2]) == side
        prevs.append(against if rng.random() < 0.5 else across)
    pts = jnp.asarray(np.concatenate([starts, near]))
    prev = jnp.asarray(np.concatenate([np.zeros_like(starts), prevs]))
    runs = jax.vmap(lambda q: nearest_runs(bounds, q))(pts)
    each = [[np.asarray(v) for v in wall(on, world, bounds, g, q, None, p)]
            for q, p in zip(pts, prev, strict=True)]
    hm, n, side = jax.jit(barrier_walls_batch)(on, world, bounds, g, pts, runs, prev)
    np.testing.assert_allclose(np.asarray(hm), [e[0] for e in each], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(n), [e[1] for e in each], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.asarray(side), [e[2] for e in each])


@pytest.mark.slow
def test_waypoints_are_followed_in_order(hw):
    world, goal = hw
    via = np.array([1.9, 4.6, np.pi / 2])  # open space below the top wall
    wps = np.stack([np.array([0.6, 3.0, np.pi / 2]), goal])
    poses = np.array([[0.6, 0.6, 0.0], [1.8, 0.5, 1.0], [0.4, 2.5, -1.0], [2.0, 0.4, 2.0]] * 4)
    res = rollout(world, wps, poses, steps=1200, record=True)
    m = res.metrics
    assert m["collided"].sum() == 0
    assert np.all(m["waypoint_index"] == 1)
    # every robot passed within ε (+ one step) of the intermediate waypoint
    d = np.linalg.norm(res.poses[:, :, :2] - wps[0, :2], axis=-1).min(axis=1)
    assert np.all(d < 0.1 + 0.05)
    assert m["reached"].mean() >= 0.9, m["reached"]
    del via


def test_line_law_turns_on_the_spot_then_drives_the_segment():
    """The stall fallback (line_control): no motion while the heading is off the goal's bearing by more than
    the cone; from facing away it turns first, then reaches the goal with its path within 1 cm of the
    straight segment (unicycle integrated at dt = 0.05 s)."""
    from htjax.controller import line_control
    from htjax.numerics import wrap_angle

    robot = make_robot()
    goal = jnp.array([1.3, 0.0])
    v, w = line_control(robot, goal, jnp.array([0.0, 0.0, 3.0]))
    assert float(v) == 0.0 and float(w) < 0  # facing away: turn (towards 0) on the spot
    v, _ = line_control(robot, goal, jnp.array([0.0, 0.0, 0.0]))
    assert float(v) == pytest.approx(1.0)  # aligned, 1.3 m away: v_max

    def step(pose, _):
        v, w = line_control(robot, goal, pose)
        pose = pose + 0.05 * jnp.array([v * jnp.cos(pose[2]), v * jnp.sin(pose[2]), w])
        return pose.at[2].set(wrap_angle(pose[2])), pose

    for theta in (3.0, -2.0, 0.5, 0.19):
        _, poses = jax.lax.scan(step, jnp.array([0.0, 0.0, theta]), None, length=400)
        poses = np.asarray(poses)
        assert np.linalg.norm(poses[-1, :2] - np.asarray(goal)) < 1e-3, (theta, poses[-1])
        assert np.abs(poses[:, 1]).max() < 0.01, (theta, np.abs(poses[:, 1]).max())
        assert poses[:, 0].min() > -1e-9 and poses[:, 0].max() < 1.3 + 1e-3
