"""Differentiable tuning (issue 7): gradients vs finite differences, held-out improvement in office and
cluttered, gradient-fitted w = least squares, the CLI and the notebook.

Compilation dominates (the gradient kernel of the whole chain is ~1-2 min of CPU), so every rollout
here uses the same shapes: worlds rebuilt with ``TUNING_CAPACITY`` slots (office and cluttered then share
one kernel; asserted), B robots and a T-step horizon. The notebook uses the same B and T and runs in this
process, last, so it calls the kernels the tests compiled.
"""

import json
import re
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from conftest import run_notebook

from htjax import tuning
from htjax.tuning import (
    BOUNDS,
    DEFAULT_W,
    Params,
    check_params,
    evaluate,
    fit_weights_gd,
    make_cost_weights,
    make_problem,
    params_of,
    parse_param_names,
    scenario_world,
    to_unconstrained,
    tune,
)

B, T = 4, 60  # robots per kernel call and horizon (3 s): the notebook uses the same (shared kernel)
NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "tuning.ipynb"


@pytest.fixture(scope="module")
def worlds(scenarios):
    out = {}
    for name in ("office", "cluttered"):
        sc = scenarios[name]
        reg = next(iter(sc.regions.values()))
        out[name] = (scenario_world(sc), np.array([*reg.center, reg.theta]))
    return out


