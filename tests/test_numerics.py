"""htjax.numerics: the safe forms agree with the plain ones where those are defined, and stay finite where
they are not."""

import jax
import jax.numpy as jnp
import numpy as np

from htjax.numerics import positive_prod, safe_norm, safe_norm_xy, safe_unit, safe_unit_xy


def test_positive_prod_value_and_derivatives_match_jnp_prod():
    """The custom JVP of positive_prod (Π · Σ dx/x) against autodiff through jnp.prod: first order (forward
    and reverse) and second order (forward over forward, as the controller's J_Υ uses it)."""
    x = jnp.asarray(np.random.default_rng(0).uniform(1e-3, 1.0, (5, 7)))
    np.testing.assert_allclose(positive_prod(x), jnp.prod(x, axis=-1), rtol=1e-15)
    f = lambda v: jnp.sin(3.0 * positive_prod(v * v))  # noqa: E731  (x enters non-linearly)
    g = lambda v: jnp.sin(3.0 * jnp.prod(v * v, axis=-1))  # noqa: E731
    for k in range(x.shape[0]):
        np.testing.assert_allclose(jax.jacfwd(f)(x[k]), jax.jacfwd(g)(x[k]), rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(jax.grad(f)(x[k]), jax.grad(g)(x[k]), rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(jax.jacfwd(jax.jacfwd(f))(x[k]), jax.jacfwd(jax.jacfwd(g))(x[k]), rtol=1e-10,
                                   atol=1e-14)


def test_positive_prod_is_finite_with_zero_and_tiny_factors():
    """A factor of 0 (a point on a boundary) or below 1e-300 gives a zero product with a finite derivative."""
    for x in (jnp.array([0.5, 0.0, 0.3]), jnp.array([0.5, 1e-310, 0.3])):
        assert float(positive_prod(x)) < 1e-300
        assert np.all(np.isfinite(np.asarray(jax.jacfwd(positive_prod)(x))))
        assert np.all(np.isfinite(np.asarray(jax.grad(positive_prod)(x))))


def test_xy_forms_equal_the_stacked_ones_and_are_safe_at_zero():
    v = jnp.asarray(np.random.default_rng(1).normal(size=(50, 2)))
    np.testing.assert_allclose(safe_norm_xy(v[:, 0], v[:, 1]), safe_norm(v), rtol=1e-15)
    ux, uy = safe_unit_xy(v[:, 0], v[:, 1])
    np.testing.assert_allclose(np.stack([ux, uy], -1), safe_unit(v), rtol=1e-15)
    assert float(safe_norm_xy(0.0, 0.0)) == 0.0 and tuple(map(float, safe_unit_xy(0.0, 0.0))) == (1.0, 0.0)
    grads = jax.grad(lambda x, y: safe_norm_xy(x, y) + sum(safe_unit_xy(x, y)), argnums=(0, 1))(0.0, 0.0)
    assert all(np.isfinite(float(g)) for g in grads)
