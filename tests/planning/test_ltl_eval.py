"""The direct lasso evaluator (the test oracle) against hand-checked cases."""

from __future__ import annotations

import pytest

from htjax.planning.ltl_eval import evaluate, satisfies

A, B, E = {"a"}, {"b"}, set()


@pytest.mark.parametrize(
    "formula, prefix, cycle, expected",
    [
        ("a", [A], [E], True),
        ("a", [], [E], False),
        ("X a", [E], [A], True),
        ("F a", [E, E], [E], False),
        ("F a", [E, A], [E], True),
        ("G a", [A], [A], True),
        ("G a", [A, E], [A], False),
        ("G F a", [A], [E], False),
        ("G F a", [], [E, E, A], True),
        ("F G a", [E, E], [A], True),
        ("F G a", [], [A, E], False),
        ("a U b", [A, A], [B], True),
        ("a U b", [A, E], [B], False),
        ("a U b", [], [A], False),  # b never holds
        ("a W b", [], [A], True),
        ("a R b", [], [B], True),
        ("a R b", [B, B | A], [E], True),
        ("a R b", [B, E], [B], False),
        ("a M b", [], [B], False),  # a never holds
        ("a M b", [B], [A | B], True),
        ("G(a -> F b)", [A], [E, B], True),
        ("G(a -> F b)", [E], [A, E], False),
        ("a <-> X a", [A, A], [E], True),
        ("a xor b", [A | B], [E], False),
    ],
)
def test_known_words(formula, prefix, cycle, expected):
    assert satisfies(formula, prefix, cycle) is expected


def test_positions_of_the_lasso():
    # word: e a (b)^w; F a holds at positions 0, 1, not in the cycle
    assert evaluate("F a", [E, A], [B]) == [True, True, False]


def test_empty_cycle_is_rejected():
    with pytest.raises(ValueError, match="at least one letter"):
        satisfies("a", [A], [])
