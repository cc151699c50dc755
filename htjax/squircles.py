"""Squircles (SPEC §1, paper eq. [4]): β, gauge, ray length, inside test, boundary samples.

A squircle has a centre c, full size (width, height), rotation ϑ (``theta``) and curvature
κ = ``s`` ∈ [0, 1) (0: ellipse, → 1: rectangle). In unit coordinates
z = diag(a)⁻¹ R(−ϑ)(q − c), a = size/2:

    β_sc(z) = (‖z‖² + sqrt(‖z‖⁴ − 4κ² z₁² z₂²)) / 2 − 1          (< 0 inside, 0 on ∂)

and the gauge g = sqrt(1 + β) = ‖z‖/ρ_sc(ẑ) is 1 on the boundary and grows linearly.
The workspace is a squircle with the sign flipped, β₀ = −β_sc(z₀) (> 0 inside it).

The JAX functions take one point and arrays of squircle parameters; callers vmap.
"""

import jax.numpy as jnp

from htjax.numerics import safe_norm, safe_sqrt
from htjax.shapes import Squircle as Squircle



def rotate(theta, v):
    """R(θ) v for one vector v (2,)."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    return jnp.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def to_unit(q, center, half, theta):
    """z = diag(a)⁻¹ R(−ϑ)(q − c) for one point q (2,)."""
    return rotate(-theta, q - center) / half


def beta_unit(z, kappa):
    """β_sc(z) of the unit squircle (SPEC §1), NaN-safe at z = 0."""
    r2 = jnp.sum(z * z, axis=-1)
    disc = r2 * r2 - 4.0 * kappa**2 * z[..., 0] ** 2 * z[..., 1] ** 2
    return 0.5 * (r2 + safe_sqrt(disc)) - 1.0


def ray_length_unit(n, kappa):
    """ρ_sc(n) = sqrt(2 / (1 + sqrt(1 − 4κ² n₁² n₂²))) for a unit direction n (SPEC §1)."""
    return jnp.sqrt(2.0 / (1.0 + safe_sqrt(1.0 - 4.0 * kappa**2 * n[..., 0] ** 2 * n[..., 1] ** 2)))


def beta(q, center, half, theta, kappa):
    """β(q) of a general squircle (SPEC §1): β_sc(diag(a)⁻¹ R(−ϑ)(q − c))."""
    return beta_unit(to_unit(q, center, half, theta), kappa)


def gauge(q, center, half, theta, kappa):
    """g(q) = sqrt(1 + β(q)) = ‖z‖/ρ_sc(ẑ): 1 on the boundary, degree-1 homogeneous about c."""
    return safe_sqrt(1.0 + beta(q, center, half, theta, kappa))


def ray_length(n, half, theta, kappa):
    """Distance from the centre to the boundary along the unit direction n (SPEC §1).

    With m = diag(a)⁻¹ R(−ϑ) n: ρ(n) = ρ_sc(m/‖m‖)/‖m‖.
    """
    m = rotate(-theta, n) / half
    nm = safe_norm(m)
    return ray_length_unit(m / nm, kappa) / nm


