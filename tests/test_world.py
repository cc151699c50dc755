"""World model: padded shapes, add_obstacle without recompilation, validation errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import htjax
from htjax.api import TRACES
from htjax.shapes import Squircle

WS = Squircle((2.5, 2.5), (5.0, 5.0), 0.0, 0.99)
OBS = [Squircle((1.5, 1.5), (0.6, 0.4), 0.3, 0.9), Squircle((3.5, 3.0), (0.5, 0.5), 0.0, 0.5)]


def test_add_obstacle_keeps_shapes_and_does_not_recompile():
    w = htjax.World.build(WS, OBS, robot_radius=0.1, capacity=6)
    pts = jnp.asarray(np.random.default_rng(0).uniform(0.3, 4.7, (64, 2)))
    goal = jnp.array([0.5, 0.5])
    traces = []

    @jax.jit
    def phi(world, g, q):
        traces.append(1)
        return jax.vmap(lambda p: htjax.fields.navigation_function(world, p, g))(q)

    phi(w, goal, pts)
    w2 = w.add_obstacle(Squircle((2.5, 4.0), (0.3, 0.9), 0.0, 0.9))  # a new independent star
    w3 = w2.add_obstacle(Squircle((3.5, 3.4), (0.2, 0.6), 0.0, 0.9))  # a leaf of an existing tree
    w4 = w3.add_obstacle(Squircle((4.8, 1.0), (0.6, 0.2), 0.0, 0.9))  # a wall
    for ww in (w2, w3, w4):
        assert jax.tree_util.tree_structure(ww) == jax.tree_util.tree_structure(w)
        assert all(a.shape == b.shape
                   for a, b in zip(jax.tree_util.tree_leaves(ww), jax.tree_util.tree_leaves(w), strict=True))
        out = phi(ww, goal, pts)
        assert np.all(np.isfinite(np.asarray(out)))
    assert len(traces) == 1
    # recentring is a choice of model (static): its own kernel, kept by add_obstacle (fast path and rebuild)
    wr = htjax.World.build(WS, OBS, robot_radius=0.1, capacity=6, recentre=True)
    out_r = np.asarray(phi(wr, goal, pts))
    assert np.all(np.isfinite(out_r)) and np.max(np.abs(out_r - np.asarray(phi(w, goal, pts)))) > 1e-3
    for new in (Squircle((2.5, 4.0), (0.3, 0.9), 0.0, 0.9), Squircle((2.0, 1.5), (1.2, 0.3), 0.0, 0.9)):
        w_new = wr.add_obstacle(new)
        assert w_new.recentre and np.all(np.isfinite(np.asarray(phi(w_new, goal, pts))))
    assert len(traces) == 2
    assert w4.n_obstacles == 5 and w2.n_trees == 3 and float(w2.K) == 4.0
    assert int(np.asarray(w4.parent)[4]) == -2 and int(np.asarray(w3.parent)[3]) >= 0
    # the public API's jitted kernels are shared too
    htjax.potential(w, goal, pts)
    htjax.potential_and_gradient(w, goal, pts)
    counts = dict(TRACES)
    for ww in (w2, w3, w4):
        htjax.potential(ww, goal, pts)
        htjax.potential_and_gradient(ww, goal, pts)
    assert dict(TRACES) == counts and counts["potential"] >= 1


def test_rotation_cache_matches_theta_after_build_and_add():
    """World.rot / ws_rot (cos ϑ, sin ϑ), precomputed for the kernels, agree with θ, and β through them
    (the transforms' helper) equals the squircle's own β from θ, for a rotated workspace and obstacles."""
    from htjax.squircles import beta
    from htjax.transforms._betas import obstacle_betas, workspace_beta

    ws = Squircle((2.5, 2.5), (5.0, 4.0), 0.2, 0.9)
    w = htjax.World.build(ws, OBS, capacity=4).add_obstacle(Squircle((3.0, 1.2), (0.6, 0.2), -1.1, 0.8))
    act = np.asarray(w.active)
    th = np.asarray(w.theta)
    np.testing.assert_allclose(
        np.asarray(w.rot)[act], np.stack([np.cos(th), np.sin(th)], -1)[act], atol=1e-15
    )
    np.testing.assert_allclose(np.asarray(w.ws_rot), [np.cos(0.2), np.sin(0.2)], atol=1e-15)
    q = jnp.array([2.2, 1.9])
    direct = [float(beta(q, w.centers[i], w.half[i], w.theta[i], w.kappa[i])) for i in np.flatnonzero(act)]
    np.testing.assert_allclose(np.asarray(obstacle_betas(w, q))[act], direct, rtol=1e-13)
    np.testing.assert_allclose(
        float(workspace_beta(w, q)),
        -float(beta(q, w.ws_center, w.ws_half, w.ws_theta, w.ws_kappa)),
        rtol=1e-13,
    )


def test_obstacle_outside_the_workspace_is_named_by_its_own_centre():
    """The error names the obstacle as the user gave it (its centre), not its copy grown by the robot radius
    (whose size is the user's plus 2 r and round-off)."""
    w = htjax.World.build(WS, OBS, robot_radius=0.2)
    with pytest.raises(ValueError, match=r"new obstacle \(center=\(50\.0, 50\.0\)\) lies entirely outside"):
        w.add_obstacle(Squircle((50.0, 50.0), (1.0, 1.0)))
    with pytest.raises(ValueError, match=r"obstacle 1 \(center=\(50\.0, 50\.0\)\) lies entirely outside"):
        htjax.World.build(WS, [OBS[0], Squircle((50.0, 50.0), (1.0, 1.0))], robot_radius=0.2)


def test_world_full():
    w = htjax.World.build(WS, OBS, capacity=2)
    with pytest.raises(ValueError, match="capacity=2"):
        w.add_obstacle(Squircle((4.0, 1.0), (0.3, 0.3)))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(robot_radius=-0.1), "robot_radius"),
        (dict(capacity=1), "capacity"),
        (dict(lam=0.0), "lam"),
        (dict(xi=[1e4, -1.0]), "xi"),
        (dict(K=1.0), "K must exceed"),
        (dict(mu=float("nan")), "mu"),
        (dict(rho0_factor=1.0), "rho0_factor must be ≥ 1.05"),
        (dict(recentre="yes"), "recentre must be True or False, got recentre='yes'"),
    ],
)
def test_bad_world_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        htjax.World.build(WS, OBS, **kwargs)


