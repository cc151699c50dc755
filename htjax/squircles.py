"""Squircles (SPEC §1, paper eq. [4]): β, gauge, ray length, inside test, boundary samples.

A squircle has a centre c, full size (width, height), rotation ϑ (``theta``) and curvature
κ = ``s`` ∈ [0, 1) (0: ellipse, → 1: rectangle). In unit coordinates
z = diag(a)⁻¹ R(−ϑ)(q − c), a = size/2:

    β_sc(z) = (‖z‖² + sqrt(‖z‖⁴ − 4κ² z₁² z₂²)) / 2 − 1          (< 0 inside, 0 on ∂)

and the gauge g = sqrt(1 + β) = ‖z‖/ρ_sc(ẑ) is 1 on the boundary and grows linearly.
The workspace is a squircle with the sign flipped, β₀ = −β_sc(z₀) (> 0 inside it).

The JAX functions take one point and arrays of squircle parameters; callers vmap. Inside, the two
coordinates are handled as separate scalars (``*_xy`` helpers), never stacked into a (2,) vector: under
vmap over points and obstacles a stacked z is a (points, C, 2) array whose minor axis of 2 XLA:CPU cannot
vectorise (measured, office: the obstacles' β 3.1× faster, its forward-mode Jacobian 2.5×, in this form).
"""

import jax.numpy as jnp

from htjax.numerics import safe_sqrt
from htjax.shapes import Squircle as Squircle


def rotate(theta, v):
    """R(θ) v for one vector v (2,)."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    return jnp.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def rotation(theta):
    """rot = (cos ϑ, sin ϑ), shape (..., 2): what the ``*_rot`` functions take instead of ϑ.

    A World stores it per obstacle (``World.rot``, ``World.ws_rot``) because XLA fuses a cos(ϑ) of shape
    (C,) into every (points, C) consumer and so evaluates it once per point and obstacle, not once per
    world (measured, office: the obstacles' β inside the purge loop 3× slower).
    """
    return jnp.stack([jnp.cos(theta), jnp.sin(theta)], -1)


def unrotate(rot, v):
    """R(−ϑ) v for one vector v (2,), given rot = (cos ϑ, sin ϑ)."""
    c, s = rot[0], rot[1]
    return jnp.stack([c * v[0] + s * v[1], c * v[1] - s * v[0]])


def to_unit(q, center, half, theta):
    """z = diag(a)⁻¹ R(−ϑ)(q − c) for one point q (2,)."""
    return to_unit_rot(q, center, half, rotation(theta))


def to_unit_rot(q, center, half, rot):
    """:func:`to_unit` with rot = (cos ϑ, sin ϑ)."""
    return jnp.stack(unit_xy(q, center, half, rot))


def unit_xy(q, center, half, rot):
    """The two components (z₁, z₂) of z = diag(a)⁻¹ R(−ϑ)(q − c), as separate scalars."""
    dx, dy = q[0] - center[0], q[1] - center[1]
    c, s = rot[0], rot[1]
    return (c * dx + s * dy) / half[0], (c * dy - s * dx) / half[1]


def beta_unit_xy(z1, z2, kappa):
    """β_sc at z = (z₁, z₂) (SPEC §1), NaN-safe at z = 0."""
    r2 = z1 * z1 + z2 * z2
    disc = r2 * r2 - 4.0 * kappa**2 * (z1 * z1) * (z2 * z2)
    return 0.5 * (r2 + safe_sqrt(disc)) - 1.0


def beta_unit(z, kappa):
    """β_sc(z) of the unit squircle (SPEC §1), NaN-safe at z = 0."""
    return beta_unit_xy(z[..., 0], z[..., 1], kappa)


def ray_length_unit(n, kappa):
    """ρ_sc(n) = sqrt(2 / (1 + sqrt(1 − 4κ² n₁² n₂²))) for a unit direction n (SPEC §1)."""
    return _ray_length_unit_sq(n[..., 0] ** 2, n[..., 1] ** 2, kappa)


def _ray_length_unit_sq(n1_sq, n2_sq, kappa):
    """ρ_sc from the squared components n₁², n₂² of the unit direction."""
    return jnp.sqrt(2.0 / (1.0 + safe_sqrt(1.0 - 4.0 * kappa**2 * n1_sq * n2_sq)))


def beta(q, center, half, theta, kappa):
    """β(q) of a general squircle (SPEC §1): β_sc(diag(a)⁻¹ R(−ϑ)(q − c))."""
    return beta_rot(q, center, half, rotation(theta), kappa)


def beta_rot(q, center, half, rot, kappa):
    """:func:`beta` with rot = (cos ϑ, sin ϑ) (:func:`rotation`)."""
    return beta_unit_xy(*unit_xy(q, center, half, rot), kappa)


def gauge(q, center, half, theta, kappa):
    """g(q) = sqrt(1 + β(q)) = ‖z‖/ρ_sc(ẑ): 1 on the boundary, degree-1 homogeneous about c."""
    return gauge_rot(q, center, half, rotation(theta), kappa)


def gauge_rot(q, center, half, rot, kappa):
    """:func:`gauge` with rot = (cos ϑ, sin ϑ)."""
    return safe_sqrt(1.0 + beta_rot(q, center, half, rot, kappa))


def ray_length(n, half, theta, kappa):
    """Distance from the centre to the boundary along the unit direction n (SPEC §1).

    With m = diag(a)⁻¹ R(−ϑ) n: ρ(n) = ρ_sc(m/‖m‖)/‖m‖.
    """
    return ray_length_rot(n, half, rotation(theta), kappa)


def ray_length_rot(n, half, rot, kappa):
    """:func:`ray_length` with rot = (cos ϑ, sin ϑ)."""
    c, s = rot[0], rot[1]
    m1 = (c * n[0] + s * n[1]) / half[0]
    m2 = (c * n[1] - s * n[0]) / half[1]
    nm_sq = jnp.maximum(m1 * m1 + m2 * m2, 1e-300)  # > 0 for a unit n
    return _ray_length_unit_sq(m1 * m1 / nm_sq, m2 * m2 / nm_sq, kappa) / jnp.sqrt(nm_sq)


