"""Simulated 2-D lidar against the true squircle world (paper eq. [5], SPEC §11).

A scan from pose (x, y, θ) casts ``n_rays`` rays at angles θ + 2πk/n_rays (default 360 rays, 1°) up to
``max_range`` (default 1 m, the paper's sensor) and returns, per ray, the first boundary point hit:

    r_k = min{ t ∈ [0, R] : β_j(p + t d_k) = 0 for some obstacle j,  or β₀(p + t d_k) = 0 }     [5]

Root finding is vectorised over rays × obstacles with a fixed number of iterations. Bracketing uses
convexity instead of sampling: a squircle's gauge g = sqrt(1 + β) is the Minkowski functional of a
convex set, so f(t) = g(p + t d) − 1 is convex along every ray. Golden-section search finds its minimum
t_m on [0, R] (60 iterations, ~1e-13 R); the ray meets the obstacle iff f(t_m) ≤ 0, and then the first
root lies in [0, t_m], where f decreases: bisection (64 iterations) and two Newton steps from the
inner side. Unlike a sampled bracket, this cannot skip an obstacle however thin it is or however grazing
the ray: any ray whose segment enters the obstacle (f < 0 somewhere) is stopped. The workspace
boundary (g₀ convex, g₀(p) < 1 inside) is the root of g₀ − 1 on [0, R] by bisection.

Only the (ray, obstacle) pairs whose segment meets the obstacle's circumscribed circle are root-found
(:func:`_entries`: a compact buffer of 2 pairs per ray, every pair when more are candidates): the same
per-pair arithmetic, equal to the all-pairs kernel to ~1 ulp (XLA vectorises the two batch shapes
differently), 4.9 → 1.1 ms per 360-ray scan against 8 office obstacles (2026-12-23; over 900 scans of
office, cluttered and hardware from random free poses a median of 167 candidate pairs, 1.1% of the scans
over the buffer). The missions scan every 0.1 s simulated: a warm office oracle mission 10.3 → 6.5 s.

Obstacles are the *true*, un-inflated squircles (:meth:`World.raw_obstacles`), padded to a power-of-two
capacity so that scans of worlds of different sizes share compiled kernels.
"""

import math
from collections.abc import Sequence
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import htjax._config  # noqa: F401
from htjax.numerics import safe_sqrt
from htjax.shapes import Squircle, as_squircle
from htjax.squircles import beta_unit, rotate

DEFAULT_RANGE = 1.0  # [m], the paper's sensor
DEFAULT_RESOLUTION_DEG = 1.0
WORKSPACE_HIT = -1  # ``Scan.obstacle`` of a ray stopped by the workspace boundary
NO_HIT = -2  # ``Scan.obstacle`` of a ray that hit nothing within range
N_GOLDEN = 60
N_BISECT = 64
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0


class Scan(NamedTuple):
    """One lidar scan. Arrays are JAX arrays, one entry per ray.

    Attributes:
        pose: (3,) the sensor pose (x, y, θ).
        angles: (n,) world-frame ray angles [rad].
        ranges: (n,) measured range [m] (``max_range`` where nothing was hit; noisy if noise was asked).
        points: (n, 2) the measured end points p + r d.
        hit: (n,) True where the ray hit an obstacle or the workspace boundary within range.
        obstacle: (n,) index of the obstacle hit (into the obstacle list given to :func:`scan`),
            :data:`WORKSPACE_HIT` for the workspace boundary, :data:`NO_HIT` otherwise.
        true_ranges: (n,) the noise-free ranges.
        max_range: the sensor range [m] (a Python float).
    """

    pose: jax.Array
    angles: jax.Array
    ranges: jax.Array
    points: jax.Array
    hit: jax.Array
    obstacle: jax.Array
    true_ranges: jax.Array
    max_range: float

    @property
    def obstacle_hit(self) -> jax.Array:
        """(n,) True where an obstacle (not the workspace boundary) was hit."""
        return self.obstacle >= 0


