"""SPEC §2 forest construction: trees, roots, walls, p_i, and rejection of cycles."""

import numpy as np
import pytest

from htjax.forest import ROOT, WORKSPACE, build_forest, overlaps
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
    with pytest.raises(ValueError, match=r"obstacles \[0, 1, 2, 3\] overlap in a cycle \(1 – 0 – 2 – 3 – 1;"):
        build_forest([a, b, c, d], WS)


def test_a_cycle_is_named_apart_from_the_rest_of_its_group():
    """The error names the obstacles of one cycle, in order round it, and the group they lie in separately:
    a group of 22 walls and stars gave all 22 as "overlapping in a cycle" until 2026-12-25."""
    a = Squircle((1.0, 1.0), (1.2, 0.3), 0.0, 0.9)
    b = Squircle((1.4, 1.4), (0.3, 1.2), 0.0, 0.9)
    c = Squircle((0.6, 1.4), (0.3, 1.2), 0.0, 0.9)
    d = Squircle((1.0, 1.8), (1.2, 0.3), 0.0, 0.9)
    tail = Squircle((1.0, 2.3), (0.3, 1.0), 0.0, 0.9)  # overlaps d only: in the group, not in the cycle
    with pytest.raises(ValueError) as err:
        build_forest([tail, d, c, b, a], WS)
    msg = str(err.value)
    assert msg.startswith("obstacles [1, 2, 3, 4] overlap in a cycle (") and "with the workspace" not in msg
    ring = [int(k) for k in msg[msg.index("(") + 1:msg.index(",", msg.index("("))].split(" – ")]
    assert ring[0] == ring[-1] and sorted(ring[:-1]) == [1, 2, 3, 4]
    obs = [tail, d, c, b, a]
    assert all(overlaps(obs[i], obs[j]) for i, j in zip(ring, ring[1:], strict=False))  # neighbours overlap
    assert "one cycle in the group [0, 1, 2, 3, 4]" in msg


def test_two_walls_joined_inside_make_a_cycle():
    a = Squircle((1.0, 0.3), (0.3, 1.2), 0.0, 0.9)
    b = Squircle((1.8, 0.3), (0.3, 1.2), 0.0, 0.9)
    bridge = Squircle((1.4, 0.8), (1.2, 0.3), 0.0, 0.9)
    ring = "workspace boundary – 0 – 2 – 1 – workspace boundary"
    with pytest.raises(ValueError, match=f"cycle with the workspace boundary .{ring}; .*shorten wall 0 or 1"):
        build_forest([a, b, bridge], WS)


def test_two_walls_meeting_in_a_corner_make_a_cycle_and_the_error_says_what_to_change():
    """An L-shaped corner of two walls that both reach the boundary; one shortened to stay inside the
    workspace hangs from the other (a wall tree of depth 2)."""
    along = Squircle((0.5, 0.1), (1.0, 0.3), 0.0, 0.9)
    up = Squircle((0.1, 0.5), (0.3, 1.0), 0.0, 0.9)
    fix = "shorten wall 0 or 1 so that it stays inside the workspace: it then hangs from the other"
    with pytest.raises(ValueError, match=fix):
        build_forest([along, up], WS)
    f = build_forest([along, Squircle((0.25, 0.6), (0.3, 0.8), 0.0, 0.9)], WS)
    assert list(f.parent) == [WORKSPACE, 0] and list(f.depth) == [1, 2]


def test_obstacle_outside_the_workspace():
    with pytest.raises(ValueError, match="entirely outside"):
        build_forest([Squircle((9.0, 9.0), (0.5, 0.5))], WS)
