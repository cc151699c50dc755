"""β of every obstacle slot and of the workspace at one point (shared by the transforms)."""

import jax

from htjax.squircles import beta_rot, gauge_rot, ray_length_rot


def obstacle_betas(world, q):
    """β_j(q) for every slot j, shape (C,) (padded slots included: callers mask)."""
    return jax.vmap(beta_rot, in_axes=(None, 0, 0, 0, 0))(q, world.centers, world.half, world.rot,
                                                          world.kappa)


def workspace_beta(world, q):
    """β₀(q) = −β_sc(z₀): > 0 inside the workspace, 0 on its boundary (SPEC §1)."""
    return -beta_rot(q, world.ws_center, world.ws_half, world.ws_rot, world.ws_kappa)


def workspace_gauge(world, q):
    """g₀(q) = sqrt(1 − β₀(q)): 1 on the workspace boundary, > 1 outside."""
    return gauge_rot(q, world.ws_center, world.ws_half, world.ws_rot, world.ws_kappa)


def obstacle_ray_lengths(world, n):
    """ρ_j(n) from each obstacle centre along unit directions n (C, 2), shape (C,)."""
    return obstacle_ray_lengths_xy(world, n[:, 0], n[:, 1])


def obstacle_ray_lengths_xy(world, nx, ny):
    """:func:`obstacle_ray_lengths` with the directions as two component arrays nx, ny (C,)."""
    return jax.vmap(lambda x, y, h, r, k: ray_length_rot((x, y), h, r, k))(nx, ny, world.half, world.rot,
                                                                           world.kappa)


def workspace_ray_length(world, n):
    """ρ₀(n) from the workspace centre along the unit direction n."""
    return ray_length_rot(n, world.ws_half, world.ws_rot, world.ws_kappa)
