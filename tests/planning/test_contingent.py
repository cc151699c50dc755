"""Automaton operations behind contingent tasks: intersection and "serve first" (SPEC §9)."""

from __future__ import annotations

import itertools

import pytest

from htjax.planning.buchi import translate
from htjax.planning.contingent import intersect, serve_first
from htjax.planning.ltl_eval import satisfies


def _lassos(props, max_len=4):
    letters = [frozenset()] + [frozenset({p}) for p in props]
    for n in range(1, max_len + 1):
        for word in itertools.product(letters, repeat=n):
            for loop in range(n):
                yield list(word[:loop]), list(word[loop:])


@pytest.mark.parametrize(
    "psi, phi",
    [
        ("F u", "F(a & F b)"),
        ("F(a & F u)", "G F a & G F b"),
        ("G F u", "F a & G !b"),
        ("u U a", "G(a -> F b)"),
    ],
)
def test_intersection_is_the_conjunction(psi, phi):
    both = intersect(translate(psi, disjoint=True), translate(phi, disjoint=True))
    for u, v in _lassos(["a", "b", "u"]):
        assert both.accepts(u, v) == (satisfies(psi, u, v) and satisfies(phi, u, v)), (u, v)


@pytest.mark.parametrize(
    "psi, phi", [("F u", "F(a & F b)"), ("F(a & F u)", "G F a & G F b"), ("F u", "G !u | F b")]
)
def test_serve_first_is_the_conjunction_for_co_safety_tasks(psi, phi):
    aut = serve_first(translate(psi, disjoint=True), translate(phi, disjoint=True))
    assert aut is not None and set(aut.classes) == {"both", "rest"}
    for u, v in _lassos(["a", "b", "u"]):
        assert aut.accepts(u, v) == (satisfies(psi, u, v) and satisfies(phi, u, v)), (u, v)


def test_serve_first_needs_a_co_safety_task():
    assert serve_first(translate("G F u", disjoint=True), translate("F a", disjoint=True)) is None


def test_conjunct_from_a_current_state():
    phi = translate("F(a & F b)", disjoint=True)
    (waiting,) = [t for t, g in phi.edges[phi.initial[0]] if t != phi.initial[0]]  # a seen, b pending
    rest = intersect(translate("F u", disjoint=True), phi, [waiting])
    for u, v in _lassos(["a", "b", "u"], max_len=3):
        assert rest.accepts(u, v) == (satisfies("F u", u, v) and satisfies("F b", u, v))
