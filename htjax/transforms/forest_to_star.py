"""Forest of stars → star world by leaf purging (SPEC §2, paper eqs. [13]–[19]).

Φ_{F→S} = Φ_N ∘ … ∘ Φ_1 with Φ_n = f_{n,1} ∘ … ∘ f_{n,d_n}; here every non-root obstacle is purged
one at a time, deepest first, in the order ``world.order`` (a composition, as the paper's
leaf-by-leaf method does). One purge step for leaf i with parent i* and common centre p_i:

    f_i(q) = (1 − σ_i(q)) q + σ_i(q) T_i(q),                 T_i(q) = ν_i(q)(q − p_i) + p_i   [18]
    ν_i(q) = ρ_{i*}(q) (1 + β_i κ̃_i/(1 + κ̃_i)) / ‖q − p_i‖     (corrected [17], SPEC §2)
    σ_i(q) = A/(A + ξ_{d_i} β̂_i),  A = 1 − s(t_i),  t_i = β_i/(β_i − β_i^D)   (compact switch, replaces [19])

The paper's switch [19], σ_i = γ β̄_i/(γ β̄_i + ξ β_i) with the product β̄_i over all other obstacles,
is 0 on the other boundaries only because β̄_i vanishes there, so it needs ξ ≈ 1e4–1e8 to stay local,
and then the whole purge happens within ~0.1 µm of the leaf (measured in ``office``: descents pinned
there, φ dipping to 0.51 at 1 nm from a wall). The compact switch is exactly 0 outside the leaf's support,
the squircle O_i grown by D_i metres on every side (β_i^D: its β), which by construction reaches no other
boundary, so ξ can be O(0.1) and the purge is spread over centimetres to decimetres. t_i runs from 0 on ∂O_i
to 1 on the support's edge. Walls (children of the workspace) use β_{i*} := β₀ and the entry distance into
the workspace as ρ_{i*}.
"""

import jax
import jax.numpy as jnp

from htjax.forest import WORKSPACE
from htjax.numerics import rescaled, safe_sqrt, safe_unit, smooth_switch
from htjax.squircles import beta_rot, gauge_rot, unrotate

# Newton steps from the rectangle bound (monotone, then quadratic). Measured 2026-12-24 at the free points
# of every leaf's support (20,000 samples per world), worst relative error of ρ_{i*} after 3 / 4 / 5 steps:
# office 2.5e-5 / 1.4e-9 / 2.0e-14, cluttered 3.9e-7 / 6.0e-14 / 5.9e-15, a random forest 1.8e-4 / 1.1e-8 /
# 1.4e-14 (the rectangle's exit overshoots by up to 160% past a round corner). 6 steps cost what 4 did (the
# purge's forward-mode kernel, office 200 × 200, one thread: 43.8 / 45.0 ms for 4 / 6; they run on primals).
N_NEWTON = 6


def _residual(t, p, n, center, half, rot, kappa):
    return gauge_rot(p + t * n, center, half, rot, kappa) - 1.0


def _newton_step(t, args):
    val, slope = jax.jvp(lambda tt: _residual(tt, *args), (t,), (jnp.ones_like(t),))
    ok = jnp.abs(slope) > 1e-12
    return jnp.where(ok, t - val / jnp.where(ok, slope, 1.0), t)


@jax.custom_jvp
def ray_root(t0, p, n, center, half, rot, kappa):
    """The root t of g(p + t n) = 1 (g: the squircle's gauge) by N_NEWTON Newton steps from t0.

    Its derivatives are the implicit function theorem's, dt = −(∂g/∂(p, n, shape)·d(·))/(∂g/∂t) at the root,
    exact to every order (the rule is itself differentiable and calls ray_root for the root), and independent
    of the start t0. Differentiating through a last Newton step instead gave first derivatives off by
    O(residual) and second derivatives (the controller's J_Υ) off by up to 12% at free office points (tested);
    the cost is the same (office, one core: the purge's forward-over-forward 19–22 µs per point either way).
    """
    args = (p, n, center, half, rot, kappa)
    return jax.lax.fori_loop(0, N_NEWTON, lambda _, t: _newton_step(t, args), t0)


@ray_root.defjvp
def _ray_root_jvp(primals, tangents):
    t = ray_root(*primals)
    args, dargs = primals[1:], tangents[1:]
    _, f_dot = jax.jvp(lambda *a: _residual(t, *a), args, dargs)
    _, f_t = jax.jvp(lambda tt: _residual(tt, *args), (t,), (jnp.ones_like(t),))
    ok = jnp.abs(f_t) > 1e-12
    return t, jnp.where(ok, -f_dot / jnp.where(ok, f_t, 1.0), 0.0)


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


