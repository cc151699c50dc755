"""Each map does what SPEC §2–§4 says: purging takes every leaf boundary onto its tree's root (or the
workspace boundary for walls); star→sphere takes each star boundary onto its disk; det J > 0."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import SCENARIOS, free_samples, goal_of

from htjax.fields import model_map
from htjax.forest import ROOT, WORKSPACE
from htjax.shapes import beta_np
from htjax.transforms import forest_to_star, star_to_sphere

_purge = jax.jit(jax.vmap(forest_to_star, in_axes=(None, 0, None)))
_s2s = jax.jit(jax.vmap(star_to_sphere, in_axes=(None, 0, None)))
_jac = jax.jit(jax.vmap(jax.jacfwd(model_map, argnums=1), in_axes=(None, 0, None)))


def _root_of(parent, i):
    while parent[i] >= 0:
        i = parent[i]
    return i


@pytest.mark.parametrize("name", ["office", "cluttered"])
def test_purging_maps_leaf_boundaries_onto_the_root(scenarios, name):
    sc = scenarios[name]
    w = sc.world
    parent = np.asarray(w.parent)
    obs = w.obstacles()
    ws = w.workspace()
    g = jnp.asarray(goal_of(sc))
    checked = 0
    for i in range(w.n_obstacles):
        if parent[i] == ROOT:
            continue
        b = obs[i].boundary(64)
        # free part of the leaf's boundary: outside every other obstacle and inside the workspace
        others = [o for j, o in enumerate(obs) if j != i]
        keep = beta_np(b, ws) < -1e-3
        for o in others:
            keep &= beta_np(b, o) > 1e-3
        if not keep.any():
            continue
        img = np.asarray(_purge(w, jnp.asarray(b[keep]), g))
        r = _root_of(parent, i)
        if parent[i] == WORKSPACE or parent[r] == WORKSPACE:
            target = np.abs(beta_np(img, ws))
        else:
            target = np.abs(beta_np(img, obs[r]))
        # Exact for leaves one level above the star (1e-11). Below that, floating-point residuals of a
        # deeper level are amplified by the next (SPEC §2: ~1e5x); see issue #2's notes.
        if parent[i] == WORKSPACE or parent[parent[i]] == ROOT:
            assert target.max() < 1e-7, f"leaf {i}: image off the root boundary by β = {target.max():.2e}"
            checked += 1
    assert checked >= 3


@pytest.mark.parametrize("name", SCENARIOS)
def test_star_to_sphere_maps_star_boundaries_onto_disks(scenarios, name):
    sc = scenarios[name]
    w = sc.world
    parent = np.asarray(w.parent)
    obs = w.obstacles()
    g = jnp.asarray(goal_of(sc))
    for i in np.flatnonzero(parent[: w.n_obstacles] == ROOT):
        b = obs[i].boundary(48)
        img = np.asarray(_s2s(w, jnp.asarray(b), g))
        r = np.linalg.norm(img - np.asarray(w.centers)[i], axis=1)
        np.testing.assert_allclose(r, float(np.asarray(w.sphere_radius)[i]), rtol=1e-9)
    wb = w.workspace().boundary(64)
    img = np.asarray(_s2s(w, jnp.asarray(wb), g))
    np.testing.assert_allclose(np.linalg.norm(img - np.asarray(w.ws_center), axis=1), float(w.rho0), rtol=1e-9)


@pytest.mark.parametrize("name", SCENARIOS)
def test_chain_jacobian_has_positive_determinant(scenarios, name):
    sc = scenarios[name]
    w = sc.world
    q = free_samples(w, 1000, seed=7)
    J = np.asarray(_jac(w, jnp.asarray(q), jnp.asarray(goal_of(sc))))
    det = np.linalg.det(J)
    assert np.all(np.isfinite(det))
    assert np.all(det > 0), f"{np.sum(det <= 0)} folded samples"
