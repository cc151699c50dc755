"""A single minimum, two ways (SPEC §5): the model-space flow reaches the goal from every start; plain
normalised gradient descent in the workspace from most starts."""

import jax.numpy as jnp
import numpy as np
import pytest
from conftest import SCENARIOS, free_samples, goal_of, known_gap

from htjax.descent import descend
from htjax.generate import random_forest
from htjax.world import World


def _reach_rate(sc, seed: int, n_steps: int, mode: str, n: int = 500) -> float:
    """Fraction of n random free starts whose descent ends within 0.02 m of the scenario's first region."""
    g = goal_of(sc)
    starts = free_samples(sc.world, n, seed=seed)
    out = np.asarray(descend(sc.world, jnp.asarray(g), jnp.asarray(starts), n_steps=n_steps, h=0.02, mode=mode))
    return float(np.mean(np.linalg.norm(out - g, axis=1) < 0.02))


# Reach rates measured where issue #2's targets are not met: each test fails below its floor (a regression),
# xfails between floor and target, passes at the target (conftest.known_gap). The paper's purge switch (until
# 2026-12-17) gave: model 7.8% / 79.4%, plain 8.6% / 38.6%, random forests 94.5%.
# Model-space descents, seed 11, 2,000 steps: office 68.8% (2026-12-18, no φ-decrease test in the model step;
# 18.2% in 600 steps with it). Its flow lines hug the wall faces and the outer boundary round the wall tips
# (4–12 m long), and the failures are slow, not stuck: 85% at K = 50, 99.8% at K = 100 (htjax.world.default_K).
MODEL_FLOOR = {"office": 0.65}


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_model_space_descent_reaches_the_goal_from_every_start(scenarios, name):
    """The model-space flow reaches the goal from all 500 starts (cluttered, hardware; office is below target:
    walls' conditioning, see issue #2)."""
    rate = _reach_rate(scenarios[name], seed=11, n_steps=2000, mode="model")
    if name in MODEL_FLOOR:
        known_gap(rate, MODEL_FLOOR[name], 1.0, f"{name}: model-space descents reaching the goal")
    assert rate == 1.0, f"only {rate:.1%} of 500 starts reached the goal"


# Plain descents, seed 5, 3,000 steps of 2 cm (2026-12-18): office 5.4% (stuck on wall faces and the boundary),
# cluttered 92.2% (69.0% in 800 steps, 93.6% in 8,000: most of its failures were slow, along the boundary).
PLAIN_FLOOR = {"office": 0.045, "cluttered": 0.89}


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_plain_descent_in_builtin_scenarios(scenarios, name):
    """Plain normalised gradient descent (jax.grad) in the workspace: ≥ 95% of 500 starts reach the goal."""
    rate = _reach_rate(scenarios[name], seed=5, n_steps=3000, mode="plain")
    if name in PLAIN_FLOOR:
        known_gap(rate, PLAIN_FLOOR[name], 0.95, f"{name}: plain descents reaching the goal")
    assert rate >= 0.95, f"{rate:.1%} reached"


@pytest.mark.slow
def test_plain_descent_in_random_forests():
    """20 seeded random forests of overlapping obstacles (depth ≥ 2, no walls), 100 starts each (issue #2
    asks ≥ 500 and ≥ 99%). Measured 2026-12-18: 91.3% on average (50–100% per forest; 94.5% with the paper's
    purge switch, 94.4% with the compact support but σ = A). The failures are not minima: in forest 14 they
    alternate between two points 2 cm apart across a valley under 1 mm wide (det J ≈ 400–740 there, the
    valley floor keeps descending), which a fixed 2 cm normalised step cannot follow; a step that halves
    until φ decreases ends in the same valleys (88% after 800 steps, 92% after 3,000). Over all 20 forests the
    failures are stuck, not slow: 91.9% after 3,000 fixed steps; a step halved whenever the direction reverses
    (and grown by 1.2 while it does not) reaches 90.0% after 800."""
    rates = []
    for seed in range(20):
        ws, obs = random_forest(100 + seed, 8, 2, (4.0, 4.0), gap=0.3)
        w = World.build(ws, obs)
        g = free_samples(w, 1, seed=seed)[0]
        starts = free_samples(w, 100, seed=seed + 1)
        out = np.asarray(descend(w, jnp.asarray(g), jnp.asarray(starts), n_steps=800, h=0.02, mode="plain"))
        rates.append(np.mean(np.linalg.norm(out - g, axis=1) < 0.02))
    rates = np.asarray(rates)
    print("plain-descent success per forest:", np.round(rates, 3).tolist())
    known_gap(float(rates.mean()), 0.89, 0.99, "random forests: plain descents reaching the goal")