def test_bad_api_input(scenarios):
    w = scenarios["hardware"].world
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 2\)"):
        htjax.potential(w, (0.6, 4.6), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"goal_xy=\(2\.6, 2\.6\) is not in free space"):  # plain floats
        htjax.potential(w, (2.6, 2.6), np.zeros((3, 2)))  # inside an obstacle
    with pytest.raises(ValueError, match=r"q must be finite; q\[1\]"):
        htjax.gradient(w, (0.6, 4.6), [[1.0, 1.0], [np.nan, 1.0]])
    with pytest.raises(ValueError, match=r"q must be finite; q\[0, 1\] = \[ ?1\. +nan\]"):  # a jax array too
        htjax.potential(w, (0.6, 4.6), jnp.asarray([[[1.0, 1.0], [1.0, np.nan]]]))
    with pytest.raises(ValueError, match="htjax.World"):
        htjax.potential("office", (0.6, 4.6), np.zeros((1, 2)))


def test_shapes_of_the_api(scenarios):
    w = scenarios["hardware"].world
    q = np.full((3, 4, 2), 0.6)
    q[..., 1] = np.linspace(1.0, 4.0, 4)
    assert htjax.potential(w, (0.6, 4.6), q).shape == (3, 4)
    assert htjax.gradient(w, (0.6, 4.6), q).shape == (3, 4, 2)
    phi, g = htjax.potential_and_gradient(w, (0.6, 4.6), q[0, 0])
    assert phi.shape == () and g.shape == (2,)
    assert htjax.is_free(w, q).shape == (3, 4)
    empty = np.zeros((0, 2))  # an empty batch gives empty results of the right shapes (it raised a TypeError)
    assert htjax.potential(w, (0.6, 4.6), empty).shape == (0,)
    phi, g = htjax.potential_and_gradient(w, (0.6, 4.6), np.zeros((2, 0, 2)))
    assert phi.shape == (2, 0) and g.shape == (2, 0, 2)
    assert htjax.gradient(w, (0.6, 4.6), empty).shape == (0, 2) and htjax.is_free(w, empty).shape == (0,)


