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
