"""Forest of stars → star world by leaf purging (SPEC §2, paper eqs. [13]–[19]).

Φ_{F→S} = Φ_N ∘ … ∘ Φ_1 with Φ_n = f_{n,1} ∘ … ∘ f_{n,d_n}; here every non-root obstacle is purged
one at a time, deepest first, in the order ``world.order`` (a composition, as the paper's
leaf-by-leaf method does). One purge step for leaf i with parent i* and common centre p_i:

    f_i(q) = (1 − σ_i(q)) q + σ_i(q) T_i(q),                 T_i(q) = ν_i(q)(q − p_i) + p_i   [18]
    ν_i(q) = ρ_{i*}(q) (1 + β_i κ̃_i/(1 + κ̃_i)) / ‖q − p_i‖     (corrected [17], SPEC §2)
    σ_i(q) = γ β̄_i / (γ β̄_i + ξ_{d_i} β_i),  γ = ‖q − q_G‖²    [19], with rescaled β̂ = β/(1+β)

computed in log space: σ_i = sigmoid(ln γ + ln β̄̂_i − ln ξ − ln β̂_i). Walls (children of the
workspace) use β_{i*} := β₀ and the entry distance into the workspace as ρ_{i*}; their β̄_i omits β₀.
"""

import jax
import jax.numpy as jnp

from htjax.forest import WORKSPACE
from htjax.numerics import positive_prod, rescaled, safe_norm, safe_sqrt, safe_unit
from htjax.squircles import gauge_rot, unrotate
from htjax.transforms._betas import obstacle_betas, workspace_beta

N_NEWTON = 3  # stop-gradient Newton steps from the rectangle bound (then one differentiable step)


def _newton(f, t0, n_iter):
    """Solve f(t) = 0 by Newton: n_iter steps without gradient, then one differentiable step.

    The last step makes autodiff see the implicit-function derivative −f_θ/f_t of the exact root.
    """

    def step(t):
        val, slope = jax.jvp(f, (t,), (jnp.ones_like(t),))
        ok = jnp.abs(slope) > 1e-12
        return jnp.where(ok, t - val / jnp.where(ok, slope, 1.0), t)

    t = jax.lax.stop_gradient(t0)
    t = jax.lax.fori_loop(0, n_iter, lambda _, t: jax.lax.stop_gradient(step(t)), t)
    return step(t)


def slab_distance(center, half, rot, p, n, entry):
    """Exit (entry=False) or entry (entry=True) distance along p + t n of the rectangle with the
    squircle's centre, half-widths and rotation: the slab method, closed form.

    A squircle lies inside its rectangle, so this bounds the squircle's exit distance from above and
    its entry distance from below: a monotone start for Newton on the convex gauge.
    """
    z = unrotate(rot, p - center)
    m = unrotate(rot, n)
    small = jnp.abs(m) < 1e-12
    m_safe = jnp.where(small, 1.0, m)
    t1 = (-half - z) / m_safe
    t2 = (half - z) / m_safe
    t_far = jnp.where(small, jnp.inf, jnp.maximum(t1, t2))
    t_near = jnp.where(small, -jnp.inf, jnp.minimum(t1, t2))
    return jnp.where(entry, jnp.maximum(jnp.max(t_near), 0.0), jnp.min(t_far))


def parent_ray_length(world, par_slot, is_wall, p, n):
    """ρ_{i*}: distance from p_i along the unit n to the parent's boundary [15]–[16].

    Regular parent: solve g_{i*}(p + t n) = 1 (g is convex along the ray) by Newton from the exit
    distance of the enclosing rectangle, an upper bound: monotone convergence. Exact and smooth for
    any κ (SPEC §2: the paper's piecewise half-widths are exact only at κ = 1). Wall (the parent is
    the outside of the workspace): the entry distance, the first root of g₀(p + t n) = 1, by Newton
    from the rectangle's entry distance, a lower bound (convex, decreasing there: monotone).
    """
    center = jnp.where(is_wall, world.ws_center, world.centers[par_slot])
    half = jnp.where(is_wall, world.ws_half, world.half[par_slot])
    rot = jnp.where(is_wall, world.ws_rot, world.rot[par_slot])
    kappa = jnp.where(is_wall, world.ws_kappa, world.kappa[par_slot])
    t0 = slab_distance(center, half, rot, p, n, is_wall)
    t0 = jnp.where(jnp.isfinite(t0), t0, 0.0)
    return _newton(lambda t: gauge_rot(p + t * n, center, half, rot, kappa) - 1.0, t0, N_NEWTON)