def test_threaded_chunks_equal_one_thread(scenarios, monkeypatch):
    """A batch spread over worker threads (HTJAX_THREADS) gives the values of one thread, in order."""
    w = scenarios["hardware"].world
    rng = np.random.default_rng(0)
    q = rng.uniform(0.3, 4.9, (700, 2))
    monkeypatch.setenv("HTJAX_THREADS", "1")
    one = np.asarray(htjax.potential(w, (0.6, 4.6), q))
    monkeypatch.setenv("HTJAX_THREADS", "3")
    three = np.asarray(htjax.potential(w, (0.6, 4.6), q))
    np.testing.assert_array_equal(one, three)
    monkeypatch.setenv("HTJAX_THREADS", "two")
    with pytest.raises(ValueError, match="HTJAX_THREADS must be a positive integer, got HTJAX_THREADS='two'"):
        htjax.potential(w, (0.6, 4.6), q)


def _kept_samples(w, i):
    """The boundary samples leaf i's purge keeps in place (htjax.world.purge_supports), written out here:
    those of the obstacles not yet purged when i is, i and its parent excepted, with the workspace's (a wall:
    only the part its rays enter through); if no child was purged into i, only the samples outside every such
    obstacle."""
    from htjax.forest import WORKSPACE
    from htjax.shapes import beta_np
    from htjax.world import _wall_keep

    n, o = w.n_obstacles, w.obstacles()
    parent, rank = np.asarray(w.parent)[:n], np.asarray(w.rank)[:n]
    alive = [k for k in range(n) if rank[k] >= rank[i]]
    out = []
    for j in alive:
        if j in (i, parent[i]):
            continue
        b = o[j].boundary(512)
        if i not in parent:
            b = b[np.all([beta_np(b, o[k]) > 0 for k in alive if k != j], axis=0)]
        out.append(b)
    wsb = w.workspace().boundary(2048)
    out.append(_wall_keep(wsb, o[i], np.asarray(w.p)[i]) if parent[i] == WORKSPACE else wsb)
    return out


def _assert_support_touches_a_kept_sample(w, i):
    """Leaf i's support reaches none of its kept samples, and grown by D_i / SUPPORT_FRACTION it touches one
    (unless D_i is capped at SUPPORT_MAX)."""
    from htjax.shapes import beta_np
    from htjax.world import SUPPORT_FRACTION, SUPPORT_MAX

    keep, o, d = np.concatenate(_kept_samples(w, i)), w.obstacles()[i], float(w.support[i])
    assert beta_np(keep, o.inflated(d)).min() > 0
    if d < SUPPORT_MAX:
        assert abs(beta_np(keep, o.inflated(d / SUPPORT_FRACTION)).min()) < 1e-6


