"""Star world → sphere world (SPEC §3, paper eqs. [10]–[12]).

    Φ_{S→M}(q) = q + Σ_{i=0}^{M} σ_i(q) (T_i(q) − q)

over the workspace (i = 0) and the star obstacles (the forest's roots), with the validated
corrections of SPEC §3:

* rescaled β̂ = β/(1 + β) inside the switches, in log space:
  σ_i = sigmoid(ln γ + Σ_{j≠i} ln β̂_j − ln β̂_i − ln λ);
* localised scaling with the paper's boundary values: with r = ‖q − c_i‖, n̂ = (q − c_i)/r and the
  gauge g_i = r/ρ_i(n̂),
  T_i = c_i + r [1 + (ρ_i^M/ρ_i(n̂) − 1) g_i⁻⁴] n̂,   T₀ = c₀ + r [1 + (ρ₀/ρ₀(n̂) − 1) g₀⁴] n̂,
  so ∂O_i goes onto the disk (c_i, ρ_i^M) and ∂W onto the circle (c₀, ρ₀);
* the workspace switch with the stars' product squared (:func:`workspace_logit`):
  σ₀ = sigmoid(ln γ − ln λ + 2 Σ_j ln β̂_j − ln β̂₀), i.e. γ β̄₀²/(γ β̄₀² + λ β̂₀). Still 1 on ∂W and 0 on
  every star's boundary, but with a zero gradient there: near a star, σ₀ ≈ e^C β̂_j has the slope
  e^C ‖∇β̂_j‖ (~70 m⁻¹ under ``cluttered``'s obstacle 18, 0.25 m below the outer boundary, for goal d3),
  and the rank-one term (T₀ − q) ∇σ₀ᵀ, with the workspace displacement T₀ − q of ~5 cm there, folded the
  map (det J down to −3.6 in a band along the star's boundary). With σ₀ ∝ β̂_j² the term vanishes at the
  boundary. Measured (2026-12-18): no fold in ``office``, ``cluttered`` or ``hardware`` for any region as
  the goal (chain Jacobians at 1,000 random and 1 mm–1 cm boundary points; a 351 × 351 star-world grid);
  plain descents cluttered 92.2% → 91.6%, 20 random forests 91.3% → 91.5%; a workspace-only λ₀ = 4λ also
  removed the fold but cost cluttered's plain descents 92.2% → 89.4%, and g₀⁸ in T₀ 92.2% → 88.8%.
"""

import jax
import jax.numpy as jnp

from htjax.forest import ROOT
from htjax.numerics import log_rescaled, safe_log, safe_norm, safe_norm_xy, safe_unit, safe_unit_xy, sigmoid
from htjax.squircles import beta_rot
from htjax.transforms._betas import (
    obstacle_betas,
    obstacle_ray_lengths_xy,
    workspace_beta,
    workspace_ray_length,
)


def obstacle_directions(world, q):
    """r_j = ‖q − c_j‖, the unit direction n̂_j = (q − c_j)/r_j as x and y arrays, and the ray length
    ρ_j(n̂_j), for every slot: four arrays of shape (C,) (x and y apart: see :mod:`htjax.squircles`)."""
    dx, dy = q[0] - world.centers[:, 0], q[1] - world.centers[:, 1]
    nx, ny = safe_unit_xy(dx, dy)
    return safe_norm_xy(dx, dy), nx, ny, obstacle_ray_lengths_xy(world, nx, ny)


def _switch_base(world, q, q_goal, beta0):
    """(ln(γ/λ), ln β̂₀) with γ = ‖q − q_G‖²: the terms that every σ_i's logit shares."""
    return safe_log(jnp.sum((q - q_goal) ** 2)) - jnp.log(world.lam), log_rescaled(beta0)


def workspace_logit(base, total, log_b0):
    """The logit of the workspace switch σ₀: ln(γ/λ) + 2 Σ_j ln β̂_j − ln β̂₀ (module docstring), from
    ``base`` = ln(γ/λ), ``total`` = ln β̂₀ + Σ_j ln β̂_j and ``log_b0`` = ln β̂₀."""
    return base + 2.0 * total - 3.0 * log_b0


def _workspace_displacement(world, q):
    """T₀ − q = r (ρ₀/ρ₀(n̂) − 1) g₀⁴ n̂."""
    d0 = q - world.ws_center
    r0 = safe_norm(d0)
    n0 = safe_unit(d0)
    rho0_dir = workspace_ray_length(world, n0)
    g0 = r0 / rho0_dir
    return r0 * (world.rho0 / rho0_dir - 1.0) * g0**4 * n0


