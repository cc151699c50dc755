"""Lidar (paper eq. [5]): hits lie on true boundaries, no ray passes through an obstacle (thin walls at
grazing angles included), oracle indices, noise, validation."""

import jax
import numpy as np
import pytest

import htjax
from htjax.lidar import NO_HIT, WORKSPACE_HIT, Obstacles, scan
from htjax.shapes import Squircle, beta_np

WS = Squircle((0.0, 0.0), (6.0, 6.0), 0.0, 0.99)
# 0.05 m thick walls at several angles, plus a few squircles; poses close to the walls' faces and ends
WALLS = [
    Squircle((0.0, 0.5), (2.0, 0.05), 0.0, 0.99),
    Squircle((1.6, -0.8), (1.5, 0.05), 1.1, 0.95),
    Squircle((-1.5, -1.2), (0.05, 1.6), 0.3, 0.9),
    Squircle((-0.6, -0.7), (0.4, 0.3), 0.7, 0.6),
    Squircle((0.9, 1.6), (0.5, 0.5), 0.0, 0.0),
]
POSES = [
    (-1.2, 0.56, 0.0),
    (1.05, 0.5251, 0.01),
    (0.0, 0.3, 1.3),
    (2.2, -0.2, -2.0),
    (-1.35, -2.05, 0.5),
    (-0.9, 0.0, 0.0),
    (0.6, 1.0, 0.0),
]


def first_inside(obs, p, dirs, r_max, step=5e-4):
    """Brute force: per ray, the first sample t (every ``step`` m) along p + t d in an obstacle, or inf."""
    t = np.arange(0.0, r_max, step)
    pts = p + t[None, :, None] * dirs[:, None, :]
    inside = np.zeros(pts.shape[:2], bool)
    for o in obs:
        inside |= beta_np(pts, o) < 0
    return np.where(inside.any(axis=1), t[np.argmax(inside, axis=1)], np.inf)


@pytest.fixture(scope="module")
def thin_scans():
    obs = Obstacles.from_squircles(WALLS, WS)
    return [scan(obs, pose, resolution_deg=0.5, max_range=1.5) for pose in POSES]


def test_hits_lie_on_true_boundaries(thin_scans, scenarios):
    scans = [(WALLS, s) for s in thin_scans]
    for name, pose in (("cluttered", (0.4, 0.4, 0.0)), ("office", None), ("hardware", None)):
        sc = scenarios[name]
        pose = pose or tuple(sc.start)
        scans.append((sc.world.raw_obstacles(), scan(sc.world, pose)))
    n_checked = 0
    for obs, s in scans:
        pts, idx = np.asarray(s.points), np.asarray(s.obstacle)
        for k in np.flatnonzero(idx >= 0):
            assert abs(beta_np(pts[k], obs[idx[k]])) < 1e-6
            # and outside (or on) every other obstacle: the first boundary, not a later one
            assert all(beta_np(pts[k], o) > -1e-6 for o in obs)
            n_checked += 1
        assert np.all(np.asarray(s.ranges)[idx == NO_HIT] == s.max_range)
    assert n_checked > 500


def test_no_ray_passes_through_thin_walls_at_grazing_angles(thin_scans):
    for pose, s in zip(POSES, thin_scans, strict=True):
        p = np.asarray(pose[:2])
        assert all(beta_np(p, o) > 0 for o in WALLS)
        a, r, idx = np.asarray(s.angles), np.asarray(s.true_ranges), np.asarray(s.obstacle)
        dirs = np.stack([np.cos(a), np.sin(a)], -1)
        t_ref = first_inside(WALLS, p, dirs, s.max_range)
        # the brute force never finds an obstacle point before the lidar's hit ...
        assert np.all(t_ref >= r - 1e-9)
        # ... and every ray it sees entering an obstacle was stopped by one, no later than that
        assert np.all((idx >= 0) | ~np.isfinite(t_ref)) and np.all(r <= t_ref + 1e-9)


def test_rays_clipping_thin_wall_corners_are_stopped():
    """Rays along a tangent of a 0.05 m wall, shifted 10 µm inwards: chords of ~0.1–1 mm at the corners."""
    obs = Obstacles.from_squircles(WALLS[:3])
    n_tested = 0
    for j, w in enumerate(WALLS[:3]):
        b = w.boundary(720)
        eps = 1e-7
        gx = (beta_np(b + [eps, 0], w) - beta_np(b - [eps, 0], w)) / (2 * eps)
        gy = (beta_np(b + [0, eps], w) - beta_np(b - [0, eps], w)) / (2 * eps)
        normal = np.stack([gx, gy], -1)
        normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
        tangent = np.stack([-normal[:, 1], normal[:, 0]], -1)
        start = b - 0.3 * tangent - 1e-5 * normal
        ok = np.all([beta_np(start, o) > 0 for o in WALLS[:3]], axis=0)
        for k in np.flatnonzero(ok)[::7]:
            s = scan(obs, (*start[k], np.arctan2(*tangent[k][::-1])), resolution_deg=90.0, max_range=1.0)
            assert int(s.obstacle[0]) == j and float(s.true_ranges[0]) <= 0.3 + 1e-4, (j, k)
            n_tested += 1
    assert n_tested >= 30


