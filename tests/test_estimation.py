"""Estimation (SPEC §11): IoU of fitted squircles with random true ones scanned from several poses
(noise-free ≥ 0.9 once ≥ 60% of the boundary was seen, ≥ 0.8 at σ = 0.01 m), decomposition of a cluster
one squircle cannot fit, estimates never covering the robot or a region, the oracle mode."""

import jax
import numpy as np
import pytest

from htjax.estimation import (
    EstimationConfig,
    Mapper,
    _distance_np,
    _to_squircle,
    boundary_coverage,
    cluster_scan,
    covers,
    iou,
    perceive,
)
from htjax.lidar import Obstacles, scan
from htjax.shapes import Squircle


def scan_until_covered(truth: Squircle, seed: int, noise: float, coverage: float = 0.6, max_scans: int = 8):
    """Scan ``truth`` from poses around it until the noise-free hits cover ``coverage`` of its boundary;
    returns (IoU of the best track, coverage, number of tracks)."""
    rng = np.random.default_rng(seed)
    obs = Obstacles.from_squircles([truth])
    mapper = Mapper()
    seen = np.zeros((0, 2))
    ang = rng.uniform(0, 2 * np.pi)
    cov = 0.0
    for k in range(max_scans):
        ang += rng.uniform(0.6, 1.2)
        dist = max(truth.half) + rng.uniform(0.3, 0.6)
        pose = (
            truth.center[0] + dist * np.cos(ang),
            truth.center[1] + dist * np.sin(ang),
            rng.uniform(-3, 3),
        )
        s = scan(obs, pose, noise=noise, key=jax.random.key(1000 * seed + k))
        hit = np.asarray(s.obstacle) >= 0
        dirs = np.stack([np.cos(np.asarray(s.angles)), np.sin(np.asarray(s.angles))], -1)
        seen = np.concatenate([seen, (np.asarray(pose[:2]) + np.asarray(s.true_ranges)[:, None] * dirs)[hit]])
        mapper.update(s)
        cov = boundary_coverage(truth, seen)
        if cov >= coverage:
            break
    best = max((iou(t.squircle, truth) for t in mapper.tracks), default=0.0)
    return best, cov, len(mapper.tracks)


def random_truth(rng) -> Squircle:
    a, b = rng.uniform(0.1, 0.5, 2)
    return Squircle(
        tuple(rng.uniform(-1, 1, 2)), (2 * a, 2 * b), rng.uniform(-np.pi, np.pi), rng.uniform(0.0, 0.98)
    )


@pytest.mark.slow
@pytest.mark.parametrize("noise, threshold", [(0.0, 0.9), (0.01, 0.8)])
def test_iou_of_random_squircles(noise, threshold):
    rng = np.random.default_rng(7 if noise else 3)
    stats = [scan_until_covered(random_truth(rng), seed, noise) for seed in range(5)]
    ious = np.array([s[0] for s in stats])
    print(
        f"σ={noise}: IoU min {ious.min():.3f} median {np.median(ious):.3f} mean {ious.mean():.3f}; "
        f"coverage {[round(s[1], 2) for s in stats]}; tracks {[s[2] for s in stats]}"
    )
    assert all(s[1] >= 0.6 for s in stats)
    assert ious.min() >= threshold, ious


def test_l_shaped_cluster_is_split_and_never_covers_the_robot_or_a_region():
    # two walls meeting at a right angle, seen from inside the corner: one squircle cannot fit the L
    # without covering the sensor's free space
    walls = [Squircle((0.0, 0.5), (1.2, 0.06), 0.0, 0.95), Squircle((0.57, 0.0), (0.06, 1.0), 0.0, 0.95)]
    pose = (0.1, 0.05, 0.0)
    s = scan(Obstacles.from_squircles(walls), pose)
    clusters = cluster_scan(s)
    assert len(clusters) == 1  # one connected cluster of hits
    region = (0.0, 0.75, 0.1)  # a region disc just behind the horizontal wall
    per = perceive(s, mode="estimate", keep_free=[(*pose[:2], 0.1), region])
    accepted = [e for e in per.estimates if e.accepted]
    assert len(accepted) >= 2  # decomposed
    for e in accepted:
        assert not covers(e.squircle, [(*pose[:2], 0.1), region])
        assert e.rms <= 0.02
    # together the estimates explain the hits: ≥ 90% lie on (within 2 cm of) or inside an estimate
    d = np.min([_distance_np(clusters[0], e.squircle) for e in accepted], axis=0)
    assert np.mean(d < 0.02) >= 0.9


