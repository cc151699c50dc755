"""The Squircle value type and NumPy geometry (SPEC §1, paper eq. [4]); no jax here.

A squircle has a centre c, full size (width, height), rotation ϑ (``theta``) and curvature
κ = ``s`` ∈ [0, 1) (0: ellipse, → 1: rectangle): β_sc(z) = (‖z‖² + sqrt(‖z‖⁴ − 4κ² z₁² z₂²))/2 − 1
with z = diag(a)⁻¹ R(−ϑ)(q − c), a = size/2. These NumPy versions serve validation and set-up
(forest construction, scenario checks); :mod:`htjax.squircles` holds the JAX kernels.
"""

import dataclasses
import functools
import math
from collections.abc import Sequence

import numpy as np


@dataclasses.dataclass(frozen=True)
class Squircle:
    """A squircle obstacle or workspace, in the names of the reference scenario files.

    Attributes:
        center: (x, y) [m].
        size: full (width, height) [m], both > 0.
        theta: rotation [rad].
        s: curvature κ ∈ [0, 1): 0 is an ellipse, values near 1 a rectangle.
    """

    center: tuple[float, float]
    size: tuple[float, float]
    theta: float = 0.0
    s: float = 0.99

    def __post_init__(self):
        c = _pair("center", self.center)
        sz = _pair("size", self.size)
        if sz[0] <= 0 or sz[1] <= 0:
            raise ValueError(f"Squircle size must be > 0, got size={sz}")
        th = float(self.theta)
        s = float(self.s)
        if not math.isfinite(th):
            raise ValueError(f"Squircle theta must be finite, got theta={self.theta!r}")
        if not (0.0 <= s < 1.0):
            raise ValueError(f"Squircle s must lie in [0, 1), got s={self.s!r}")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "size", sz)
        object.__setattr__(self, "theta", th)
        object.__setattr__(self, "s", s)

    @property
    def half(self) -> tuple[float, float]:
        """Half-widths a = size/2 [m]."""
        return (self.size[0] / 2.0, self.size[1] / 2.0)

    def inflated(self, r: float) -> "Squircle":
        """The squircle grown by r on every side (r < 0 shrinks it): half-widths a + r (for the robot's
        radius, :meth:`grown`, which holds the whole Minkowski sum)."""
        w, h = self.size[0] + 2 * r, self.size[1] + 2 * r
        if w <= 0 or h <= 0:
            raise ValueError(f"inflating {self} by {r} m leaves no squircle (size {w:.3g} x {h:.3g})")
        return dataclasses.replace(self, size=(w, h))

    def grown(self, r: float) -> "Squircle":
        """The squircle grown by the robot's reach r ≥ 0: half-widths a + r + ε with the same centre, θ and
        s, and ε ≥ 0 the least (on 1,024 boundary samples, plus 1 µm where ε > 0) that holds every point at
        distance r from this squircle, its Minkowski sum with a disk of radius r. (:meth:`inflated`, a + r,
        misses that sum along the sides of elongated squircles: by 4.4 mm at r = 0.1 m for cluttered's
        s ≈ 0.55 obstacles.)"""
        return _grown(self, float(r))

    def ungrown(self, r: float) -> "Squircle":
        """The squircle whose :meth:`grown` by r is this one (secant steps on ε; exact to round-off)."""
        return _ungrown(self, float(r))

    def beta(self, q) -> np.ndarray:
        """β at points q (..., 2), NumPy."""
        return beta_np(np.asarray(q, np.float64), self)

    def contains(self, q) -> np.ndarray:
        """True where β(q) < 0 (strictly inside), NumPy."""
        return self.beta(q) < 0

    def boundary(self, n: int = 256) -> np.ndarray:
        """n points on the boundary, (n, 2), equally spaced in angle about the centre."""
        return boundary_points_np(self, n)

    def area(self) -> float:
        """Area [m²] (from a fine polygon)."""
        p = self.boundary(720)
        x, y = p[:, 0], p[:, 1]
        return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _pair(name, v) -> tuple[float, float]:
    try:
        a = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f"Squircle {name} must be a pair of numbers, got {name}={v!r}") from None
    if len(a) != 2 or not all(math.isfinite(x) for x in a):
        raise ValueError(f"Squircle {name} must be a pair of finite numbers, got {name}={v!r}")
    return a




@functools.lru_cache(maxsize=4096)
def _grown(sq: Squircle, r: float) -> Squircle:
    """:meth:`Squircle.grown` (cached: worlds, scenario checks and the map's fitting grow the same shapes)."""
    if not (math.isfinite(r) and r >= 0.0):
        raise ValueError(f"the robot's reach must be finite and ≥ 0, got r={r!r}")
    if r == 0.0:
        return sq
    p = boundary_points_np(sq, 1024)
    e = 1e-7 * max(sq.half)
    n = np.stack([beta_np(p + [e, 0.0], sq) - beta_np(p - [e, 0.0], sq),
                  beta_np(p + [0.0, e], sq) - beta_np(p - [0.0, e], sq)], -1)
    reach = p + r * n / np.linalg.norm(n, axis=1, keepdims=True)

    def holds(eps: float) -> bool:
        return bool(beta_np(reach, sq.inflated(r + eps)).max() <= 0.0)

    if holds(0.0):
        return sq.inflated(r)
    lo, hi = 0.0, 1e-3 + 0.1 * r
    while not holds(hi):
        lo, hi = hi, 2.0 * hi
    while hi - lo > 1e-7:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if holds(mid) else (mid, hi)
    return sq.inflated(r + hi + 1e-6)  # 1 µm more for the curve between the samples