def test_purge_supports_reach_no_other_boundary_and_follow_add_obstacle():
    """D_i (World.support) of each leaf is SUPPORT_FRACTION of the growth at which O_i would touch a boundary
    its purge must keep (bisection, checked here by β of the grown squircles on those boundaries); a new star
    next to a leaf shrinks that leaf's support, the fast path agreeing with a rebuild."""
    from htjax.forest import ROOT, WORKSPACE
    from htjax.shapes import beta_np
    from htjax.world import SUPPORT_FRACTION, SUPPORT_MAX

    ws = Squircle((2.5, 2.5), (5.0, 5.0), 0.0, 0.99)
    obs = [Squircle((2.0, 2.0), (1.2, 0.4), 0.0, 0.9), Squircle((2.5, 2.4), (0.3, 0.8), 0.0, 0.9),
           Squircle((4.8, 4.0), (0.8, 0.3), 0.0, 0.9)]  # a tree of two and a wall
    w = htjax.World.build(ws, obs, capacity=6)
    parent, sup = np.asarray(w.parent), np.asarray(w.support)
    leaves = [i for i in range(w.n_obstacles) if parent[i] != ROOT]
    assert len(leaves) == 2 and WORKSPACE in parent[leaves]
    o = w.obstacles()
    for i in leaves:
        assert 0 < sup[i] <= SUPPORT_MAX
        _assert_support_touches_a_kept_sample(w, i)
    leaf = next(i for i in leaves if parent[i] >= 0)
    near = Squircle((2.5, 3.0), (0.3, 0.2), 0.0, 0.9)  # 0.1 m above the leaf's top: a new independent star
    w2 = w.add_obstacle(near)
    assert int(np.asarray(w2.parent)[3]) == ROOT
    assert float(w2.support[leaf]) < float(w.support[leaf])
    assert beta_np(w2.obstacles()[3].boundary(512),
                   o[leaf].inflated(float(w2.support[leaf]) / SUPPORT_FRACTION)).min() > -1e-6
    rebuilt = htjax.World.build(ws, obs + [near], capacity=6)
    np.testing.assert_allclose(np.asarray(w2.support)[:4], np.asarray(rebuilt.support)[:4], rtol=1e-12)
    # the fast path updates the supports incrementally: a deeper leaf (the purge order shifts), then a wall
    deeper = Squircle((2.5, 2.82), (0.12, 0.1), 0.0, 0.9)  # on the leaf's top, short of `near`
    wall = Squircle((0.1, 1.0), (0.6, 0.3), 0.0, 0.9)
    w3 = w2.add_obstacle(deeper).add_obstacle(wall)
    assert int(np.asarray(w3.parent)[4]) == leaf and int(np.asarray(w3.parent)[5]) == WORKSPACE
    rebuilt = htjax.World.build(ws, obs + [near, deeper, wall], capacity=6)
    np.testing.assert_array_equal(np.asarray(w3.parent), np.asarray(rebuilt.parent))
    assert float(w3.support[leaf]) <= float(w2.support[leaf])
    np.testing.assert_allclose(np.asarray(w3.support), np.asarray(rebuilt.support), rtol=1e-12)


def test_fast_path_leaf_differs_from_a_rebuild_only_by_its_sampled_p():
    """add_obstacle's fast path places a new leaf's p_i from fewer samples than World.build (its docstring):
    the forest and the supports equal a rebuild's, p_i lies inside the overlap within 3 mm of the rebuild's,
    and every other slot's p_i is the rebuild's exactly; φ then differs by less than 1e-2."""
    from htjax.forest import common_center

    ws = Squircle((2.0, 2.0), (4.0, 4.0), 0.0, 0.99)
    obs = [Squircle((2.0, 2.0), (1.2, 0.4), 0.3, 0.9), Squircle((0.8, 3.0), (0.4, 0.4), 0.0, 0.9)]
    new = Squircle((2.5, 2.4), (0.3, 0.8), 0.0, 0.9)  # overlaps obstacle 0's end, asymmetrically
    w = htjax.World.build(ws, obs, capacity=4).add_obstacle(new)
    rebuilt = htjax.World.build(ws, obs + [new], capacity=4)
    np.testing.assert_array_equal(np.asarray(w.parent), np.asarray(rebuilt.parent))
    assert int(w.parent[2]) == 0
    p, p_rebuilt = np.asarray(w.p[2]), np.asarray(rebuilt.p[2])
    np.testing.assert_array_equal(p_rebuilt, common_center(new, obs[0]))
    assert 0 < np.linalg.norm(p - p_rebuilt) < 3e-3 and new.beta(p) < 0 and obs[0].beta(p) < 0
    np.testing.assert_array_equal(np.asarray(w.p[:2]), np.asarray(rebuilt.p[:2]))
    q = np.random.default_rng(0).uniform(0.3, 3.7, (300, 2))
    q = q[np.asarray(htjax.is_free(w, q))]
    phi = [np.asarray(htjax.potential(x, (3.5, 3.5), q)) for x in (w, rebuilt)]
    assert 0 < np.abs(phi[0] - phi[1]).max() < 1e-2, np.abs(phi[0] - phi[1]).max()