def test_oracle_mode_and_known_obstacles():
    truth = [
        Squircle((0.6, 0.0), (0.3, 0.3), 0.0, 0.9),
        Squircle((-0.5, 0.5), (0.4, 0.2), 0.4, 0.5),
        Squircle((3.0, 3.0), (0.3, 0.3), 0.0, 0.9),
    ]
    s = scan(Obstacles.from_squircles(truth), (0.0, 0.0, 0.0))
    per = perceive(s, mode="oracle", truth=truth)
    assert per.indices == [0, 1] and per.new == truth[:2]
    assert perceive(s, truth[:1], mode="oracle", truth=truth).new == truth[1:2]
    # estimate mode: clusters lying on known obstacles add nothing new
    est = perceive(s, truth[:2], mode="estimate")
    assert est.new == [] and est.clusters == []
    with pytest.raises(ValueError, match="truth"):
        perceive(s, mode="oracle")
    with pytest.raises(ValueError, match="mode"):
        perceive(s, mode="guess")


def test_l_corner_seen_from_outside_is_two_slabs_not_one_box():
    """An L-shaped wall corner seen from its convex side fits one box as well as two walls; the box would
    claim the unseen inside of the L (in `office` such boxes closed passages). The cluster is split at the
    corner and the two thin fits replace the box: each explains its arm, neither covers what the lidar saw
    free, and together they claim well under half the box's area."""
    from htjax.estimation import free_samples, is_hollow

    walls = [Squircle((0.0, 0.5), (1.2, 0.1), 0.0, 0.99), Squircle((0.55, 0.0), (0.1, 1.1), 0.0, 0.99)]
    pose = (1.0, 0.9, 0.0)  # outside the convex corner at (0.6, 0.55)
    s = scan(Obstacles.from_squircles(walls), pose)
    (cluster,) = cluster_scan(s)
    per = perceive(s, mode="estimate", keep_free=[(*pose[:2], 0.15)])
    fits = [e for e in per.estimates if e.accepted]
    assert len(fits) == 2
    box = Squircle((0.3, 0.25), (0.6, 0.6), 0.0, 0.99)  # the one box the corner's points also lie on
    area = sum(e.squircle.size[0] * e.squircle.size[1] for e in fits)
    assert area < 0.5 * box.size[0] * box.size[1], area
    free = free_samples(s)
    for e in fits:
        assert e.rms <= 0.02 and min(e.squircle.size) <= 0.12  # a slab: the unseen side gets the minimum
        assert np.min(_distance_np(free, e.squircle)) > -0.01  # behind what the lidar saw
        assert not is_hollow(e, e.points, EstimationConfig())
        assert max(iou(e.squircle, w) for w in walls) > 0.5
    d = np.min([_distance_np(cluster, e.squircle) for e in fits], axis=0)
    assert np.mean(np.abs(d) < 0.02) >= 0.9


def test_a_cluster_spanning_two_tracks_joins_them_instead_of_being_fitted_again(monkeypatch):
    """The L corner of the test above, scanned again from nearby: its one cluster lies mostly on one arm,
    so as a whole it joins that arm's track, whose refit with the other arm's points fails; the cluster was
    then fitted afresh and split into the same two pieces at every scan. It is cut into its runs on the
    two tracks instead: no new-cluster fit, still two tracks, each run on its own arm."""
    import htjax.estimation as E

    walls = [Squircle((0.0, 0.5), (1.2, 0.1), 0.0, 0.99), Squircle((0.55, 0.0), (0.1, 1.1), 0.0, 0.99)]
    obs = Obstacles.from_squircles(walls)
    mapper = Mapper()
    mapper.update(scan(obs, (1.0, 0.9, 0.0)), keep_free=[(1.0, 0.9, 0.15)])
    assert len(mapper.tracks) == 2
    s = scan(obs, (1.03, 0.86, 0.0))
    (cluster,) = cluster_scan(s)
    parts = mapper._assign([cluster])
    assert len(parts) == 2 and {t.id for _, t in parts} == {t.id for t in mapper.tracks}
    assert sum(len(c) for c, _ in parts) >= 0.9 * len(cluster)
    for c, t in parts:
        assert np.percentile(np.abs(_distance_np(c, t.squircle)), 90) < 0.02
    calls = []
    monkeypatch.setattr(E, "estimate_clusters", lambda *a, **k: calls.append(a) or [])
    mapper.update(s, keep_free=[(1.03, 0.86, 0.15)])
    assert not calls and len(mapper.tracks) == 2