def parent_shape(world, par_slot, is_wall):
    """(centre, half-widths, rot, κ) of leaf i's parent: the workspace's for a wall, else slot par_slot's."""
    return tuple(jnp.where(is_wall, a, b[par_slot]) for a, b in (
        (world.ws_center, world.centers), (world.ws_half, world.half), (world.ws_rot, world.rot),
        (world.ws_kappa, world.kappa)))


def parent_ray_length(world, par_slot, is_wall, p, n):
    """ρ_{i*}: distance from p_i along the unit n to the parent's boundary [15]–[16].

    Regular parent: solve g_{i*}(p + t n) = 1 (g is convex along the ray) by Newton from the exit
    distance of the enclosing rectangle, an upper bound: monotone convergence. Exact and smooth for
    any κ (SPEC §2: the paper's piecewise half-widths are exact only at κ = 1). Wall (the parent is
    the outside of the workspace): the entry distance, the first root of g₀(p + t n) = 1, by Newton
    from the rectangle's entry distance, a lower bound (convex, decreasing there: monotone).
    """
    center, half, rot, kappa = parent_shape(world, par_slot, is_wall)
    t0 = slab_distance(center, half, rot, p, n, is_wall)
    t0 = jnp.where(jnp.isfinite(t0), t0, 0.0)
    return ray_root(jax.lax.stop_gradient(t0), p, n, center, half, rot, kappa)


def kappa_tilde(beta_parent, beta_i, E):
    """κ̃_i of SPEC §2: a + b + sqrt(a² + b²) with a = β_{i*}, b = β_i − 2E_i (its companion β̃_i entered only
    the paper's switch [19], which the compact switch replaced)."""
    b = beta_i - 2.0 * E
    return beta_parent + b + safe_sqrt(beta_parent**2 + b**2)


def support_beta(world, q, i):
    """β_i^D(q): β of leaf i's purge support, the squircle O_i with half-widths a_i + D_i
    (D_i = world.support[i] [m], :func:`htjax.world.purge_supports`); < 0 inside the support."""
    return beta_rot(q, world.centers[i], world.half[i] + world.support[i], world.rot[i], world.kappa[i])


def support_radius(world, i):
    """‖a_i + D_i‖, the half-diagonal of the rectangle that holds leaf i's purge support
    (:func:`support_beta`): no point of the support lies further from c_i (:func:`forest_to_star_batch`'s
    first skip test)."""
    return jnp.sqrt(jnp.sum((world.half[i] + world.support[i]) ** 2))


def purge_margin(world, i):
    """E_i as κ̃_i uses it: the larger of world.E[i] and ½((1 + D_i/a₁)² + (1 + D_i/a₂)² − 1), an upper bound
    of ½ β_i on the support (β_sc(z) ≤ ‖z‖² − 1, and the support lies in the rectangle of half-widths
    a + D_i), so that b = β_i − 2E_i ≤ 0 and κ̃_i = 0 on the parent's boundary wherever the purge acts."""
    z = 1.0 + world.support[i] / world.half[i]
    return jnp.maximum(world.E[i], 0.5 * (jnp.sum(z**2) - 1.0))


def purge_switch(world, beta_i, beta_sup, i):
    """σ_i of the compact purge switch (SPEC §2, corrected [19]):

        σ_i = A/(A + ξ_{d_i} β̂_i),   A = 1 − s(t_i),   t_i = β_i/(β_i − β_i^D),   β̂ = β/(1 + β),

    with s the C^∞ switch of eq. [1] (s(0) = 0, s(x ≥ 1) = 1) and β_i^D the support's β
    (:func:`support_beta`). t_i = 0 on ∂O_i, rises along every ray from a point inside O_i (both β's rise
    there) and reaches 1 on the support's edge, so σ_i = 1 on ∂O_i, decreases outwards (which keeps the purge
    fold-free) and is exactly 0 outside the support, which never reaches another obstacle still to be purged,
    nor the workspace boundary unless i is a wall. The support is a layer of uniform width D_i in metres: a
    support {β_i < δ} of β itself (until 2026-12-21) was ~10× thinner along the long faces of an elongated
    leaf than beyond its tips, and descents 2-cycled across its fringe.
    """
    b = jnp.maximum(beta_i, 0.0)
    gap = b - beta_sup
    inside = (beta_sup < 0) & (gap > 0)
    t = jnp.where(inside, b / jnp.where(inside, gap, 1.0), 1.0)
    A = 1.0 - smooth_switch(jnp.clip(t, 0.0, 1.0), 1.0)
    den = A + world.xi[world.depth[i]] * rescaled(b)
    return jnp.where(den > 0, A / jnp.where(den > 0, den, 1.0), 0.0)