def test_childless_leaf_supports_keep_the_free_part_and_follow_add_obstacle(scenarios):
    """In cluttered, a leaf into which nothing was purged avoids only the free part of the boundaries it
    keeps: leaf 17 (parent 12, grandparent 5) gets a support that would reach ∂O_5 inside O_12 (7 mm with
    every sample, 58 mm now), and every leaf's support avoids the free samples (of which grown by D_i /
    SUPPORT_FRACTION it touches one). Each branch of the incremental update equals a rebuild: a leaf joining
    root 5 hides part of ∂O_5 from leaf 17 (recomputed), a leaf joining 17 turns it into a parent (recomputed,
    every sample kept), a new root is a min over its boundary."""
    from htjax.forest import ROOT
    from htjax.shapes import beta_np

    sc = scenarios["cluttered"]
    w = sc.world
    n, o = w.n_obstacles, w.obstacles()
    parent, sup = np.asarray(w.parent), np.asarray(w.support)
    assert (parent[17], parent[12]) == (12, 5) and 17 not in parent[:n]
    hidden = o[5].boundary(512)
    hidden = hidden[beta_np(hidden, o[12]) <= 0]
    assert beta_np(hidden, o[17].inflated(sup[17])).min() < 0 < sup[17] - 0.05
    for i in range(n):
        if parent[i] != ROOT:
            _assert_support_touches_a_kept_sample(w, i)
    added = []
    for center, host in [((1.97, 2.32), 5), ((3.08, 1.86), 17), ((4.6, 0.5), ROOT)]:
        sq = Squircle(center, (0.12, 0.12), 0.0, 0.9)
        w2 = w.add_obstacle(sq)
        added.append(sq)
        rebuilt = htjax.World.build(sc.workspace, list(sc.obstacles) + added, sc.robot_radius, **sc.params)
        np.testing.assert_array_equal(np.asarray(w2.parent), np.asarray(rebuilt.parent))
        assert int(w2.parent[w.n_obstacles]) == host
        np.testing.assert_allclose(np.asarray(w2.support), np.asarray(rebuilt.support), rtol=1e-12)
        if host == 17:
            assert float(w2.support[17]) < 0.01  # a parent now: every sample kept
        w = w2


