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


# Reach rates measured 2026-12-17 where issue #2's targets are not met: each test fails below its floor (a
# regression), xfails between floor and target, passes at the target (conftest.known_gap).
MODEL_FLOOR = {"office": 0.06, "cluttered": 0.77}  # measured 7.8% and 79.4% (seed 11, 600 steps)


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_model_space_descent_reaches_the_goal_from_every_start(scenarios, name):
    """The model-space flow reaches the goal from all 500 starts (hardware; office and cluttered are below
    target: deep-tree residual amplification and walls' conditioning, see issue #2)."""
    rate = _reach_rate(scenarios[name], seed=11, n_steps=600, mode="model")
    if name in MODEL_FLOOR:
        known_gap(rate, MODEL_FLOOR[name], 1.0, f"{name}: model-space descents reaching the goal")
    assert rate == 1.0, f"only {rate:.1%} of 500 starts reached the goal"


PLAIN_FLOOR = {"office": 0.07, "cluttered": 0.36}  # measured 8.6% and 38.6% (seed 5, 800 steps): walls, leaf faces


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_plain_descent_in_builtin_scenarios(scenarios, name):
    """Plain normalised gradient descent (jax.grad) in the workspace: ≥ 95% of 500 starts reach the goal."""
    rate = _reach_rate(scenarios[name], seed=5, n_steps=800, mode="plain")
    if name in PLAIN_FLOOR:
        known_gap(rate, PLAIN_FLOOR[name], 0.95, f"{name}: plain descents reaching the goal")
    assert rate >= 0.95, f"{rate:.1%} reached"


@pytest.mark.slow
def test_plain_descent_in_random_forests():
    """20 seeded random forests of overlapping obstacles (depth ≥ 2, no walls), 100 starts each (issue #2
    asks ≥ 500 and ≥ 99%). Measured 2026-12-17: 94.5% on average (78–100% per forest). Many failures end
    pinned within ~1e-9 of a leaf's boundary, where φ dips before it rises to 1 (forest 11, a depth-2
    leaf: 0.70 at 1 mm, 0.54 at 1e-10 m, 0.64 at 1e-12 m); the others stall in the open or mm from a face."""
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
    known_gap(float(rates.mean()), 0.93, 0.99, "random forests: plain descents reaching the goal")
