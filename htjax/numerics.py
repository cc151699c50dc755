"""NaN-safe numerics: the only home of eps tricks in htjax (STYLE.md §2.2).

Every function here has a finite value *and* a finite gradient everywhere, using the
double-where trick: the unsafe branch is never evaluated on inputs where it would be singular.
"""

import jax
import jax.numpy as jnp
import numpy as np

import htjax._config  # noqa: F401  (float64 before any array)

TINY = 1e-300  # smallest positive value we let into a log (float64)
BETA_FLOOR = 1e-150  # log_rescaled's floor: 1/β² stays finite above it


def safe_sqrt(x):
    """sqrt(max(x, 0)) with a zero (not inf/NaN) gradient at x ≤ 0."""
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def safe_norm(x, axis: int = -1, eps: float = 1e-15):
    """‖x‖ along ``axis`` with a zero gradient at x = 0 (double-where)."""
    sq = jnp.sum(x * x, axis=axis)
    tiny = sq < eps**2
    return jnp.where(tiny, 0.0, jnp.sqrt(jnp.where(tiny, 1.0, sq)))


def safe_unit(x, eps: float = 1e-15):
    """x / ‖x‖ along the last axis; (1, 0) where ‖x‖ = 0, with finite gradients."""
    sq = jnp.sum(x * x, axis=-1, keepdims=True)
    tiny = sq < eps**2
    n = jnp.sqrt(jnp.where(tiny, 1.0, sq))
    fallback = jnp.zeros_like(x).at[..., 0].set(1.0)
    return jnp.where(tiny, fallback, x / n)


def safe_norm_xy(x, y, eps: float = 1e-15):
    """‖(x, y)‖ from separate components (no stacked minor axis of 2 under vmap), zero gradient at 0."""
    sq = x * x + y * y
    tiny = sq < eps**2
    return jnp.where(tiny, 0.0, jnp.sqrt(jnp.where(tiny, 1.0, sq)))


def safe_unit_xy(x, y, eps: float = 1e-15):
    """(x, y)/‖(x, y)‖ as two components; (1, 0) where ‖(x, y)‖ = 0, with finite gradients."""
    sq = x * x + y * y
    tiny = sq < eps**2
    n = jnp.sqrt(jnp.where(tiny, 1.0, sq))
    return jnp.where(tiny, 1.0, x / n), jnp.where(tiny, 0.0, y / n)


def safe_log(x, floor: float = TINY):
    """ln(max(x, floor)); the gradient is 0 below ``floor`` instead of inf."""
    ok = x > floor
    return jnp.where(ok, jnp.log(jnp.where(ok, x, 1.0)), jnp.log(floor))


def safe_atan2(y, x):
    """atan2(y, x) with value and gradient 0 at (0, 0)."""
    zero = (x == 0) & (y == 0)
    return jnp.where(zero, 0.0, jnp.arctan2(jnp.where(zero, 0.0, y), jnp.where(zero, 1.0, x)))


def log_rescaled(beta):
    """ln β̂ with β̂ = β/(1 + β) (SPEC §3, 'rescaled β inside the switches').

    Computed as −log1p(1/β), one logarithm, which neither under- nor overflows and keeps ln β̂ ≈ −1/β
    accurate for large β (ln β − log1p(β), until 2026-12-24, cancelled there). β ≤ BETA_FLOOR gives
    ln(BETA_FLOOR) ≈ −345 with a zero gradient: below it the derivative 1/β² would overflow (floating-point
    points off a boundary have β ≳ 1e-17, and the switches saturate long before: sigmoid(±345) is 0 or 1 in
    float64).
    """
    b = jnp.maximum(beta, BETA_FLOOR)
    return -jnp.log1p(1.0 / b)


def rescaled(beta):
    """β̂ = β/(1 + β) ∈ [0, 1) for β ≥ 0 (SPEC §3), 0 for β ≤ 0."""
    b = jnp.maximum(beta, 0.0)
    return b / (1.0 + b)


def bump(x):
    """ς(x) = exp(−1/x) for x > 0, else 0 (SPEC §4). exp(−1/x) is never evaluated at x ≤ 0."""
    pos = x > 0
    return jnp.where(pos, jnp.exp(-1.0 / jnp.where(pos, x, 1.0)), 0.0)


def smooth_switch(x, delta):
    """s_δ(x) = (x/δ)(1 − η(x)) + η(x), η = ς(x)/(ς(x) + ς(δ − x)) (SPEC §4, eq. [1]).

    0 at x = 0, 1 for x ≥ δ, C^∞ in between.
    """
    a, b = bump(x), bump(delta - x)
    eta = a / (a + b)  # a + b > 0 for every x when δ > 0
    return (x / delta) * (1.0 - eta) + eta


def sigmoid(x):
    """The logistic function 1/(1 + e^{−x}), stable for any x."""
    return jax.nn.sigmoid(x)


def wrap_angle(a):
    """wrap(a) into (−π, π], smooth away from ±π."""
    return jnp.arctan2(jnp.sin(a), jnp.cos(a))


def sign_nonneg(x):
    """sgn with sgn(0) := +1, so that it only takes the values ±1 (SPEC §6: Γ = I exactly where s_d = 0)."""
    return jnp.where(x >= 0, 1.0, -1.0)


def exp_barrier(u, eta):
    """exp(η − η/u²) for u > 0, else 0: 1 at u = 1, → 0 (with all derivatives) as u → 0⁺ (SPEC §6, s_d).

    The exponent is never evaluated at u ≤ 0, so value and gradient are finite everywhere.
    """
    pos = u > 0
    return jnp.where(pos, jnp.exp(eta - eta / jnp.where(pos, u, 1.0) ** 2), 0.0)


def safe_div(a, b, tiny: float = 1e-300):
    """a / b where |b| > tiny, else 0 (double-where: finite value and gradient at b = 0)."""
    ok = jnp.abs(b) > tiny
    return jnp.where(ok, a / jnp.where(ok, b, 1.0), 0.0)


def morton_order(pts, lo, hi, xp=jnp):
    """The permutation sorting points (n, 2) along a Morton (Z-order) curve over the box [lo, hi] (16 bits per
    axis), so that consecutive points are close in the plane: what the tiled kernels need
    (:func:`htjax.fields.navigation_batch`). ``xp``: ``jax.numpy`` (traced arrays) or ``numpy`` (on the host,
    no compilation per batch size)."""
    cells = (xp.clip((pts - lo) / xp.maximum(hi - lo, 1e-300), 0.0, 1.0) * 65535.0).astype(xp.uint32)

    def spread(x):  # 16 bits → the even bits of 32
        for shift, mask in ((8, 0x00FF00FF), (4, 0x0F0F0F0F), (2, 0x33333333), (1, 0x55555555)):
            x = (x | (x << xp.uint32(shift))) & xp.uint32(mask)
        return x

    codes = spread(cells[:, 0]) | (spread(cells[:, 1]) << xp.uint32(1))
    return xp.argsort(codes, kind="stable") if xp is np else xp.argsort(codes, stable=True)