def test_an_estimate_closing_an_overlap_cycle_is_cut_back_to_touch():
    """Two walls a and b and a beam c over both tops form one tree in the robot's configuration space; an
    estimate n bridging a and b lower down would close a cycle (no star forest: the world refuses it and the
    obstacle would stay unknown). fit_into_forest pulls one side of n back until it only touches b: the
    result lies inside n, keeps its overlap with a, and the forest builds."""
    from htjax.estimation import fit_into_forest
    from htjax.forest import build_forest, overlaps

    r = 0.1
    ws = Squircle((2.0, 2.0), (4.0, 4.0), 0.0, 0.99)
    a = Squircle((1.0, 2.0), (0.1, 1.0), 0.0, 0.99)
    b = Squircle((2.0, 2.0), (0.1, 1.0), 0.0, 0.99)
    c = Squircle((1.5, 2.6), (1.2, 0.1), 0.0, 0.99)
    n = Squircle((1.5, 2.0), (1.2, 0.1), 0.0, 0.99)
    grown = lambda sqs: [o.grown(r) for o in sqs]  # noqa: E731  (as World.build and fit_into_forest grow them)
    build_forest(grown([a, b, c]), ws.inflated(-r))  # a tree
    with pytest.raises(ValueError, match="cycle"):
        build_forest(grown([a, b, c, n]), ws.inflated(-r))
    cut = fit_into_forest(n, [a, b, c], ws, r)
    assert cut is not None and cut != n
    build_forest(grown([a, b, c, cut]), ws.inflated(-r))  # a forest again
    # only cut back (the squircle's corner rounding changes with its aspect: < 1 cm)
    assert np.all(_distance_np(cut.boundary(256), n) < 0.01)
    assert cut.size[0] * cut.size[1] < n.size[0] * n.size[1]
    assert overlaps(cut.grown(r), a.grown(r)) != overlaps(cut.grown(r), b.grown(r))
    far = b if overlaps(cut.grown(r), a.grown(r)) else a
    assert overlaps(cut.grown(r + 2e-3), far.grown(r))  # touching: no passage between them
    # an estimate that closes no cycle is kept as it is
    assert fit_into_forest(c, [a, b], ws, r) == c


def test_a_cut_back_keeps_the_overlaps_that_close_no_cycle():
    """n overlaps a star x, its leaf y (one tree: a cycle) and a star z of another tree. Breaking the cycle
    needs one of x and y cut away, not z: the cut keeps its overlap with z (until 2026-12-25 every overlap but
    one was cut, and the pieces left touching made notches: in a random world two estimates of one ellipse,
    cut back to touch, left a notch 5 cm deep in front of its lidar hits, the field led the robot into it and
    the mission gave up every region)."""
    from htjax.estimation import fit_into_forest
    from htjax.forest import build_forest, overlaps

    ws = Squircle((2.0, 2.0), (4.0, 4.0), 0.0, 0.99)
    x = Squircle((1.0, 1.0), (1.6, 0.3), 0.0, 0.9)
    y = Squircle((1.45, 1.5), (0.3, 0.9), 0.0, 0.9)
    z = Squircle((0.75, 1.55), (0.3, 0.3), 0.0, 0.9)
    n = Squircle((1.2, 1.35), (0.8, 0.5), 0.0, 0.9)
    assert all(overlaps(n, o) for o in (x, y, z)) and not overlaps(z, x) and not overlaps(z, y)
    cut = fit_into_forest(n, [x, y, z], ws, 0.0)
    assert cut is not None and cut != n
    assert overlaps(cut, z) and overlaps(cut, x) != overlaps(cut, y)
    build_forest([x, y, z, cut], ws)  # a forest: z's tree joined x's through the cut estimate


