"""β of every obstacle slot and of the workspace at one point (shared by the transforms)."""

import jax

from htjax.squircles import beta, gauge, ray_length


def obstacle_betas(world, q):
    """β_j(q) for every slot j, shape (C,) (padded slots included: callers mask)."""
    return jax.vmap(beta, in_axes=(None, 0, 0, 0, 0))(q, world.centers, world.half, world.theta, world.kappa)


def workspace_beta(world, q):
    """β₀(q) = −β_sc(z₀): > 0 inside the workspace, 0 on its boundary (SPEC §1)."""
    return -beta(q, world.ws_center, world.ws_half, world.ws_theta, world.ws_kappa)


def workspace_gauge(world, q):
    """g₀(q) = sqrt(1 − β₀(q)): 1 on the workspace boundary, > 1 outside."""
    return gauge(q, world.ws_center, world.ws_half, world.ws_theta, world.ws_kappa)


def obstacle_ray_lengths(world, n):
    """ρ_j(n) from each obstacle centre along unit directions n (C, 2), shape (C,)."""
    return jax.vmap(ray_length)(n, world.half, world.theta, world.kappa)


def workspace_ray_length(world, n):
    """ρ₀(n) from the workspace centre along the unit direction n."""
    return ray_length(n, world.ws_half, world.ws_theta, world.ws_kappa)