def _unit_normals(sq: Squircle, p: np.ndarray) -> np.ndarray:
    """Outward unit normals of sq at boundary points p (central differences of β)."""
    e = 1e-7
    n = np.stack([sq.beta(p + [e, 0.0]) - sq.beta(p - [e, 0.0]),
                  sq.beta(p + [0.0, e]) - sq.beta(p - [0.0, e])], -1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _outward_distance(sq: Squircle, q: np.ndarray) -> np.ndarray:
    """β(q)/‖∇β(q)‖ (central differences): the signed distance outside sq to first order."""
    e = 1e-7
    gx = (sq.beta(q + [e, 0.0]) - sq.beta(q - [e, 0.0])) / (2 * e)
    gy = (sq.beta(q + [0.0, e]) - sq.beta(q - [0.0, e])) / (2 * e)
    return sq.beta(q) / np.hypot(gx, gy)


@pytest.mark.parametrize("name", ["office", "cluttered", "hardware"])
def test_inflated_obstacles_contain_the_robots_reach(scenarios, name):
    """Every centre at distance r from a raw obstacle (the boundary of its Minkowski sum with the robot's
    disk) lies inside or on the inflated obstacle, and the deflated workspace lies inside the raw one by r.
    Half-widths a + r alone (:meth:`Squircle.inflated`, used until 2026-12-24) missed the sum along the sides
    of elongated obstacles by up to 0.36 mm (office), 4.38 mm (cluttered, s ≈ 0.55) and 0.17 mm (hardware)."""
    w = scenarios[name].world
    r = float(w.robot_radius)
    gap = 0.0
    for raw, grown in zip(w.raw_obstacles(), w.obstacles(), strict=True):
        p = raw.boundary(4096)
        gap = max(gap, float(_outward_distance(grown, p + r * _unit_normals(raw, p)).max()))
    ws = w.raw_workspace()
    p = ws.boundary(8192)
    assert _outward_distance(w.workspace(), p - r * _unit_normals(ws, p)).min() >= -1e-9
    assert gap <= 1e-6, f"{name}: the robot's disk reaches {gap * 1e3:.3f} mm into an obstacle"


def test_grown_inverts_and_holds_the_reach():
    """Squircle.grown(r) ⊇ the Minkowski sum (checked on 4,096 samples, finer than its own 1,024), ungrown
    inverts it, r = 0 is the identity, and a negative reach is refused."""
    sq = Squircle((0.3, -0.2), (0.77, 0.24), 1.65, 0.55)
    g = sq.grown(0.1)
    p = sq.boundary(4096)
    assert _outward_distance(g, p + 0.1 * _unit_normals(sq, p)).max() <= 1e-8
    assert g.size[0] - sq.size[0] - 0.2 > 1e-3  # more than a + r here (4.5 mm on each side)
    assert max(abs(a - b) for a, b in zip(g.ungrown(0.1).size, sq.size, strict=True)) < 1e-12
    assert sq.grown(0.0) == sq
    with pytest.raises(ValueError, match="r=-0.1"):
        sq.grown(-0.1)


def test_roots_asked_for_root_their_trees_and_survive_add_obstacle():
    """World.build(roots=...) roots a tree at the obstacle named (its largest by default); the purge takes
    the other members' free boundaries onto that root's, and add_obstacle keeps the choice when it rebuilds
    the forest, agreeing with a build that names the same root."""
    import jax
    import jax.numpy as jnp

    from htjax.forest import ROOT, WORKSPACE, overlaps
    from htjax.shapes import beta_np
    from htjax.transforms import forest_to_star

    ws = Squircle((2.5, 2.5), (5.0, 5.0), 0.0, 0.99)
    obs = [Squircle((2.0, 2.0), (1.2, 0.4), 0.0, 0.9), Squircle((2.5, 2.4), (0.3, 0.8), 0.0, 0.9),
           Squircle((4.0, 1.0), (0.4, 0.4), 0.0, 0.9), Squircle((4.8, 4.0), (0.8, 0.3), 0.0, 0.9)]
    default = htjax.World.build(ws, obs, capacity=6)
    w = htjax.World.build(ws, obs, capacity=6, roots=[1])
    assert np.asarray(default.parent)[:4].tolist() == [ROOT, 0, ROOT, WORKSPACE]
    assert np.asarray(w.parent)[:4].tolist() == [1, ROOT, ROOT, WORKSPACE]
    assert np.asarray(w.root_pref).tolist() == [False, True, False, False, False, False]
    o = w.obstacles()
    b = o[0].boundary(256)
    b = b[(beta_np(b, o[1]) > 1e-3) & (beta_np(b, ws) < -1e-3)]
    img = np.asarray(jax.vmap(lambda q: forest_to_star(w, q))(jnp.asarray(b)))
    assert np.abs(beta_np(img, o[1])).max() < 1e-9  # leaf 0's free boundary lies on root 1's
    assert np.abs(beta_np(img, o[0])).min() > 1e-3
    bridge = Squircle((3.26, 1.75), (1.95, 0.12), -0.830, 0.9)  # joins two trees: add_obstacle rebuilds
    assert [overlaps(bridge, x) for x in obs] == [False, True, True, False]
    w2 = w.add_obstacle(bridge)
    asked = htjax.World.build(ws, obs + [bridge], capacity=6, roots=[1])
    plain = htjax.World.build(ws, obs + [bridge], capacity=6)
    assert int(np.asarray(plain.parent)[1]) != ROOT  # the largest, 0, would root the merged tree
    for name in ("parent", "depth", "p", "support", "order", "root_pref"):
        a, b = np.asarray(getattr(w2, name)), np.asarray(getattr(asked, name))
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert int(np.asarray(w2.parent)[1]) == ROOT and int(np.asarray(w2.parent)[2]) != ROOT
    w3 = w2.add_obstacle(Squircle((1.0, 4.0), (0.3, 0.3)))  # the fast path keeps the mask too
    assert np.asarray(w3.root_pref).tolist() == [False, True, False, False, False, False]
    for roots, match in (([3], "obstacle 3 is a wall"), ([1, 0], "obstacles 1 and 0 lie in one tree"),
                         ([7], "roots: 7 is not an obstacle index"), ([1, 1], "must not repeat"),
                         ("1", "sequence of obstacle indices, got roots='1'"), ([1.0], "roots=\\[1.0\\]")):
        with pytest.raises(ValueError, match=match):
            htjax.World.build(ws, obs, roots=roots)