@functools.lru_cache(maxsize=4096)
def _ungrown(sq: Squircle, r: float) -> Squircle:
    def residual(eps: float) -> float:  # ε of the raw squircle that ε stands for, less ε
        raw = sq.inflated(-r - eps)
        return 0.5 * (_grown(raw, r).size[0] - raw.size[0]) - r - eps

    e0, f0 = 0.0, residual(0.0)
    e1 = max(f0, 0.0)
    for _ in range(8):  # secant steps (ε is ~1e-3 r at most; it converges to the bisection's 1e-9 in 2-3)
        f1 = residual(e1)
        if abs(f1) < 1e-12 or f1 == f0:
            break
        e0, e1, f0 = e1, e1 - f1 * (e1 - e0) / (f1 - f0), f1
    return sq.inflated(-r - e1)


def local_np(q: np.ndarray, sq: Squircle) -> tuple[np.ndarray, np.ndarray]:
    """Points q (..., 2) in the squircle's frame, R(−ϑ)(q − c), as separate x and y arrays [m]."""
    c, s = math.cos(sq.theta), math.sin(sq.theta)
    d = np.asarray(q, np.float64) - np.asarray(sq.center)
    return c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]


def beta_np(q: np.ndarray, sq: Squircle) -> np.ndarray:
    """β of one squircle at many points q (..., 2), in NumPy (for geometry set-up)."""
    x, y = local_np(q, sq)
    z1, z2 = x / sq.half[0], y / sq.half[1]
    r2 = z1**2 + z2**2
    disc = np.maximum(r2**2 - 4 * sq.s**2 * z1**2 * z2**2, 0.0)
    return 0.5 * (r2 + np.sqrt(disc)) - 1.0


def ray_length_np(n: np.ndarray, sq: Squircle) -> np.ndarray:
    """ρ(n) for unit directions n (..., 2), NumPy."""
    c, s = math.cos(sq.theta), math.sin(sq.theta)
    m1 = (c * n[..., 0] + s * n[..., 1]) / sq.half[0]
    m2 = (-s * n[..., 0] + c * n[..., 1]) / sq.half[1]
    nm = np.hypot(m1, m2)
    u1, u2 = m1 / nm, m2 / nm
    rho = np.sqrt(2.0 / (1.0 + np.sqrt(np.maximum(1.0 - 4 * sq.s**2 * u1**2 * u2**2, 0.0))))
    return rho / nm


def boundary_points_np(sq: Squircle, n: int = 256) -> np.ndarray:
    """n boundary points (n, 2), equally spaced in angle about the centre."""
    ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    return np.asarray(sq.center) + ray_length_np(dirs, sq)[:, None] * dirs


def interior_samples_np(sq: Squircle, n_ang: int = 96, n_rad: int = 24) -> np.ndarray:
    """Points filling the squircle (polar grid about its centre), for overlap and centroid tests."""
    ang = np.linspace(0.0, 2 * np.pi, n_ang, endpoint=False)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    rho = ray_length_np(dirs, sq)
    t = (np.arange(1, n_rad + 1) / n_rad)[:, None, None]
    pts = np.asarray(sq.center) + t * 0.999 * rho[None, :, None] * dirs[None]
    return np.concatenate([pts.reshape(-1, 2), np.asarray(sq.center)[None]], axis=0)


def inradius_np(sq: Squircle) -> float:
    """The largest r with the disk (c, r) inside the squircle (min ray length over directions)."""
    ang = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    return float(np.min(ray_length_np(np.stack([np.cos(ang), np.sin(ang)], -1), sq)))


def max_ray_np(sq: Squircle) -> float:
    """The largest ray length from the centre (half the diagonal for a rectangle)."""
    ang = np.linspace(0.0, 2 * np.pi, 1440, endpoint=False)
    return float(np.max(ray_length_np(np.stack([np.cos(ang), np.sin(ang)], -1), sq)))


def as_squircle(obj) -> Squircle:
    """Accept a Squircle or a mapping with center/size/theta/s."""
    if isinstance(obj, Squircle):
        return obj
    if isinstance(obj, dict):
        return Squircle(**obj)
    raise ValueError(f"expected a Squircle, got {type(obj).__name__}: {obj!r}")


def squircles_from(seq: Sequence) -> list[Squircle]:
    """A list of Squircles from Squircles or mappings."""
    return [as_squircle(o) for o in seq]