def _poses_near(world, goal, n, seed, radius):
    """n free poses within ``radius`` of the goal, headings uniform (so that T steps make progress)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        p = goal[:2] + rng.uniform(-radius, radius, 2)
        if np.hypot(*(p - goal[:2])) > 0.3 and world.is_free_np(p[None])[0]:
            out.append([*p, rng.uniform(-np.pi, np.pi)])
    return np.asarray(out)


def _pose_batch_near(world, goal, n, seed, radius):
    """As :func:`_poses_near`, but the first n free poses of one fixed batch of candidates: a small change of
    the geometry then drops or adds a pose instead of moving every later one (as rejection one at a time
    does)."""
    rng = np.random.default_rng(seed)
    cand = np.concatenate([goal[:2] + rng.uniform(-radius, radius, (40 * n, 2)),
                           rng.uniform(-np.pi, np.pi, (40 * n, 1))], 1)
    ok = (np.hypot(*(cand[:, :2] - goal[:2]).T) > 0.3) & world.is_free_np(cand[:, :2])
    assert ok.sum() >= n, f"only {ok.sum()} free poses of {40 * n} candidates"
    return cand[ok][:n]


def _pose_in_a_leaf_support(world, goal):
    """A free pose inside the purge support of the depth-1 leaf nearest the goal (0.3 D_i past the leaf's
    boundary along its centre ray), heading for the goal: the compact purge switch, and so ξ, acts only
    there."""
    from htjax.forest import ROOT, WORKSPACE
    from htjax.shapes import ray_length_np

    parent, depth, sup = np.asarray(world.parent), np.asarray(world.depth), np.asarray(world.support)
    obs = world.obstacles()
    best = None
    for i in range(world.n_obstacles):
        if parent[i] in (ROOT, WORKSPACE) or depth[i] != 1:
            continue
        ang = np.linspace(0, 2 * np.pi, 256, endpoint=False)
        n = np.stack([np.cos(ang), np.sin(ang)], -1)
        pts = np.asarray(obs[i].center) + (ray_length_np(n, obs[i]) + 0.3 * sup[i])[:, None] * n
        ok = world.is_free_np(pts)
        for p in pts[ok]:
            d = np.hypot(*(p - goal[:2]))
            if best is None or d < best[0]:
                best = (d, p)
    p = best[1]
    return np.array([*p, np.arctan2(*(goal[:2] - p)[::-1])])


# ------------------------------------------------------------------------------------------ gradients


@pytest.mark.slow
def test_gradients_agree_with_central_differences(worlds):
    """Every coordinate the optimiser sees: ln λ, ln ξ_d (the depth levels with leaves), logit η_s, ln k_v,
    ln k_ω with the default weights (edge-model term off), and w with the edge-model term on (its γ* is a
    measurement, under stop_gradient, so the term's gradient reaches w only). The differences use the
    forward-only kernel, compiled separately from the forward-mode gradient kernel."""
    world, goal = worlds["cluttered"]
    s1, s4 = (_poses_near(world, goal, B, seed=s, radius=1.2) for s in (1, 4))
    # no collision (a frozen robot's collision step would jump); the last pose starts in a leaf's purge
    # support
    poses = np.concatenate([s1[:3], _pose_in_a_leaf_support(world, goal)[None]])
    depths = set(np.asarray(world.depth)[np.asarray(world.active) & (np.asarray(world.parent) >= 0)].tolist())
    assert depths == {1, 2, 3, 4}  # cluttered: leaves at depths 1-4 use ξ_1..ξ_4
    z = to_unconstrained(params_of(world))
    checked = 0
    for model, names in ((0.0, ("lambda", "xi", "eta_s", "k_v", "k_w")), (1.0, ("w",))):
        problem = make_problem(world, goal, horizon=T, weights=make_cost_weights(model=model), batch=B)
        cost, out, grads = problem.costs(z, poses)
        assert np.all(np.isfinite(out["total"])) and not np.any(out["collided"])
        assert all(np.all(np.isfinite(np.asarray(v))) for v in grads.values())
        for name in names:
            g = np.atleast_1d(np.asarray(grads[name]))
            for i in range(g.size):
                if name == "xi" and i not in depths:
                    assert g[i] == 0.0  # no leaf at this depth level: ξ_i does not enter φ
                    continue
                h = 1e-3 if name == "xi" else 1e-5  # ξ: tiny, smooth gradients; a larger step beats round-off

                def at(delta, name=name, i=i, size=g.size, problem=problem):
                    e = np.arange(size) == i
                    zz = dict(z, **{name: jnp.asarray(np.atleast_1d(np.asarray(z[name])) + delta * e
                                                      ).reshape(np.shape(z[name]))})
                    return problem.costs(zz, poses, grad=False)[0]  # the forward-only kernel

                fd = (at(h) - at(-h)) / (2 * h)
                print(f"d cost / d {name}[{i}]: autodiff {g[i]:+.10e}  central FD {fd:+.10e}")
                np.testing.assert_allclose(g[i], fd, rtol=1e-4, atol=1e-10)
                checked += abs(g[i]) > 1e2 * 1e-10
    assert checked >= 7  # λ, ξ of the leaf's level, η_s, k_v, k_ω, w₁, w₂: well above the absolute tolerance


# ------------------------------------------------------------------------------------------ tuning


@pytest.mark.slow
# cluttered: the notebook runs this very tuning (test_notebook_executes)
@pytest.mark.parametrize("name", ["office"])
def test_tuning_lowers_the_heldout_cost_without_collisions(worlds, name):
    world, goal = worlds[name]
    traces, vtraces = tuning.KERNEL_TRACES[0], tuning.VALUE_TRACES[0]
    # 64 training and 64 held-out poses. With 8 and 8 the held-out mean was decided by one or two 3-s
    # rollouts, and it flipped (5.21 -> 5.75) when the purge's second derivatives became exact; with 16 and 32
    # it flipped again (7.26 -> 7.58) when the obstacles were grown by the robot's whole reach (2026-12-24),
    # and over the seed pairs (10, 20), (11, 21), (12, 22) it fell in one, rose in one and stayed in one.
    # With 64 and 64 (2026-12-24, those three pairs): held-out 8.20 -> 7.78, 7.62 -> 7.32, 8.02 -> 7.86,
    # no collisions
    train = _pose_batch_near(world, goal, 16 * B, seed=10, radius=1.5)  # sixteen kernel calls per step
    held = _pose_batch_near(world, goal, 16 * B, seed=20, radius=1.5)
    res = tune(world, goal, train, params="lambda,xi,kv,kw", steps=6, learning_rate=0.05, horizon=T, batch=B)
    problem = make_problem(world, goal, horizon=T, batch=B)
    before, after = evaluate(problem, res.params_before, held), evaluate(problem, res.params_after, held)
    print(f"{name}: train {res.history['cost'][0]:.4f} -> {res.history['cost'][res.best_step]:.4f}; held-out "
          f"{before['cost']:.4f} -> {after['cost']:.4f}; collisions {before['collided'].sum()} -> "
          f"{after['collided'].sum()}; params {tuning.params_dict(res.params_after)}")
    assert res.history["cost"][res.best_step] < res.history["cost"][0]
    assert after["cost"] < before["cost"]
    assert not np.any(after["collided"] & ~before["collided"])  # no collision introduced
    check_params(res.params_after)  # inside BOUNDS
    assert tuning.KERNEL_TRACES[0] - traces <= 1  # office and cluttered share one kernel (0 for the second)
    assert tuning.VALUE_TRACES[0] - vtraces <= 1  # and one forward-only kernel (held-out evaluations)


@pytest.mark.slow
def test_cli_tune_writes_json_and_figure(worlds, tmp_path):
    from htjax.cli import main

    js, png = tmp_path / "t.json", tmp_path / "t.png"
    traces, vtraces = tuning.KERNEL_TRACES[0], tuning.VALUE_TRACES[0]
    args = ["tune", "cluttered", "--params", "kw", "--steps", "1", "--n", str(B), "--heldout", str(B),
            "--horizon", str(T), "--json", str(js), "--out", str(png)]
    rc = main(args)
    assert rc == 0 and png.stat().st_size > 10_000
    out = json.loads(js.read_text())
    for key in ("params_before", "params_after", "cost_before_heldout", "cost_after_heldout",
                "collisions_after"):
        assert key in out
    assert out["params_before"]["lambda"] == out["params_after"]["lambda"]  # only k_ω was tuned
    # the CLI reuses the tests' kernels (same capacity, B, T): none compiled here after the tests above, one
    # of each when this test runs alone; a second run compiles nothing
    assert tuning.KERNEL_TRACES[0] - traces <= 1 and tuning.VALUE_TRACES[0] - vtraces <= 1
    traces, vtraces = tuning.KERNEL_TRACES[0], tuning.VALUE_TRACES[0]
    assert main(args) == 0
    assert (tuning.KERNEL_TRACES[0], tuning.VALUE_TRACES[0]) == (traces, vtraces)


def test_cli_tune_rejects_bad_parameter_names(capsys):
    from htjax.cli import main

    assert main(["tune", "cluttered", "--params", "lambda,speed"]) == 2
    assert "unknown parameter 'speed'" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------ validation


def test_parameter_names_and_bounds_are_validated(scenarios):
    assert parse_param_names("lambda, xi,kw") == ("lambda", "xi", "k_w")
    assert parse_param_names(["lam", "kv", "eta_s", "w"]) == ("lambda", "k_v", "eta_s", "w")
    with pytest.raises(ValueError, match=r"unknown parameter 'gain'"):
        parse_param_names("gain")
    p = params_of(scenarios["hardware"].world)
    check_params(p)
    lo, hi = BOUNDS["lambda"]
    bad = Params(lam=jnp.asarray(1e16), xi=p.xi, eta_s=p.eta_s, k_v=p.k_v, k_w=p.k_w, w=p.w)
    with pytest.raises(ValueError, match=rf"parameter lambda must lie in \[{lo:g}, {hi:g}\]"):
        check_params(bad)
    z = tuning.project({"lambda": jnp.asarray(100.0), "xi": jnp.full(3, -5.0)})
    assert np.isclose(float(jnp.exp(z["lambda"])), hi) and np.allclose(np.exp(z["xi"]), BOUNDS["xi"][0])
    with pytest.raises(ValueError, match=r"steps must be a positive int, got steps=0"):
        tune(scenarios["hardware"].world, [0.6, 4.6, 0.0], [[0.6, 0.6, 0.0]], steps=0)
    with pytest.raises(ValueError, match=r"initial_poses\[0\] = \(2.6, 2.6, 0.0\) is in collision"):
        tune(scenarios["hardware"].world, [0.6, 4.6, 0.0], [[2.6, 2.6, 0.0]])


# ------------------------------------------------------------------------------------------ fitting w


def _edges(seed, H=40, noise=0.05):
    rng = np.random.default_rng(seed)
    Q = rng.uniform(0, np.pi, (H, 2))
    d = rng.uniform(0.2, 1.5, H)
    gamma = d + Q @ np.array([0.17, 0.23]) + noise * rng.standard_normal(H)  # the paper's Fig. 9 weights
    return Q, d, gamma


@pytest.mark.parametrize("method", ["lbfgs", "sgd"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_fitted_w_equals_least_squares(method, seed):
    Q, d, gamma = _edges(seed)
    ref = np.linalg.lstsq(Q, gamma - d, rcond=None)[0]
    w = fit_weights_gd(Q, d, gamma, method=method)
    np.testing.assert_allclose(w, ref, rtol=0, atol=1e-6)
    assert np.abs(w - np.asarray(DEFAULT_W)).max() > 1e-3  # it moved from the start


def test_gradient_fitted_w_equals_the_planning_layers_fit():
    edge_cost = pytest.importorskip("htjax.planning.edge_cost",
                                    reason="htjax.planning.edge_cost not written yet")
    for seed in range(3):
        Q, d, gamma = _edges(seed)
        np.testing.assert_allclose(fit_weights_gd(Q, d, gamma), edge_cost.fit_weights_lstsq(Q, d, gamma),
                                   rtol=0, atol=1e-6)


def test_fit_weights_rejects_bad_edges():
    Q, d, gamma = _edges(0, H=5)
    with pytest.raises(ValueError, match=r"shapes \(H, 2\), \(H,\), \(H,\)"):
        fit_weights_gd(Q[:, :1], d, gamma)
    with pytest.raises(ValueError, match=r"Q must have rank 2"):
        fit_weights_gd(np.ones((5, 2)), d, gamma)
    with pytest.raises(ValueError, match=r"gamma must be finite"):
        fit_weights_gd(Q, d, np.where(np.arange(5) == 2, np.nan, gamma))


# ------------------------------------------------------------------------------------------ notebook


@pytest.mark.slow
def test_notebook_executes(worlds):
    """notebooks/tuning.ipynb runs top to bottom, in this process (conftest.run_notebook), after the tests
    above: it calls the kernels they compiled (asserted: no new trace)."""
    pytest.importorskip("nbformat")
    traces, vtraces = tuning.KERNEL_TRACES[0], tuning.VALUE_TRACES[0]
    text, images = run_notebook(NOTEBOOK)
    assert images >= 2
    if traces and vtraces:  # the tests above ran in this process: their kernels served the notebook
        assert (tuning.KERNEL_TRACES[0], tuning.VALUE_TRACES[0]) == (traces, vtraces)
    # the notebook tunes cluttered exactly as test_tuning_lowers_the_heldout_cost_without_collisions tunes
    # office (same poses, steps, rate): the same properties, read from what it prints
    train = re.search(r"training cost ([\d.]+) -> ([\d.]+)", text)
    held = re.search(r"held-out cost ([\d.]+) -> ([\d.]+); collisions (\d+) -> (\d+)", text)
    w = re.search(r"max \|difference\| = ([\d.e+-]+)", text)
    assert train and held and w, text
    assert float(train[2]) < float(train[1])
    assert float(held[2]) < float(held[1])
    assert int(held[4]) <= int(held[3])
    assert float(w[1]) < 1e-3, text  # gradient-descent w = least squares w
