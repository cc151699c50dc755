"""A single minimum, two ways (SPEC §5): the model-space flow reaches the goal from every start; plain
normalised gradient descent in the workspace from most starts."""

import jax.numpy as jnp
import numpy as np
import pytest
from conftest import SCENARIOS, free_samples, goal_of

from htjax.descent import descend
from htjax.generate import random_forest
from htjax.world import World


KNOWN_GAP = "issue #2 open: deep-tree residual amplification and walls' conditioning (see the issue notes)"


def _reach_rate(sc, seed: int, n_steps: int, mode: str, n: int = 500) -> float:
    """Fraction of n random free starts whose descent ends within 0.02 m of the scenario's first region."""
    g = goal_of(sc)
    starts = free_samples(sc.world, n, seed=seed)
    out = np.asarray(descend(sc.world, jnp.asarray(g), jnp.asarray(starts), n_steps=n_steps, h=0.02, mode=mode))
    return float(np.mean(np.linalg.norm(out - g, axis=1) < 0.02))


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.xfail(reason=KNOWN_GAP, strict=False)) if n != "hardware" else n for n in SCENARIOS],
)
def test_model_space_descent_reaches_the_goal_from_every_start(scenarios, name):
    rate = _reach_rate(scenarios[name], seed=11, n_steps=600, mode="model")
    assert rate == 1.0, f"only {rate:.1%} of 500 starts reached the goal"


PLAIN_GAP = {
    "office": "issue #2 open: 3-26% of plain descents reach the goal (thin switch layers at walls)",
    "cluttered": "issue #2 open: 44-84% of plain descents reach the goal (thin layers at leaf faces)",
}


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.xfail(reason=PLAIN_GAP[n], run=False)) if n in PLAIN_GAP else n for n in SCENARIOS],
)
def test_plain_descent_in_builtin_scenarios(scenarios, name):
    """Plain normalised gradient descent (jax.grad) in the workspace: ≥ 95% of 500 starts reach the goal."""
    rate = _reach_rate(scenarios[name], seed=5, n_steps=800, mode="plain")
    assert rate >= 0.95, f"{rate:.1%} reached"


@pytest.mark.slow
@pytest.mark.xfail(reason="issue #2 open: ~97% of starts reach the goal (saddles and leaf faces), not 99%", strict=False)
def test_plain_descent_in_random_forests():
    """20 seeded random forests of overlapping obstacles (depth ≥ 2, no walls)."""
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
    assert rates.mean() >= 0.99