class Obstacles(eqx.Module):
    """True squircles as padded arrays (capacity a power of two ≥ 8); ``active`` marks real ones."""

    centers: jax.Array
    half: jax.Array
    theta: jax.Array
    kappa: jax.Array
    active: jax.Array
    ws_center: jax.Array
    ws_half: jax.Array
    ws_theta: jax.Array
    ws_kappa: jax.Array
    has_ws: jax.Array

    @classmethod
    def from_squircles(cls, obstacles: Sequence[Squircle], workspace: Squircle | None = None) -> "Obstacles":
        """Pad a list of (true) squircles; ``workspace`` (optional) stops rays at the outer boundary."""
        obs = [as_squircle(o) for o in obstacles]
        cap = max(8, 1 << max(len(obs) - 1, 0).bit_length())
        pad = cap - len(obs)
        c = np.array([o.center for o in obs] + [(0.0, 0.0)] * pad, np.float64).reshape(cap, 2)
        h = np.array([o.half for o in obs] + [(1.0, 1.0)] * pad, np.float64).reshape(cap, 2)
        t = np.array([o.theta for o in obs] + [0.0] * pad, np.float64)
        k = np.array([o.s for o in obs] + [0.0] * pad, np.float64)
        ws = as_squircle(workspace) if workspace is not None else Squircle((0.0, 0.0), (1.0, 1.0))
        f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
        return cls(
            f(c),
            f(h),
            f(t),
            f(k),
            jnp.asarray(np.arange(cap) < len(obs)),
            f(ws.center),
            f(ws.half),
            f(ws.theta),
            f(ws.s),
            jnp.asarray(workspace is not None),
        )


def _gauge_along(z0, m, kappa, t):
    """g(z0 + t m) − 1 of the unit squircle (z0, m already in unit coordinates)."""
    return safe_sqrt(1.0 + beta_unit(z0 + t * m, kappa)) - 1.0


def ray_entry(z0, m, kappa, t_max):
    """First t ∈ [0, t_max] with g(z0 + t m) = 1 along one ray (unit coordinates), and whether it exists.

    Convex f(t) = g − 1: golden-section minimum t_m on [0, t_max], then bisection on [0, t_m]
    (f(0) > 0 ≥ f(t_m)),
    then two Newton steps (monotone from the outer side for a convex decreasing f). A start inside
    (f(0) ≤ 0) returns t = 0, hit.
    """
    f = lambda t: _gauge_along(z0, m, kappa, t)  # noqa: E731

    def golden(_, ab):
        a, b = ab
        c = b - _INV_PHI * (b - a)
        d = a + _INV_PHI * (b - a)
        left = f(c) < f(d)
        return jnp.where(left, a, c), jnp.where(left, d, b)

    a, b = jax.lax.fori_loop(0, N_GOLDEN, golden, (jnp.zeros_like(t_max), t_max))
    t_m = 0.5 * (a + b)
    f0 = f(jnp.zeros_like(t_max))
    f_m = jnp.minimum(f(t_m), f(t_max))
    t_m = jnp.where(f(t_max) < f(t_m), t_max, t_m)
    hit = (f_m <= 0.0) | (f0 <= 0.0)

    def bisect(_, lohi):
        lo, hi = lohi
        mid = 0.5 * (lo + hi)
        inside = f(mid) <= 0.0
        return jnp.where(inside, lo, mid), jnp.where(inside, mid, hi)

    lo, hi = jax.lax.fori_loop(0, N_BISECT, bisect, (jnp.zeros_like(t_max), t_m))

    def newton(_, t):
        val, slope = jax.jvp(f, (t,), (jnp.ones_like(t),))
        step = jnp.where(slope < -1e-12, -val / jnp.where(slope < -1e-12, slope, -1.0), 0.0)
        return jnp.clip(t + step, lo, hi)

    t = jax.lax.fori_loop(0, 2, newton, lo)
    t = jnp.where(f0 <= 0.0, 0.0, t)
    return jnp.where(hit, t, jnp.inf), hit


