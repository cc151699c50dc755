"""Estimation (SPEC §11): IoU of fitted squircles with random true ones scanned from several poses
(noise-free ≥ 0.9 once ≥ 60% of the boundary was seen, ≥ 0.8 at σ = 0.01 m), decomposition of a cluster
one squircle cannot fit, estimates never covering the robot or a region, the oracle mode."""

import jax
import numpy as np
import pytest

from htjax.estimation import Mapper, _distance_np, boundary_coverage, cluster_scan, covers, iou, perceive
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
