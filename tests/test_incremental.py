"""Incremental potentials (SPEC §10): after each of 30 additions the cached φ equals the from-scratch
φ to 1e-9 relative, for independent stars (exact Ψ_α path) and overlapping forests (purge recomputed),
and no update compiles anything."""

import numpy as np
import pytest

import htjax
from htjax.api import _potential_batch
from htjax.generate import random_forest
from htjax.incremental import TRACES, IncrementalField, random_stars
from htjax.shapes import Squircle
from htjax.world import World

CAP = 32
N_GRID = 20


def grid(ws: Squircle, n: int = N_GRID) -> np.ndarray:
    lo = np.asarray(ws.center) - np.asarray(ws.half) + 0.05
    hi = np.asarray(ws.center) + np.asarray(ws.half) - 0.05
    X, Y = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n))
    return np.stack([X, Y], -1).reshape(-1, 2)


def rel_diff(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def run_additions(ws, obs, goal):
    """Add obs one by one; return (max relative difference per step, modes, traces after build/end)."""
    pts = grid(ws)
    field = IncrementalField.build(World.build(ws, [], robot_radius=0.1, capacity=CAP), goal, pts)
    after_build = dict(TRACES)
    diffs, modes = [], []
    for o in obs:
        field = field.add_obstacle(o)
        ref = _potential_batch(field.world, field.goal, np.asarray(pts))
        diffs.append(rel_diff(field.phi, ref))
        modes.append(field.last_mode)
    return diffs, modes, after_build, dict(TRACES), field


def test_independent_stars_equal_from_scratch_without_recompiling():
    ws, obs = random_stars(3, 30, avoid=(1.0, 1.0))
    diffs, modes, before, after, field = run_additions(ws, obs, (1.0, 1.0))
    assert field.world.n_trees == 30 and set(modes) == {"star"}  # the exact Ψ_α log-add path every time
    assert max(diffs) < 1e-9, diffs
    assert after == before  # no compilation after the build, let alone after the first update
    assert before.get("update", 0) >= 1
    # φ changed with every addition (the update is not a no-op): the last obstacle's slot is used
    assert np.asarray(field.cache.log_b)[:, 29].min() < 0


def test_overlapping_forest_equals_from_scratch_without_recompiling():
    ws, obs = random_forest(0, 30, 3, (7.0, 7.0), gap=0.25, inflate=0.1)
    free_goal = grid(ws, 40)
    full = World.build(ws, obs, robot_radius=0.1, capacity=CAP)
    goal = free_goal[np.flatnonzero(full.is_free_np(free_goal))[0]]
    diffs, modes, before, after, field = run_additions(ws, obs, goal)
    assert field.world.n_obstacles == 30 and field.world.max_depth >= 2
    assert "full" in modes and max(diffs) < 1e-9, diffs
    assert after == before
    # the fast forest update kept the generator's trees: leaves of the obstacle they overlap
    assert field.world.n_trees == full.n_trees


def test_recentred_world_equals_from_scratch():
    """World.build(recentre=True) (htjax.fields.model_alpha): a wall, then a star and its leaf, added one by
    one to a wall of two_walls' room; the cached φ equals the from-scratch φ (the goal's α is read afresh)."""
    ws = Squircle((3.0, 1.5), (6.0, 3.0), 0.0, 0.99)
    world = World.build(ws, [Squircle((2.0, 0.7), (0.2, 2.2), 0.0, 0.99)], robot_radius=0.1, capacity=8,
                        recentre=True)
    pts = grid(ws)
    field = IncrementalField.build(world, (1.0, 0.5), pts)
    for sq in (Squircle((4.0, 2.3), (0.2, 2.2), 0.0, 0.99), Squircle((4.5, 1.0), (0.4, 0.4), 0.0, 0.9),
               Squircle((4.75, 1.0), (0.4, 0.2), 0.0, 0.9)):
        field = field.add_obstacle(sq)
        assert field.world.recentre
        assert rel_diff(field.phi, _potential_batch(field.world, field.goal, np.asarray(pts))) < 1e-9
    assert field.world.n_trees == 1 and field.world.n_obstacles == 4


def test_validation():
    ws, obs = random_stars(0, 2)
    w = World.build(ws, obs[:1], robot_radius=0.1, capacity=CAP)  # the shapes of the tests above: no compile
    field = IncrementalField.build(w, (1.0, 1.0), grid(ws))
    with pytest.raises(ValueError, match="exactly one obstacle"):
        field.with_world(World.build(ws, obs, capacity=CAP).add_obstacle(Squircle((6.0, 6.0), (0.2, 0.2))))
    with pytest.raises(ValueError, match=r"covers the goal \(1\.0, 1\.0\)"):
        field.add_obstacle(Squircle((1.0, 1.0), (0.3, 0.3)))
    with pytest.raises(ValueError, match="points"):
        IncrementalField.build(w, (1.0, 1.0), np.zeros((3, 3)))
    assert htjax.World is World


def test_fast_add_obstacle_matches_build():
    """The fast path of World.add_obstacle keeps the forest World.build would make: identical arrays for
    independent stars (δ, K, sphere radii, purge order), the same trees and overlap edges for a forest."""
    ws, obs = random_stars(1, 12, avoid=(1.0, 1.0))
    inc = World.build(ws, [], robot_radius=0.1, capacity=16)
    for o in obs:
        inc = inc.add_obstacle(o)
    ref = World.build(ws, obs, robot_radius=0.1, capacity=16)
    for name in (
        "centers",
        "half",
        "theta",
        "kappa",
        "active",
        "parent",
        "depth",
        "p",
        "sphere_radius",
        "order",
        "order_mask",
        "rank",
        "delta",
        "K",
        "rho0",
    ):
        np.testing.assert_allclose(
            np.asarray(getattr(inc, name)), np.asarray(getattr(ref, name)), rtol=1e-12, err_msg=name
        )
    ws, obs = random_forest(2, 14, 3, (6.0, 6.0), gap=0.25, inflate=0.1)
    inc = World.build(ws, [], robot_radius=0.1, capacity=16)
    for o in obs:
        inc = inc.add_obstacle(o)
    ref = World.build(ws, obs, robot_radius=0.1, capacity=16)

    def edges(w):
        par = np.asarray(w.parent)[: w.n_obstacles]
        return {frozenset((i, int(p))) for i, p in enumerate(par) if p >= 0}

    assert edges(inc) == edges(ref) and inc.n_trees == ref.n_trees and float(inc.K) == float(ref.K)
    assert np.array_equal(np.asarray(inc.parent) == -2, np.asarray(ref.parent) == -2)  # the same walls