def test_a_cut_too_deep_for_the_depth_capacity_gives_way_to_a_smaller_valid_one():
    """x is a star and y its leaf; n overlaps both (a cycle). Cut back to touch x (keeping y) n keeps more of
    its area but hangs below y at depth 2; cut back to touch y it is a second leaf of x (depth 1). With a
    depth capacity of 2 (depths 0 and 1) the larger cut is invalid and the smaller one must be returned: it
    was dropped (None), and a random world's estimate-mode mission then never knew a beam that closed a
    pocket; its robot stood at the beam's hits until every region was given up."""
    from htjax.estimation import fit_into_forest
    from htjax.forest import build_forest

    ws = Squircle((2.0, 2.0), (4.0, 4.0), 0.0, 0.99)
    x = Squircle((1.0, 1.0), (1.6, 0.3), 0.0, 0.9)
    y = Squircle((1.45, 1.5), (0.3, 0.9), 0.0, 0.9)
    n = Squircle((1.2, 1.35), (0.8, 0.5), 0.0, 0.9)
    free = fit_into_forest(n, [x, y], ws, 0.0)  # no depth limit: the largest cut, below y
    assert free is not None and build_forest([x, y, free], ws).depth[2] == 2
    deep_enough = fit_into_forest(n, [x, y], ws, 0.0, depth_capacity=2)
    assert deep_enough is not None
    f = build_forest([x, y, deep_enough], ws)
    assert f.depth[2] == 1 and f.parent[2] == 0
    assert deep_enough.size[0] * deep_enough.size[1] < free.size[0] * free.size[1]


@pytest.mark.slow
def test_refits_do_not_grow_a_box_over_unseen_space():
    """In `cluttered` the robot passes left of obstacles 1 and 2 (poses of the estimate-mode mission, seed
    0): the points of obstacle 1's tip joined the track of obstacle 2's left face and the refit grew a
    0.86 × 0.73 box over free space between them and obstacle 5 (only 35% of it inside the truth), which
    closed the passage to d4. Refits and merges that claim much more area than their seen boundary needs
    with under ``seen_min`` of their perimeter seen are refused (claims_unseen): every estimate lies on
    the truth, and the free space right of obstacle 2 stays free."""
    from htjax.estimation import claims_unseen
    from htjax.scenario import load_scenario
    from htjax.shapes import beta_np, interior_samples_np

    sc = load_scenario("cluttered")
    obs = Obstacles.from_squircles(list(sc.obstacles), sc.workspace)
    poses = [[0.769, 1.111, 2.28], [0.58, 1.354, 2.169], [0.488, 1.605, 1.789], [0.435, 1.904, 1.74],
             [0.378, 2.183, 1.746]]
    cfg = EstimationConfig()
    mapper = Mapper(workspace=sc.workspace, config=cfg)
    for p in poses:
        mapper.update(scan(obs, tuple(p)), keep_free=[(p[0], p[1], 0.15)])
    assert len(mapper.tracks) >= 3
    for t in mapper.tracks:
        q = interior_samples_np(t.squircle, 90, 12)
        inside = np.zeros(len(q), bool)
        for o in sc.obstacles:
            inside |= beta_np(q, o.inflated(0.05)) < 0
        assert inside.mean() >= 0.9, (t.id, t.squircle, inside.mean())
        assert not claims_unseen(t.squircle, t.points, cfg)
    gap = np.stack(np.meshgrid(np.linspace(1.15, 1.45, 7), np.linspace(2.0, 2.4, 9)), -1).reshape(-1, 2)
    for o in sc.obstacles:  # the probe is free in truth
        assert np.all(beta_np(gap, o) > 0)
    for t in mapper.tracks:
        assert np.all(_distance_np(gap, t.squircle) > 0), t.squircle


