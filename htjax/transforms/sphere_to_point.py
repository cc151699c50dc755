"""Sphere world → point world, bounded and unbounded (SPEC §4, paper eq. [1]).

    Φ_{M→P̄}(q) = q + Σ_{i=1}^{M} (1 − s_δ(b_i(q))) (c_i − q),   b_i = ‖q − c_i‖ − ρ_i
    Ψ(x) = ρ₀/(ρ₀ − ‖x − c₀‖) (x − c₀) + c₀

Every disk collapses to its centre; the map is the identity beyond distance δ from every disk.
Ψ sends the workspace disk's boundary to infinity.

Not in the paper: with ``World.build(recentre=True)`` the bounded point world is first moved by the disk's
Möbius automorphism that takes the goal's image to c₀ (:func:`disk_recentre`), so that P_G = c₀ (see
:func:`htjax.fields.model_alpha` for when it helps).
"""

import jax
import jax.numpy as jnp

from htjax.forest import ROOT
from htjax.numerics import safe_norm, safe_norm_xy, smooth_switch


def disk_recentre(world, x, alpha):
    """M_α(x) = c₀ + ρ₀ (z − α)/(1 − ᾱ z), z = (x − c₀)/ρ₀ (complex arithmetic on (2,) vectors): the conformal
    automorphism of the disk ‖x − c₀‖ < ρ₀ that takes c₀ + ρ₀ α to c₀ (‖α‖ < 1). α = 0 is the identity,
    exactly. The denominator is ≥ (1 − ‖α‖)² > 0 on the disk."""
    z = (x - world.ws_center) / world.rho0
    num = z - alpha
    den_re = 1.0 - (alpha[0] * z[0] + alpha[1] * z[1])
    den_im = alpha[1] * z[0] - alpha[0] * z[1]
    d2 = den_re**2 + den_im**2
    w = jnp.stack([num[0] * den_re + num[1] * den_im, num[1] * den_re - num[0] * den_im]) / d2
    return world.ws_center + world.rho0 * w


def sphere_to_point(world, q):
    """Φ_{M→P̄}(q) for one point q (2,) of the sphere world."""
    stars = world.active & (world.parent == ROOT)
    dx, dy = world.centers[:, 0] - q[0], world.centers[:, 1] - q[1]
    b = safe_norm_xy(dx, dy) - world.sphere_radius
    w = jnp.where(stars, 1.0 - smooth_switch(b, world.delta), 0.0)
    return q + jnp.stack([jnp.sum(w * dx), jnp.sum(w * dy)])


def sphere_to_point_stars_only(world, q):
    """:func:`sphere_to_point` computed over the star slots only (a loop whose body runs for the stars: see
    :func:`htjax.transforms.star_to_sphere.star_to_sphere_stars_only`); the same map to round-off."""
    stars = world.active & (world.parent == ROOT)

    def add(i, acc):
        def on(a):
            dx, dy = world.centers[i, 0] - q[0], world.centers[i, 1] - q[1]
            w = 1.0 - smooth_switch(safe_norm_xy(dx, dy) - world.sphere_radius[i], world.delta)
            return a + w * jnp.stack([dx, dy])

        return jax.lax.cond(stars[i], on, lambda a: a, acc)

    # the carry starts from 0·input, not zeros: batched from the start, so vmap/jvp trace the loop once
    return q + jax.lax.fori_loop(0, world.capacity, add, 0.0 * q)


def point_to_unbounded(world, x, alpha=None):
    """Ψ(x): the bounded point world (disk of radius ρ₀ about c₀) onto the plane; Ψ(M_α(x)) given α
    (:func:`disk_recentre`; ``alpha`` is None unless ``world.recentre``, a static flag)."""
    if alpha is not None:
        x = disk_recentre(world, x, alpha)
    d = x - world.ws_center
    gap = jnp.maximum(world.rho0 - safe_norm(d), 1e-300)
    return world.rho0 / gap * d + world.ws_center