def test_oracle_indices_noise_and_workspace():
    obs = Obstacles.from_squircles(WALLS, WS)
    s0 = scan(obs, POSES[0], max_range=4.0)
    assert set(np.unique(np.asarray(s0.obstacle))) >= {0, WORKSPACE_HIT}
    key = jax.random.key(1)
    s1 = scan(obs, POSES[0], max_range=4.0, noise=0.01, key=key)
    hit = np.asarray(s1.hit)
    err = (np.asarray(s1.ranges) - np.asarray(s0.ranges))[hit]
    assert 0.007 < err.std() < 0.013 and abs(err.mean()) < 0.003
    assert np.array_equal(np.asarray(s1.true_ranges), np.asarray(s0.true_ranges))
    s2 = scan(obs, POSES[0], max_range=4.0, noise=0.01, key=key)
    assert np.array_equal(np.asarray(s1.ranges), np.asarray(s2.ranges))  # explicit key: reproducible
    assert np.asarray(s1.obstacle_hit).sum() == (np.asarray(s1.obstacle) >= 0).sum()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(pose=(0, 0)), "pose"),
        (dict(max_range=0.0), "max_range"),
        (dict(noise=-1.0), "noise"),
        (dict(noise=0.1), "PRNG key"),
        (dict(resolution_deg=0.0), "resolution_deg"),
    ],
)
def test_validation(kwargs, match):
    args = dict(pose=(0.0, 0.0, 0.0)) | kwargs
    with pytest.raises(ValueError, match=match):
        scan(WALLS, args.pop("pose"), **args)
    assert htjax.lidar.scan is scan


def test_sense_cli(tmp_path, capsys):
    from htjax.cli import main

    out, js = tmp_path / "s.png", tmp_path / "s.json"
    assert (
        main(
            [
                "sense",
                "cluttered",
                "--pose",
                "1.8",
                "2.1",
                "0.0",
                "--mode",
                "oracle",
                "--out",
                str(out),
                "--json",
                str(js),
            ]
        )
        == 0
    )
    import json

    summary = json.loads(js.read_text())
    assert out.stat().st_size > 10_000 and summary["n_rays"] == 360
    assert summary["obstacles_hit"] and len(summary["known"]) == len(summary["obstacles_hit"])
    capsys.readouterr()
    assert main(["sense", "cluttered", "--pose", "1.4511", "1.6134", "0.0", "--out", str(out)]) == 2
    assert "--pose (1.4511, 1.6134) is not in free space" in capsys.readouterr().err


@pytest.mark.parametrize("crowded", [False, True])
def test_candidate_pairs_give_the_all_pairs_ranges(crowded):
    """The scan root-finds only the (ray, obstacle) pairs whose segment meets the obstacle's circumscribed
    circle (htjax.lidar._entries); the all-pairs kernel gives the same entry distances (to ~1 ulp) and the
    same infinite ones. ``crowded``: eight overlapping disks round the sensor, more candidate pairs than the
    compact buffer holds (the all-pairs branch)."""
    import jax.numpy as jnp

    from htjax import lidar

    if crowded:
        ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
        obs = [Squircle((0.5 * np.cos(a), 0.5 * np.sin(a)), (1.0, 1.0), 0.0, 0.0) for a in ang]
        poses = [(0.0, 0.0, 0.3)]
    else:
        obs, poses = WALLS, POSES
    o = Obstacles.from_squircles(obs, WS)
    for pose in poses:
        p = jnp.asarray(pose[:2])
        a = pose[2] + 2 * np.pi * np.arange(360) / 360
        dirs = jnp.asarray(np.stack([np.cos(a), np.sin(a)], -1))
        R = jnp.asarray(1.0)
        count = int(np.asarray(lidar._candidates(o, p, dirs, R)).sum())
        assert (count > lidar.PAIRS_PER_RAY * 360) == crowded, count
        fast = np.asarray(jax.jit(lidar._entries)(o, p, dirs, R))
        full = np.asarray(jax.jit(lidar._entries_all)(o, p, dirs, R))
        full = np.where(np.asarray(o.active)[None], full, np.inf)
        fast = np.where(np.asarray(o.active)[None], fast, np.inf)
        np.testing.assert_array_equal(np.isfinite(fast), np.isfinite(full))
        assert np.isfinite(full).any()  # the pose sees something
        fin = np.isfinite(full)
        np.testing.assert_allclose(fast[fin], full[fin], rtol=1e-13, atol=1e-15)
