"""SPEC §1: β, gauge, ray length, NaN-safe gradients at the centre."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import htjax  # noqa: F401
from htjax.shapes import Squircle, beta_np, boundary_points_np, ray_length_np
from htjax.squircles import beta, gauge, ray_length

_beta = jax.jit(beta)
_gauge = jax.jit(gauge)
_ray = jax.jit(ray_length)


@settings(deadline=None, max_examples=60)
@given(
    w=st.floats(0.1, 3.0), h=st.floats(0.1, 3.0), th=st.floats(-3.1, 3.1), s=st.floats(0.0, 0.999),
    ang=st.floats(0.0, 6.28), scale=st.floats(0.05, 3.0),
)
def test_gauge_is_radial_ratio_and_boundary_is_zero(w, h, th, s, ang, scale):
    sq = Squircle((0.3, -0.2), (w, h), th, s)
    args = (jnp.asarray(sq.center), jnp.asarray(sq.half), th, s)
    n = jnp.array([np.cos(ang), np.sin(ang)])
    rho = _ray(n, *args[1:])
    on = jnp.asarray(sq.center) + rho * n
    assert abs(float(_beta(on, *args))) < 1e-9
    q = jnp.asarray(sq.center) + scale * rho * n
    # g = ‖z‖/ρ_sc(ẑ): linear along rays from the centre
    np.testing.assert_allclose(float(_gauge(q, *args)), scale, rtol=1e-9)
    # on the boundary itself β is 0 up to round-off (hypothesis found scale = 1.0)
    if abs(scale - 1.0) > 1e-9:
        assert (float(_beta(q, *args)) < 0) == (scale < 1)


def test_numpy_and_jax_agree():
    sq = Squircle((1.0, 2.0), (0.8, 0.3), 0.4, 0.9)
    q = np.random.default_rng(0).uniform(0, 3, (50, 2))
    jb = jax.vmap(lambda p: beta(p, jnp.asarray(sq.center), jnp.asarray(sq.half), 0.4, 0.9))(q)
    np.testing.assert_allclose(np.asarray(jb), beta_np(q, sq), rtol=1e-12, atol=1e-12)
    pts = boundary_points_np(sq, 64)
    np.testing.assert_allclose(beta_np(pts, sq), 0.0, atol=1e-12)
    assert ray_length_np(np.array([1.0, 0.0]), Squircle((0, 0), (2, 2), 0, 0.0)) == pytest.approx(1.0)


def test_gradient_is_finite_at_the_centre():
    g = jax.grad(lambda q: beta(q, jnp.zeros(2), jnp.ones(2), 0.0, 0.99))(jnp.zeros(2))
    assert np.all(np.isfinite(np.asarray(g)))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(center=(0, 0), size=(0, 1)), "size"),
        (dict(center=(0, 0), size=(1, 1), s=1.0), "s"),
        (dict(center=(0, float("nan")), size=(1, 1)), "center"),
        (dict(center=(0, 0, 0), size=(1, 1)), "center"),
    ],
)
def test_bad_squircles_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Squircle(**kwargs)


def test_inflation():
    sq = Squircle((0, 0), (1.0, 0.5), 0.0, 0.99).inflated(0.1)
    assert sq.size == pytest.approx((1.2, 0.7))
    with pytest.raises(ValueError, match="inflating"):
        Squircle((0, 0), (0.1, 0.1)).inflated(-0.1)
