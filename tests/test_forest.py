"""SPEC §2 forest construction: trees, roots, walls, p_i, and rejection of cycles."""

import numpy as np
import pytest

from htjax.forest import ROOT, WORKSPACE, build_forest
from htjax.shapes import Squircle, beta_np

WS = Squircle((2.5, 2.5), (5.0, 5.0), 0.0, 0.99)


def test_office_structure(scenarios):
    w = scenarios["office"].world
    parent = np.asarray(w.parent)[: w.n_obstacles]
    # 14 wall pieces of the reference file plus the 0.2 m box by the right wall (inflated, it crosses the
    # boundary)
    assert np.sum(parent == WORKSPACE) == 9  # pieces touching the boundary directly
    assert np.sum(parent >= 0) == 7  # pieces hanging off walls, and the two-box tree
    assert w.n_trees == 6 and w.max_depth == 3


def test_chain_and_common_centres_inside_overlaps():
    a = Squircle((1.0, 1.0), (1.0, 0.4), 0.0, 0.9)
    b = Squircle((1.6, 1.3), (0.3, 0.8), 0.0, 0.9)
    c = Squircle((1.6, 1.8), (0.8, 0.3), 0.2, 0.9)
    f = build_forest([a, b, c], WS)
    assert f.parent.tolist() == [ROOT, 0, 1] or f.parent.tolist()[0] in (1, ROOT)
    obs = [a, b, c]
    for i in range(3):
        if f.parent[i] >= 0:
            p = f.center_common[i]
            assert beta_np(p, obs[i]) < 0 and beta_np(p, obs[f.parent[i]]) < 0
    assert list(f.purge_order) == sorted(f.purge_order, key=lambda i: -f.depth[i])


def test_wall_common_centre_lies_outside_the_workspace():
    wall = Squircle((2.5, 0.2), (0.3, 1.0), 0.0, 0.99)
    f = build_forest([wall], WS)
    assert f.parent[0] == WORKSPACE
    p = f.center_common[0]
    assert beta_np(p, wall) < 0 and beta_np(p, WS) > 0


def test_cycles_are_rejected_with_the_obstacles_named():
    a = Squircle((1.0, 1.0), (1.2, 0.3), 0.0, 0.9)
    b = Squircle((1.4, 1.4), (0.3, 1.2), 0.0, 0.9)
    c = Squircle((0.6, 1.4), (0.3, 1.2), 0.0, 0.9)
    d = Squircle((1.0, 1.8), (1.2, 0.3), 0.0, 0.9)
    with pytest.raises(ValueError, match=r"obstacles \[0, 1, 2, 3\] overlap in a cycle"):
        build_forest([a, b, c, d], WS)


def test_two_walls_joined_inside_make_a_cycle():
    a = Squircle((1.0, 0.3), (0.3, 1.2), 0.0, 0.9)
    b = Squircle((1.8, 0.3), (0.3, 1.2), 0.0, 0.9)
    bridge = Squircle((1.4, 0.8), (1.2, 0.3), 0.0, 0.9)
    with pytest.raises(ValueError, match="cycle with the workspace boundary"):
        build_forest([a, b, bridge], WS)


def test_obstacle_outside_the_workspace():
    with pytest.raises(ValueError, match="entirely outside"):
        build_forest([Squircle((9.0, 9.0), (0.5, 0.5))], WS)