def test_claims_unseen_tells_a_face_and_a_tip_from_a_box_seen_on_two_faces():
    """A box seen on half its boundary (kept); a box over an L of two walls (refused); a box over one face and
    a few points of a neighbour's corner explains a quarter of it and claims unseen area (refused); a
    slab on one face claims nothing."""
    from htjax.estimation import claims_unseen, seen_boundary

    cfg = EstimationConfig()
    box = Squircle((0.0, 0.0), (0.7, 0.35), 0.3, 0.95)
    # a long face and the halves of the short ones: the view from one side, a little off its normal
    half = box.boundary(400)[:200]
    assert not claims_unseen(box, half, cfg)
    face = np.stack([np.full(40, 0.8), np.linspace(1.75, 2.55, 40)], -1)
    tip = np.array([[0.80, 1.78], [0.82, 1.76], [0.85, 1.75], [0.9, 1.745], [0.95, 1.745]])
    hollow = Squircle((1.165, 2.12), (0.86, 0.73), -1.537, 0.958)  # the box the refit grew (cluttered)
    pts = np.concatenate([face, tip])
    assert seen_boundary(hollow, pts) < 0.35 * 2 * (0.86 + 0.73)
    assert claims_unseen(hollow, pts, cfg)
    slab = Squircle((0.85, 2.15), (0.1, 0.8), 0.0, 0.95)
    assert not claims_unseen(slab, face, cfg)
    # an L of two walls seen from outside (office, below d2's room): the left face of the short arm and the
    # bottom face of the long one look like a box's corner; the box over them is 0.8 m deep: refused
    arm = np.stack([np.full(40, 5.62), np.linspace(2.1, 2.85, 40)], -1)
    base = np.stack([np.linspace(5.62, 7.3, 90), np.full(90, 2.1)], -1)
    l_box = Squircle((6.46, 2.5), (1.68, 0.79), 0.013, 0.98)
    l_pts = np.concatenate([arm, base])
    assert seen_boundary(l_box, l_pts) > 0.4 * 2 * (1.68 + 0.79)  # as much seen as of a box's corner
    assert claims_unseen(l_box, l_pts, cfg)
    assert not claims_unseen(l_box, l_pts, EstimationConfig(max_depth=10.0))  # it is the depth that tells
    # a solid box seen on the same two faces, 0.5 m deep (office's free-standing obstacle): kept
    solid = Squircle((5.9, 2.35), (0.6, 0.5), 0.0, 0.98)
    arm2 = np.stack([np.full(30, 5.6), np.linspace(2.1, 2.6, 30)], -1)
    base2 = np.stack([np.linspace(5.6, 6.2, 40), np.full(40, 2.1)], -1)
    assert not claims_unseen(solid, np.concatenate([arm2, base2]), cfg)


def test_dedup_and_nearest_agree_with_direct_evaluations():
    """The vectorised helpers against plain loops: _dedup keeps the first point of every grid cell, in the
    input's order (negative coordinates and repeated points included); _nearest keeps the m free samples
    nearest to every 4th cluster point."""
    from htjax.estimation import _dedup, _nearest

    rng = np.random.default_rng(3)
    for n, spread, cell in ((1, 1.0, 0.02), (7, 0.03, 0.02), (400, 2.0, 0.02), (900, 0.5, 0.005)):
        pts = rng.uniform(-spread, spread, (n, 2)) + rng.uniform(-3, 3, 2)
        pts = np.concatenate([pts, pts[: n // 3]])[rng.permutation(n + n // 3)]
        first = {}
        for k, p in enumerate(pts):
            first.setdefault((int(np.floor(p[0] / cell)), int(np.floor(p[1] / cell))), k)
        assert np.array_equal(_dedup(pts, cell), pts[sorted(first.values())])
    free, cluster = rng.uniform(0, 4, (700, 2)), rng.uniform(1, 2, (50, 2))
    d = np.array([min(np.hypot(*(f - c)) for c in cluster[::4]) for f in free])
    kept = _nearest(free, cluster, 100)
    assert len(kept) == 100
    assert {tuple(p) for p in kept} == {tuple(p) for p in free[np.argsort(d)[:100]]}
    assert np.array_equal(_nearest(free[:80], cluster, 100), free[:80])


def test_far_off_parameters_map_to_the_limits_without_overflow_warnings():
    """The fit's unconstrained parameters (log half-widths, logit curvature) at ±800, where exp overflows:
    half-widths clipped to a_max, s at its limits 0 and 0.99, and no RuntimeWarning (it surfaced in CI)."""
    import warnings

    config = EstimationConfig()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lo = _to_squircle(np.array([1.0, 2.0, 800.0, -800.0, 0.3, -800.0]), config, 0.5)
        hi = _to_squircle(np.array([1.0, 2.0, 0.0, 0.0, 0.3, 800.0]), config, 0.5)
    assert lo.size == (1.0, config.min_width) and lo.s == 0.0 and lo.center == (1.0, 2.0)
    assert hi.s == 0.99