def purge_step(world, q, t):
    """Apply f_i for the t-th leaf of the purge order to one point q (2,) (eqs. [17]–[19]).

    f_i(q) = q + σ_i(q) (T_i(q) − q) moves q along the ray from p_i only, so its Jacobian in polar
    coordinates about p_i is triangular: det J = (f_r/r) ∂f_r/∂r > 0 wherever σ_i decreases outwards and T_i
    lies between p_i and q, which :func:`purge_margin` ensures (κ̃_i = 0 on the parent's boundary inside the
    support, so the parent's boundary stays in place).
    """
    i = world.order[t]
    valid = world.order_mask[t]
    par = world.parent[i]
    is_wall = par == WORKSPACE
    par_slot = jnp.maximum(par, 0)
    beta_i = beta_rot(q, world.centers[i], world.half[i], world.rot[i], world.kappa[i])
    # β_{i*}: the parent's β, or β₀ = −β_sc(z₀) for a wall (one β evaluated, not both and a select)
    beta_par = jnp.where(is_wall, -1.0, 1.0) * beta_rot(q, *parent_shape(world, par_slot, is_wall))
    k_tilde = kappa_tilde(beta_par, beta_i, purge_margin(world, i))
    sigma = purge_switch(world, beta_i, support_beta(world, q, i), i)
    # T_i(q) = p_i + ρ_{i*}(n̂) (1 + β_i κ̃/(1 + κ̃)) n̂, n̂ = (q − p_i)/‖q − p_i‖
    p = world.p[i]
    n_hat = safe_unit(q - p)
    rho_par = parent_ray_length(world, par_slot, is_wall, p, n_hat)
    k_pos = jnp.maximum(k_tilde, 0.0)
    T = p + rho_par * (1.0 + beta_i * k_pos / (1.0 + k_pos)) * n_hat
    return jnp.where(valid, q + sigma * (T - q), q)


def forest_to_star(world, q):
    """Φ_{F→S}(q): purge every leaf, deepest first (eq. [13]); one point q (2,).

    The compact switch does not depend on the goal, so the goal moves too when it lies in a leaf's support:
    the star-world goal is ``forest_to_star(world, q_goal)`` (:func:`htjax.fields.goal_star`).
    """

    def body(t, q):
        # order_mask does not depend on q, so under vmap this stays a real branch: padded steps cost nothing.
        return jax.lax.cond(world.order_mask[t], lambda q: purge_step(world, q, t), lambda q: q, q)

    return jax.lax.fori_loop(0, world.capacity, body, q)


def forest_to_star_batch(world, qs):
    """:func:`forest_to_star` of a batch of points qs (m, 2), skipping each leaf's step for the whole batch
    when no point lies in that leaf's support.

    Outside the support {β_i^D < 0} the compact switch σ_i is exactly 0 with all its derivatives, so the step
    is exactly the identity there; the result is that of ``vmap(forest_to_star)`` (to round-off: XLA fuses the
    two forms differently; measured on office, φ and ∇φ within 1e-13 and 4e-12 relative), also under jvp,
    jacfwd and grad: the skip test reads only the primal points. The saving needs spatially coherent batches:
    :func:`htjax.api.run_batched` sorts a batch along a Morton curve and :func:`htjax.fields.navigation_batch`
    evaluates it in tiles of :data:`htjax.fields.TILE` points (measured, office 200 × 200 grid: 5–7% of the 16
    leaves' steps run in tiles of 64–256 points, against 100% point by point).

    The skip test itself runs in two stages: the batch's bounding box against the circle about c_i of
    radius :func:`support_radius`, which holds the support, and only where they meet, β_i^D at every point.
    Measured 2026-12-24 (200 × 200 grids, two cores, through the API; the same values bit for bit): φ+∇φ
    office 733k → 832k, cluttered 871k → 953k points/s. Tried, not kept: steps run per sub-tile of 16 / 32 /
    64 points inside a tile that needs one (a point in the support; 44% of the points of office's tiles that
    run a step are): no gain beyond the noise.
    """

    def body(t, qs):
        i = world.order[t]
        probe = jax.lax.stop_gradient(qs)
        c = world.centers[i]
        nearest = jnp.clip(c, jnp.min(probe, axis=0), jnp.max(probe, axis=0)) - c  # box point nearest c_i
        near = world.order_mask[t] & (jnp.sum(nearest**2) <= support_radius(world, i) ** 2)
        step = jax.vmap(purge_step, in_axes=(None, 0, None))

        def exact(qs):
            inside = jnp.any(jax.vmap(lambda q: support_beta(world, q, i))(probe) < 0)
            return jax.lax.cond(inside, lambda qs: step(world, qs, t), lambda qs: qs, qs)

        return jax.lax.cond(near, exact, lambda qs: qs, qs)

    return jax.lax.fori_loop(0, world.capacity, body, qs)
