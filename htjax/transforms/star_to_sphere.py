"""Star world → sphere world (SPEC §3, paper eqs. [10]–[12]).

    Φ_{S→M}(q) = q + Σ_{i=0}^{M} σ_i(q) (T_i(q) − q)

over the workspace (i = 0) and the star obstacles (the forest's roots), with the validated
corrections of SPEC §3:

* rescaled β̂ = β/(1 + β) inside the switches, in log space:
  σ_i = sigmoid(ln γ + Σ_{j≠i} ln β̂_j − ln β̂_i − ln λ);
* localised scaling with the paper's boundary values: with r = ‖q − c_i‖, n̂ = (q − c_i)/r and the
  gauge g_i = r/ρ_i(n̂),
  T_i = c_i + r [1 + (ρ_i^M/ρ_i(n̂) − 1) g_i⁻⁴] n̂,   T₀ = c₀ + r [1 + (ρ₀/ρ₀(n̂) − 1) g₀⁴] n̂,
  so ∂O_i goes onto the disk (c_i, ρ_i^M) and ∂W onto the circle (c₀, ρ₀).
"""

import jax.numpy as jnp

from htjax.forest import ROOT
from htjax.numerics import log_rescaled, safe_log, safe_norm, safe_norm_xy, safe_unit, safe_unit_xy, sigmoid
from htjax.transforms._betas import obstacle_betas, obstacle_ray_lengths_xy, workspace_beta, workspace_ray_length


def obstacle_directions(world, q):
    """r_j = ‖q − c_j‖, the unit direction n̂_j = (q − c_j)/r_j as x and y arrays, and the ray length
    ρ_j(n̂_j), for every slot: four arrays of shape (C,) (x and y apart: see :mod:`htjax.squircles`)."""
    dx, dy = q[0] - world.centers[:, 0], q[1] - world.centers[:, 1]
    nx, ny = safe_unit_xy(dx, dy)
    return safe_norm_xy(dx, dy), nx, ny, obstacle_ray_lengths_xy(world, nx, ny)


def star_to_sphere(world, q, q_goal):
    """Φ_{S→M}(q) for one point q (2,) of the star world; the goal q_G is a fixed point."""
    stars = world.active & (world.parent == ROOT)
    betas = obstacle_betas(world, q)
    beta0 = workspace_beta(world, q)
    log_b = jnp.where(stars, log_rescaled(betas), 0.0)
    log_b0 = log_rescaled(beta0)
    total = jnp.sum(log_b) + log_b0
    base = safe_log(jnp.sum((q - q_goal) ** 2)) - jnp.log(world.lam)
    sigma = jnp.where(stars, sigmoid(base + total - 2.0 * log_b), 0.0)  # (C,)
    sigma0 = sigmoid(base + total - 2.0 * log_b0)
    # obstacle displacements T_i − q = r (ρ^M/ρ(n̂) − 1) g⁻⁴ n̂ (x and y apart: see htjax.squircles)
    r, nx, ny, rho_dir = obstacle_directions(world, q)
    g = jnp.maximum(r / rho_dir, 1e-3)
    scale = sigma * r * (world.sphere_radius / rho_dir - 1.0) * g**-4
    # workspace displacement T₀ − q = r (ρ₀/ρ₀(n̂) − 1) g₀⁴ n̂
    d0 = q - world.ws_center
    r0 = safe_norm(d0)
    n0 = safe_unit(d0)
    rho0_dir = workspace_ray_length(world, n0)
    g0 = r0 / rho0_dir
    disp0 = r0 * (world.rho0 / rho0_dir - 1.0) * g0**4 * n0
    return q + jnp.stack([jnp.sum(scale * nx), jnp.sum(scale * ny)]) + sigma0 * disp0