def ray_exit(z0, m, kappa, t_max):
    """First t ∈ [0, t_max] with g(z0 + t m) = 1 from inside (g(z0) < 1), by bisection; inf if none."""
    f = lambda t: _gauge_along(z0, m, kappa, t)  # noqa: E731
    hit = f(t_max) >= 0.0

    def bisect(_, lohi):
        lo, hi = lohi
        mid = 0.5 * (lo + hi)
        out = f(mid) >= 0.0
        return jnp.where(out, lo, mid), jnp.where(out, mid, hi)

    lo, hi = jax.lax.fori_loop(0, N_BISECT, bisect, (jnp.zeros_like(t_max), t_max))
    return jnp.where(hit, hi, jnp.inf), hit


def _to_unit(p, d, center, half, theta):
    return rotate(-theta, p - center) / half, rotate(-theta, d) / half


#: the compact path of :func:`_cast` holds up to this many (ray, obstacle) candidate pairs per ray
PAIRS_PER_RAY = 2


def _entries_all(obs: Obstacles, p, dirs, R):
    """(n_rays, cap) entry distances of every ray into every obstacle slot (inf: no hit)."""

    def per_ray(d):
        def per_obs(c, h, th, k):
            z0, m = _to_unit(p, d, c, h, th)
            return ray_entry(z0, m, k, R)[0]

        return jax.vmap(per_obs)(obs.centers, obs.half, obs.theta, obs.kappa)

    return jax.vmap(per_ray)(dirs)


def _candidates(obs: Obstacles, p, dirs, R):
    """(n_rays, cap) True where the ray's segment [0, R] meets the obstacle's circumscribed circle (radius
    ‖half‖, the corner of the bounding box): a ray that misses that circle cannot meet the squircle."""
    rad = jnp.hypot(obs.half[:, 0], obs.half[:, 1]) * (1.0 + 1e-9) + 1e-12
    s = jnp.clip(dirs @ (obs.centers - p).T, 0.0, R)  # closest point of each segment to each centre
    near = p[None, None, :] + s[..., None] * dirs[:, None, :] - obs.centers[None]
    return obs.active[None] & (jnp.sum(near**2, axis=-1) <= rad[None] ** 2)


def _entries(obs: Obstacles, p, dirs, R):
    """:func:`_entries_all`, computed only for the candidate pairs (:func:`_candidates`): the same values
    (the same arithmetic per pair; every other pair is inf), ~cap / PAIRS_PER_RAY times less root finding.
    When more pairs are candidates than the compact buffer holds, every pair is computed."""
    n, cap = dirs.shape[0], obs.centers.shape[0]
    cand = _candidates(obs, p, dirs, R).reshape(-1)
    size = min(PAIRS_PER_RAY * n, n * cap)
    count = jnp.sum(cand)

    def compact(_):
        (flat,) = jnp.nonzero(cand, size=size, fill_value=0)
        r, j = flat // cap, flat % cap

        def pair(r, j):
            z0, m = _to_unit(p, dirs[r], obs.centers[j], obs.half[j], obs.theta[j])
            return ray_entry(z0, m, obs.kappa[j], R)[0]

        t = jnp.where(jnp.arange(size) < count, jax.vmap(pair)(r, j), jnp.inf)
        return jnp.full((n, cap), jnp.inf).at[r, j].min(t)

    return jax.lax.cond(count <= size, compact, lambda _: _entries_all(obs, p, dirs, R), None)


