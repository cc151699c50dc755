"""htjax.numerics: the safe forms agree with the plain ones where those are defined, and stay finite where
they are not."""

import jax
import jax.numpy as jnp
import numpy as np

from htjax.numerics import safe_norm, safe_norm_xy, safe_unit, safe_unit_xy


def test_xy_forms_equal_the_stacked_ones_and_are_safe_at_zero():
    v = jnp.asarray(np.random.default_rng(1).normal(size=(50, 2)))
    np.testing.assert_allclose(safe_norm_xy(v[:, 0], v[:, 1]), safe_norm(v), rtol=1e-15)
    ux, uy = safe_unit_xy(v[:, 0], v[:, 1])
    np.testing.assert_allclose(np.stack([ux, uy], -1), safe_unit(v), rtol=1e-15)
    assert float(safe_norm_xy(0.0, 0.0)) == 0.0 and tuple(map(float, safe_unit_xy(0.0, 0.0))) == (1.0, 0.0)
    grads = jax.grad(lambda x, y: safe_norm_xy(x, y) + sum(safe_unit_xy(x, y)), argnums=(0, 1))(0.0, 0.0)
    assert all(np.isfinite(float(g)) for g in grads)


def test_log_rescaled_is_accurate_from_tiny_to_huge_beta():
    """ln β̂ = ln(β/(1 + β)) (the switches' rescaled β, SPEC §3) to 1e-14 relative against an exact
    reference (ln β − ln(1 + β) in 400-digit decimal arithmetic) from β = 1e-149 to 1e300, where ln β̂ → −1/β
    (ln β − log1p(β) lost it to cancellation: ~1e-5 relative at β = 1e10); ln(BETA_FLOOR) at and below its
    floor, with finite derivatives (1/(β(1 + β)), zero below the floor) at every β."""
    import decimal

    import jax

    from htjax.numerics import BETA_FLOOR, log_rescaled

    decimal.getcontext().prec = 400  # 1 + 1e300 exactly
    betas = [1e-149, 1e-100, 1e-12, 1e-3, 0.5, 1.0, 7.0, 1e3, 1e10, 1e15, 1e100, 1e300]
    got = np.asarray(log_rescaled(jnp.asarray(betas)))
    ref = [float(decimal.Decimal(b).ln() - (1 + decimal.Decimal(b)).ln()) for b in betas]
    np.testing.assert_allclose(got, ref, rtol=1e-14, atol=0)
    low = jnp.asarray([0.0, -1.0, 1e-320, 1e-200])
    np.testing.assert_allclose(np.asarray(log_rescaled(low)), np.log(BETA_FLOOR), rtol=1e-15)
    np.testing.assert_array_equal(np.asarray(jax.vmap(jax.grad(log_rescaled))(low)), 0.0)
    d = np.asarray(jax.vmap(jax.grad(log_rescaled))(jnp.asarray(betas)))
    assert np.all(np.isfinite(d)) and np.all(d[:-1] > 0)  # 1/(β(1 + β)) underflows only at 1e300
    np.testing.assert_allclose(d[:-1], [1 / (b * (1 + b)) for b in betas[:-1]], rtol=1e-12)