def smooth_max_helpers(beta_parent, beta_i, E):
    """κ̃_i and β̃_i of SPEC §2: a + b + sqrt(a² + b²) with b = ±(β_i − 2E_i)."""
    b = beta_i - 2.0 * E
    k_tilde = beta_parent + b + safe_sqrt(beta_parent**2 + b**2)
    b_tilde = beta_parent - b + safe_sqrt(beta_parent**2 + b**2)
    return k_tilde, b_tilde


def purge_step(world, q, q_goal, t):
    """Apply f_i for the t-th leaf of the purge order to one point q (2,) (eqs. [17]–[19]).

    The displacement T_i − q is localised by w_i = (1 + β_i)⁻² = g_i⁻⁴ (1 on ∂O_i): the paper's ν_i
    grows like β_i far from the leaf while σ_i, built from rescaled β̂ ≤ 1, does not decay, so the
    literal map moves far-away points by metres (measured: 0.7 m at 5 m from a wall, office world).
    """
    i = world.order[t]
    valid = world.order_mask[t]
    betas = obstacle_betas(world, q)
    beta0 = workspace_beta(world, q)
    par = world.parent[i]
    is_wall = par == WORKSPACE
    par_slot = jnp.maximum(par, 0)
    beta_i = betas[i]
    beta_par = jnp.where(is_wall, beta0, betas[par_slot])
    k_tilde, b_tilde = smooth_max_helpers(beta_par, beta_i, world.E[i])
    # β̄̂_i: the remaining obstacles except i and i*, the workspace unless i is a wall, and β̃_i.
    # A plain product of rescaled β̂ ∈ [0, 1): it cannot overflow, and it underflows only within
    # ~1e-250 m of a boundary, where σ_i → 0 is the right limit anyway.
    slots = jnp.arange(world.capacity)
    remaining = world.active & (world.rank > t) & (slots != jnp.where(is_wall, -1, par_slot))
    bbar = (
        positive_prod(jnp.where(remaining, rescaled(betas), 1.0))
        * jnp.where(is_wall, 1.0, rescaled(beta0))
        * rescaled(b_tilde)
    )
    gamma = jnp.sum((q - q_goal) ** 2)
    num = gamma * bbar
    den = num + world.xi[world.depth[i]] * rescaled(beta_i)
    sigma = jnp.where(den > 0, num / jnp.where(den > 0, den, 1.0), 0.0)
    # T_i(q) = p_i + ρ_{i*}(n̂) (1 + β_i κ̃/(1 + κ̃)) n̂, n̂ = (q − p_i)/‖q − p_i‖
    p = world.p[i]
    n_hat = safe_unit(q - p)
    rho_par = parent_ray_length(world, par_slot, is_wall, p, n_hat)
    k_pos = jnp.maximum(k_tilde, 0.0)
    T = p + rho_par * (1.0 + beta_i * k_pos / (1.0 + k_pos)) * n_hat
    weight = 1.0 / (1.0 + jnp.maximum(beta_i, 0.0)) ** 2
    q_new = q + sigma * weight * (T - q)
    return jnp.where(valid, q_new, q)


def forest_to_star(world, q, q_goal):
    """Φ_{F→S}(q): purge every leaf, deepest first (eq. [13]); one point q (2,), goal q_G (2,).

    The goal is a fixed point of every purge step (σ_i(q_G) = 0).
    """

    def body(t, q):
        # order_mask does not depend on q, so under vmap this stays a real branch: padded steps cost nothing.
        return jax.lax.cond(world.order_mask[t], lambda q: purge_step(world, q, q_goal, t), lambda q: q, q)

    return jax.lax.fori_loop(0, world.capacity, body, q)
