"""Shared hypothesis strategies for the planning tests: random LTL formulas and lasso words."""

from __future__ import annotations

from hypothesis import strategies as st

from htjax.planning.ltl_syntax import FALSE, TRUE, Ap, raw

UNARY = ["not", "X", "F", "G"]
BINARY = ["and", "or", "implies", "equiv", "xor", "U", "R", "W", "M"]
PROP_SETS = [["a", "b"], ["a", "b", "c"], ["a", "b", "c", "d"]]


@st.composite
def formulas(draw, props, depth=4):
    """A random raw formula (every operator of the syntax) of depth at most ``depth``."""
    if depth == 0 or draw(st.integers(0, 4)) == 0:
        leaf = draw(st.integers(0, 11))
        if leaf == 0:
            return TRUE
        if leaf == 1:
            return FALSE
        return Ap(draw(st.sampled_from(props)))
    if draw(st.booleans()):
        return raw(draw(st.sampled_from(UNARY)), draw(formulas(props, depth - 1)))
    op = draw(st.sampled_from(BINARY))
    return raw(op, draw(formulas(props, depth - 1)), draw(formulas(props, depth - 1)))


def letters(props, at_most_one: bool):
    """A letter: the set of true propositions (all subsets, or at most one proposition)."""
    if at_most_one:
        return st.one_of(st.just(frozenset()), st.sampled_from(props).map(lambda p: frozenset({p})))
    return st.sets(st.sampled_from(props)).map(frozenset)


def lassos(props, at_most_one: bool, max_prefix=3, max_cycle=3):
    """A lasso word ``(u, v)`` with ``|u| <= max_prefix`` and ``1 <= |v| <= max_cycle``."""
    letter = letters(props, at_most_one)
    return st.tuples(
        st.lists(letter, max_size=max_prefix), st.lists(letter, min_size=1, max_size=max_cycle)
    )
