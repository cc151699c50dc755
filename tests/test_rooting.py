"""htjax.rooting.probe_roots: each tree's root chosen by probe descents."""

import jax.numpy as jnp
import numpy as np
import pytest

import htjax
from htjax.descent import descend, free_starts
from htjax.forest import ROOT
from htjax.rooting import probe_roots

WS = htjax.Squircle((2.5, 2.5), (5.0, 5.0), 0.0, 0.99)
OBS = [htjax.Squircle((2.0, 2.0), (1.2, 0.4), 0.0, 0.9), htjax.Squircle((2.5, 2.4), (0.3, 0.8), 0.0, 0.9),
       htjax.Squircle((4.0, 1.0), (0.4, 0.4), 0.0, 0.9), htjax.Squircle((4.8, 4.0), (0.8, 0.3), 0.0, 0.9),
       htjax.Squircle((1.0, 3.6), (0.6, 0.6), 0.5, 0.9), htjax.Squircle((1.5, 3.6), (0.7, 0.2), 0.3, 0.9)]


def test_probe_roots_picks_the_candidate_whose_descents_reach_most():
    """The probe's rates are the reach shares of plain descents with each candidate as root (recomputed here
    for one candidate from the same goals and starts), the chosen root of each tree has the highest rate of
    its members, and World.build takes the result."""
    kw = dict(n_goals=2, n_starts=12, n_steps=150, h=0.04, seed=3)
    probe = probe_roots(WS, OBS, capacity=8, **kw)
    assert sorted(probe.rates) == [0, 1, 4, 5]  # the star 2 and the wall 3 are not probed
    assert probe.default == [0, 4]
    for members, root, default in zip(([0, 1], [4, 5]), probe.roots, probe.default, strict=True):
        best = max(probe.rates[c] for c in members)
        assert root in members and probe.rates[root] == best
        if probe.rates[default] == best:  # ties go to the default root (here tree [0, 1]: 75% each)
            assert root == default
    w = htjax.World.build(WS, OBS, capacity=8, roots=[1])
    goals, starts = free_starts(w, 2, 3), jnp.asarray(free_starts(w, 12, 4))
    ends = [np.asarray(descend(w, jnp.asarray(g), starts, 150, 0.04)) for g in goals]
    share = np.mean([np.linalg.norm(e - g, axis=1) < 0.02 for e, g in zip(ends, goals, strict=True)])
    assert probe.rates[1] == pytest.approx(share, abs=1e-12)
    built = htjax.World.build(WS, OBS, capacity=8, roots=probe.roots)
    assert all(int(np.asarray(built.parent)[r]) == ROOT for r in probe.roots)
    given = probe_roots(WS, OBS, capacity=8, goals=goals, **kw)  # the same goals, given: the same rates
    assert given.rates == probe.rates


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_goals=0), "n_goals must be a positive integer, got n_goals=0"),
    (dict(h=-0.1), "h must be a positive step"),
    (dict(roots=[1]), "do not pass roots="),
    (dict(goals=[[2.0, 2.0]]), r"goals\[0\]=\[2.0, 2.0\] is not in free space"),
    (dict(goals=[1.0, 2.0]), "goals must be finite points of shape"),
])
def test_probe_roots_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        probe_roots(WS, OBS, **kwargs)
