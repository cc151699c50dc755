"""The oriented field Υ (SPEC §6): Γ = I where φ ≥ 0.9, the dipole near the goal, J_Υ = finite differences,
NaN safety, and boundary validation. Everything runs on `hardware` (8 obstacles: cheap to compile)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import free_samples

from htjax.oriented import (
    oriented_directional,
    oriented_field,
    oriented_field_parts,
    oriented_jacobian,
    oriented_point,
)


@pytest.fixture(scope="module")
def hw(scenarios):
    sc = scenarios["hardware"]
    reg = sc.regions["d1"]
    return sc.world, np.array([*reg.center, reg.theta])


def test_gamma_is_identity_where_phi_is_at_least_0_9(hw):
    world, goal = hw
    pts = free_samples(world, 1024, seed=3)
    parts = oriented_field_parts(world, goal, pts)
    phi = np.asarray(parts["phi"])
    high = phi >= 0.9
    assert high.sum() >= 10  # enough samples to test the property on
    gam = np.asarray(parts["gamma"])[high]
    np.testing.assert_allclose(gam, np.broadcast_to(np.eye(2), gam.shape), atol=1e-9)
    np.testing.assert_allclose(np.asarray(parts["upsilon"])[high], -np.asarray(parts["grad"])[high],
                               rtol=1e-9, atol=1e-15)
    # Γ is a rotation everywhere: ‖Υ‖ = ‖∇φ‖
    np.testing.assert_allclose(np.linalg.norm(parts["upsilon"], axis=-1),
                               np.linalg.norm(parts["grad"], axis=-1), rtol=1e-12)


def test_field_is_zero_and_finite_at_the_goal_and_off_free_space(hw):
    world, goal = hw
    ups, jac = oriented_jacobian(world, goal,
                                 np.stack([goal[:2], [2.6, 2.6], [1.3, 3.9]]))  # goal, 2 inside obstacles
    assert np.all(np.isfinite(ups)) and np.all(np.isfinite(jac))
    np.testing.assert_allclose(ups, 0.0, atol=1e-12)
    np.testing.assert_array_equal(jac[1:], 0.0)
    # reverse mode through Υ at the goal (jitted: op-by-op dispatch of this gradient took 39 s, jit 29 s)
    g = jax.jit(jax.grad(lambda q: jnp.sum(oriented_point(world, jnp.asarray(goal), q) ** 2)))(
        jnp.asarray(goal[:2]))
    assert np.all(np.isfinite(g))


_flow_h = 0.005


@jax.jit
def _integral_curves(world, goal, q0):
    """Normalised Euler flow of Υ; returns, per start, the unit direction of motion when first within 1 cm."""

    def one(q):
        def body(_, carry):
            q, arrived, d_arr = carry
            u = oriented_point(world, goal, q)
            d = u / jnp.maximum(jnp.linalg.norm(u), 1e-300)
            r = jnp.linalg.norm(q - goal[:2])
            q_new = jnp.where(arrived, q, q + jnp.minimum(_flow_h, 0.05 * r) * d)
            now = ~arrived & (r < 0.01)
            return q_new, arrived | now, jnp.where(now, d, d_arr)

        return jax.lax.fori_loop(0, 1500, body, (q, jnp.asarray(False), jnp.zeros(2)))

    return jax.vmap(one)(q0)


@pytest.mark.slow
@pytest.mark.parametrize("theta_g", [0.0, np.pi / 2, -3 * np.pi / 4])
def test_integral_curves_arrive_with_the_goal_heading(hw, theta_g):
    world, goal = hw
    goal = np.array([1.9, 4.6, theta_g])  # in the open, near the top wall of `hardware`
    ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    starts = goal[:2] + 0.4 * np.stack([np.cos(ang), np.sin(ang)], -1)
    starts = starts[world.is_free_np(starts) & world.is_free_np(goal[:2] + 1.2 * (starts - goal[:2]))]
    assert len(starts) >= 12
    _, arrived, d = (np.asarray(a) for a in _integral_curves(world, jnp.asarray(goal), jnp.asarray(starts)))
    assert arrived.all(), f"{np.sum(~arrived)} of {len(arrived)} curves did not arrive"
    err = np.abs(np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - theta_g))))
    print(f"theta_G={theta_g:.3f}: heading error at 1 cm median {np.degrees(np.median(err)):.2f} deg, "
          f"max {np.degrees(err.max()):.2f} deg")
    assert np.median(err) < np.radians(5.0) and err.max() < np.radians(8.0)


def test_jacobian_matches_finite_differences(hw):
    world, goal = hw
    pts = free_samples(world, 60, seed=5)
    parts = oriented_field_parts(world, goal, pts)
    qt, sd, delta = (np.asarray(parts[k]) for k in ("q_tilde", "s_d", "delta"))
    # stay away from Γ's two jump sets (SPEC §6): the ray ahead of the goal and δ = 0 with 0 < s_d < 1
    ok = ((np.abs(qt[:, 1]) > 0.05) | (qt[:, 0] < 0)) & ((sd < 1e-12) | (np.abs(delta) > 0.05))
    pts = pts[ok][:32]  # 4 × 32 = 128 offset points: the grid API's 64-point bucket per core
    h = 1e-6
    offs = np.array([[h, 0], [-h, 0], [0, h], [0, -h]])
    f = np.asarray(oriented_field(world, goal, pts[:, None, :] + offs[None]))  # (n, 4, 2)
    # J[i, j] = ∂Υ_i/∂q_j
    jac_fd = np.stack([(f[:, 0] - f[:, 1]) / (2 * h), (f[:, 2] - f[:, 3]) / (2 * h)], axis=-1)
    _, jac = oriented_jacobian(world, goal, pts)
    jac = np.asarray(jac)
    scale = np.abs(jac).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(jac - jac_fd) <= 1e-5 * scale + 1e-9), np.max(np.abs(jac - jac_fd) / scale)


def test_directional_derivative_equals_jacobian_times_heading(hw):
    world, goal = hw
    pts = free_samples(world, 8, seed=9)
    _, jac = oriented_jacobian(world, goal, pts)
    th = np.linspace(-3, 3, 8)
    dirs = np.stack([np.cos(th), np.sin(th)], -1)
    f = jax.jit(jax.vmap(lambda q, d: oriented_directional(world, jnp.asarray(goal), q, d)[1]))
    np.testing.assert_allclose(f(jnp.asarray(pts), jnp.asarray(dirs)), np.einsum("bij,bj->bi", jac, dirs),
                               rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(goal_pose=[2.6, 2.6, 0.0]), r"goal_pose=\(2.6, 2.6, 0.0\) is not in free space"),
        (dict(goal_pose=[1.0, 1.0]), r"goal_pose must be a finite \(x, y, theta\)"),
        (dict(goal_pose=[1.0, np.nan, 0.0]), r"goal_pose must be a finite"),
        (dict(eta_s=1.5), r"eta_s must lie in \(0, 1\), got eta_s=1.5"),
        (dict(q=np.zeros((3, 3))), r"q must have shape \(\.\.\., 2\), got shape \(3, 3\)"),
        (dict(q=[[0.5, np.inf]]), r"q must be finite; q\[0\] = "),
    ],
)
def test_invalid_inputs_are_rejected_before_tracing(hw, kwargs, match):
    world, goal = hw
    args = dict(goal_pose=goal, q=[[0.5, 0.5]], eta_s=0.5) | kwargs
    with pytest.raises(ValueError, match=match):
        oriented_field(world, args["goal_pose"], args["q"], eta_s=args["eta_s"])


@pytest.mark.parametrize("name", ["office"])
def test_grid_api_equals_the_point_forms(scenarios, name):
    """oriented_field / oriented_jacobian / oriented_field_parts (tiled batch kernel on Morton-sorted points)
    against the point form oriented_point and its jax.jacfwd (oriented_jacobian_point), vmapped, at random
    free points."""
    import jax
    import jax.numpy as jnp
    from conftest import free_samples

    from htjax.oriented import oriented_field_parts, oriented_point

    sc = scenarios[name]
    reg = next(iter(sc.regions.values()))
    goal = np.array([*reg.center, reg.theta])
    # 128 points: the grid API's batch bucket of test_field_is_zero_..., whose J_Υ kernel this test then
    # reuses (htjax.api.run_batched pads each core's share to a power of two ≥ 64)
    q = free_samples(sc.world, 128, seed=9)
    g = jnp.asarray(goal)
    # one reference kernel: jacfwd of the point form, its value as the aux output (one compilation, not two)
    point = lambda p: (oriented_point(sc.world, g, p),) * 2  # noqa: E731
    ref_j, ref_u = (np.asarray(a) for a in jax.jit(jax.vmap(jax.jacfwd(point, has_aux=True)))(jnp.asarray(q)))
    ups, jac = (np.asarray(a) for a in oriented_jacobian(sc.world, goal, q))
    scale = np.linalg.norm(ref_u, axis=1, keepdims=True) + 1e-12
    np.testing.assert_array_less(np.abs(ups - ref_u) / scale, 1e-9)
    np.testing.assert_array_less(np.abs(jac - ref_j).max(axis=(1, 2))
                                 / (np.abs(ref_j).max(axis=(1, 2)) + 1e-12), 1e-8)
    np.testing.assert_allclose(np.asarray(oriented_field(sc.world, goal, q)), ups, rtol=0,
                               atol=1e-12 * scale.max())
    parts = oriented_field_parts(sc.world, goal, q)
    np.testing.assert_allclose(np.asarray(parts["upsilon"]), ups, rtol=0, atol=1e-12 * scale.max())