def star_to_sphere_stars_only(world, q, q_goal):
    """:func:`star_to_sphere` computed over the star slots only: a loop over the slots whose body runs
    (``lax.cond`` on the world's mask, which is not batched under a vmap over points) only for the stars
    and stores ln β̂_i and the displacement's coefficient, then a second such loop for the switches, which
    need the sum of every star's ln β̂. Until 2026-12-24 the switches ran as (C,) vectors over every slot
    (office: a sigmoid for each of 30 slots where 6 hold stars); this map alone, forward mode at 4,096
    office points, one thread: 4.2 → 2.3 ms (min of 30; medians 8.5 → 3.0 ms), with 1/ρ_i(n̂) =
    sqrt(g_i²/r²) (one square root less) and ln β̂ = −log1p(1/β) (one logarithm less,
    :func:`htjax.numerics.log_rescaled`).

    The same map to round-off (the sums run in another order, and T_i comes from β_i): the gauge
    g_i = sqrt(1 + β_i) = r/ρ_i(n̂) is degree-1 homogeneous about c_i (:mod:`htjax.squircles`), so
    T_i − q = r (ρ_i^M/ρ_i(n̂) − 1) g_i⁻⁴ n̂ = (ρ_i^M g_i/r − 1) g_i⁻⁴ (q − c_i), and each star's β_i,
    computed once, gives both its switch and its displacement without a ray length. :func:`star_to_sphere`
    evaluates every slot and masks, so that its cost scales with the capacity rather than with the number of
    stars (office: 6 stars of 30 slots; measured, φ+∇φ on a 200 × 200 grid: 6.6 → 1.6 µs per point for this
    map). Measured 2026-12-24 (office, 200 × 200 grid, one thread, CPU time): two loops (β_i in each, the
    displacement from ray lengths) 280k φ+∇φ points/s, one loop storing β_i 333k, and with T_i from β_i
    (this form) 384k; φ 900k → 950k-1.0M; through the API on two cores φ 1.42M → 1.69M, φ+∇φ 703k → 744k.
    Tried the same day, not kept: loops of the stars' count over their gathered slots (no cond; a while
    loop), here, in sphere→point, the obstacle product and the batch purge: the same values bit for bit but
    slower (office 200 × 200, two cores: φ 1.46M → 0.88M, φ+∇φ 664k → 502k points/s); the capacity loops
    and forest→star's Newton steps unrolled (fori_loop's unroll 2 / 4): no gain beyond the noise.
    """
    stars = world.active & (world.parent == ROOT)
    beta0 = workspace_beta(world, q)
    base, log_b0 = _switch_base(world, q, q_goal, beta0)

    def body(i, acc):
        def on(a):
            log_b, scale = a
            dx, dy = q[0] - world.centers[i, 0], q[1] - world.centers[i, 1]
            b = beta_rot(q, world.centers[i], world.half[i], world.rot[i], world.kappa[i])
            g2 = jnp.maximum(1.0 + b, 1e-6)  # g_i² > 1 on the star world's free space
            r2 = dx * dx + dy * dy
            far = r2 > 1e-24  # finite at the centre too (not free space)
            inv_rho = jnp.where(far, jnp.sqrt(g2 / jnp.where(far, r2, 1.0)), 0.0)  # g_i/r = 1/ρ_i(n̂)
            s = (world.sphere_radius[i] * inv_rho - 1.0) / (g2 * g2)
            return log_b.at[i].set(log_rescaled(b)), scale.at[i].set(s)

        return jax.lax.cond(stars[i], on, lambda a: a, acc)

    # the carry starts from 0·input, not zeros: batched from the start, so vmap/jvp trace the loop once
    zeros = 0.0 * q[0] + jnp.zeros(world.capacity, q.dtype)
    log_b, scale = jax.lax.fori_loop(0, world.capacity, body, (zeros, zeros))
    total = jnp.sum(log_b) + log_b0

    def add(i, acc):  # σ_i (ρ^M g/r − 1)/g⁴ (q − c_i), again over the stars only
        def on(a):
            return a + sigmoid(base + total - 2.0 * log_b[i]) * scale[i] * (q - world.centers[i])

        return jax.lax.cond(stars[i], on, lambda a: a, acc)

    disp = jax.lax.fori_loop(0, world.capacity, add, 0.0 * q)
    sigma0 = sigmoid(workspace_logit(base, total, log_b0))
    return q + disp + sigma0 * _workspace_displacement(world, q)


def star_to_sphere(world, q, q_goal):
    """Φ_{S→M}(q) for one point q (2,) of the star world; the goal q_G is a fixed point."""
    stars = world.active & (world.parent == ROOT)
    betas = obstacle_betas(world, q)
    beta0 = workspace_beta(world, q)
    log_b = jnp.where(stars, log_rescaled(betas), 0.0)
    base, log_b0 = _switch_base(world, q, q_goal, beta0)
    total = jnp.sum(log_b) + log_b0
    sigma = jnp.where(stars, sigmoid(base + total - 2.0 * log_b), 0.0)  # (C,)
    sigma0 = sigmoid(workspace_logit(base, total, log_b0))
    # obstacle displacements T_i − q = r (ρ^M/ρ(n̂) − 1) g⁻⁴ n̂ (x and y apart: see htjax.squircles)
    r, nx, ny, rho_dir = obstacle_directions(world, q)
    g = jnp.maximum(r / rho_dir, 1e-3)
    scale = sigma * r * (world.sphere_radius / rho_dir - 1.0) * g**-4
    return (q + jnp.stack([jnp.sum(scale * nx), jnp.sum(scale * ny)])
            + sigma0 * _workspace_displacement(world, q))