@eqx.filter_jit
def _cast(obs: Obstacles, pose, n_rays: int, max_range, sigma, key):
    angles = pose[2] + 2.0 * jnp.pi * jnp.arange(n_rays) / n_rays
    dirs = jnp.stack([jnp.cos(angles), jnp.sin(angles)], -1)
    p = pose[:2]
    R = jnp.asarray(max_range, jnp.float64)
    t_all = _entries(obs, p, dirs, R)

    def per_ray(d, t_obs):
        t_obs = jnp.where(obs.active, t_obs, jnp.inf)
        z0, m = _to_unit(p, d, obs.ws_center, obs.ws_half, obs.ws_theta)
        t_ws, _ = ray_exit(z0, m, obs.ws_kappa, R)
        t_ws = jnp.where(obs.has_ws, t_ws, jnp.inf)
        j = jnp.argmin(t_obs)
        t_j = t_obs[j]
        t = jnp.minimum(t_j, t_ws)
        idx = jnp.where(jnp.isfinite(t), jnp.where(t_j <= t_ws, j, WORKSPACE_HIT), NO_HIT)
        return jnp.where(jnp.isfinite(t), t, R), idx

    true_r, idx = jax.vmap(per_ray)(dirs, t_all)
    hit = idx != NO_HIT
    noise = sigma * jax.random.normal(key, true_r.shape)
    r = jnp.where(hit, jnp.clip(true_r + noise, 0.0, R), R)
    return angles, r, p + r[:, None] * dirs, hit, idx, true_r


def scan(
    obstacles,
    pose,
    *,
    max_range: float = DEFAULT_RANGE,
    resolution_deg: float = DEFAULT_RESOLUTION_DEG,
    noise: float = 0.0,
    key: jax.Array | None = None,
    workspace: Squircle | None = None,
) -> Scan:
    """A 360° lidar scan of the true world from ``pose`` (paper eq. [5]).

    Args:
        obstacles: the true obstacles: a sequence of :class:`Squircle` (raw, un-inflated), an
            :class:`Obstacles`, or a :class:`htjax.World` (its raw obstacles and raw workspace are used).
        pose: (x, y, θ) of the sensor [m, m, rad].
        max_range: sensor range R > 0 [m] (default 1.0).
        resolution_deg: angular step in degrees (default 1°: 360 rays); 360 must be a multiple of it
            up to rounding (the ray count is round(360 / resolution_deg)).
        noise: σ ≥ 0 [m] of additive Gaussian range noise on hits (clipped to [0, R]).
        key: a ``jax.random`` key, required when ``noise > 0``.
        workspace: the workspace boundary (stops rays) when ``obstacles`` is a list.

    Returns:
        A :class:`Scan`; ``obstacle`` indexes the given obstacle list (for the oracle mode).

    Raises:
        ValueError: invalid pose, range, resolution, noise, or noise without a key.
    """
    from htjax.world import World

    if isinstance(obstacles, World):
        obs = Obstacles.from_squircles(obstacles.raw_obstacles(), obstacles.raw_workspace())
    elif isinstance(obstacles, Obstacles):
        obs = obstacles
    else:
        try:
            obs = Obstacles.from_squircles(list(obstacles), workspace)
        except TypeError:
            raise ValueError(
                f"obstacles must be Squircles, an Obstacles or a World, got {obstacles!r}"
            ) from None
    pose = np.asarray(pose, np.float64).reshape(-1)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"pose must be a finite (x, y, theta), got pose={pose.tolist()!r}")
    if not (math.isfinite(max_range) and max_range > 0):
        raise ValueError(f"max_range must be > 0, got max_range={max_range!r}")
    if not (math.isfinite(resolution_deg) and 0 < resolution_deg <= 90):
        raise ValueError(f"resolution_deg must lie in (0, 90], got resolution_deg={resolution_deg!r}")
    if not (math.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise must be ≥ 0, got noise={noise!r}")
    if noise > 0 and key is None:
        raise ValueError("noise > 0 needs an explicit PRNG key: scan(..., noise=s, key=jax.random.key(0))")
    n_rays = int(round(360.0 / resolution_deg))
    key = jax.random.key(0) if key is None else key
    angles, r, pts, hit, idx, true_r = _cast(
        obs, jnp.asarray(pose), n_rays, jnp.asarray(float(max_range)), jnp.asarray(float(noise)), key
    )
    return Scan(jnp.asarray(pose), angles, r, pts, hit, idx, true_r, float(max_range))


__all__ = ["Scan", "Obstacles", "scan", "ray_entry", "ray_exit", "WORKSPACE_HIT", "NO_HIT"]
