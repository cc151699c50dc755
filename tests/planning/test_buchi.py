"""LTL → Büchi translation against the independent evaluator; sizes against LTL2BA (issue 4)."""

from __future__ import annotations

import itertools
import json
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from htjax.planning.buchi import translate
from htjax.planning.ltl_eval import satisfies

from .strategies import PROP_SETS, formulas, lassos

#: (formula, LTL2BA's number of states), from the issue
REFERENCE = [
    ("F(p1 & F d1)", 3),
    ("G(u1 -> F d1)", 2),
    ("F(p1|p2) & F d1 & F d2 & F d3", 16),
    ("F((p1|p2) & F d1) & F((p1|p2) & F d2) & F((p1|p2) & F d3)", 40),
]


@pytest.mark.parametrize("formula, ltl2ba", REFERENCE)
@pytest.mark.parametrize("disjoint", [False, True])
def test_no_more_states_than_ltl2ba(formula, ltl2ba, disjoint):
    aut = translate(formula, disjoint=disjoint)
    assert aut.n_states <= ltl2ba


def _all_lassos(props, at_most_one, max_len):
    letters = [frozenset()] + [frozenset({p}) for p in props]
    if not at_most_one:
        letters = [frozenset(s) for k in range(len(props) + 1) for s in itertools.combinations(props, k)]
    for n in range(1, max_len + 1):
        for word in itertools.product(letters, repeat=n):
            for loop in range(n):
                yield list(word[:loop]), list(word[loop:])


@pytest.mark.parametrize("formula, _", REFERENCE + [("G F d1 & G F d2 & G(u1 -> F d1)", 0)])
def test_reference_formulas_on_every_short_lasso(formula, _):
    aut = translate(formula)
    dis = translate(formula, disjoint=True)
    props = sorted(aut.aps)
    for u, v in _all_lassos(props, at_most_one=True, max_len=4 if len(props) <= 4 else 3):
        want = satisfies(formula, u, v)
        assert aut.accepts(u, v) == want, (u, v)
        assert dis.accepts(u, v) == want, (u, v)


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_translation_agrees_with_evaluator_all_letters(data):
    props = data.draw(st.sampled_from(PROP_SETS))
    f = data.draw(formulas(props))
    aut = translate(f)
    for _ in range(8):
        u, v = data.draw(lassos(props, at_most_one=False))
        assert aut.accepts(u, v) == satisfies(f, u, v), (str(f), u, v)


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_disjoint_translation_agrees_with_evaluator_on_at_most_one_letters(data):
    props = data.draw(st.sampled_from(PROP_SETS))
    f = data.draw(formulas(props))
    aut = translate(f, disjoint=True)
    for _ in range(8):
        u, v = data.draw(lassos(props, at_most_one=True))
        assert aut.accepts(u, v) == satisfies(f, u, v), (str(f), u, v)


def test_json_shape_and_true_guard():
    aut = translate("F(p1 & F d1)")
    d = json.loads(aut.to_json())
    assert set(d) == {"aps", "states", "initial", "accepting", "edges"}
    assert d["aps"] == ["d1", "p1"]
    assert all(set(e) == {"src", "dst", "guard"} for e in d["edges"])
    sink = [e for e in d["edges"] if e["src"] == e["dst"] and e["src"] in d["accepting"]]
    assert sink and sink[0]["guard"] == [[]]
    for e in d["edges"]:
        for conj in e["guard"]:
            assert all(lit.lstrip("!") in d["aps"] for lit in conj)


def test_unsatisfiable_formula_gives_empty_automaton():
    assert translate("G a & F !a").is_empty()
    assert translate("F(a & b)", disjoint=True).is_empty()
    assert not translate("F(a & b)").is_empty()


def test_hoa_and_dot_output():
    aut = translate("G(u1 -> F d1)")
    hoa = aut.to_hoa()
    lines = hoa.splitlines()
    assert lines[0] == "HOA: v1"
    assert f"States: {aut.n_states}" in lines
    assert 'AP: 2 "d1" "u1"' in lines
    assert "Acceptance: 1 Inf(0)" in lines and lines[-1] == "--END--"
    assert sum(line.startswith("State:") for line in lines) == aut.n_states
    assert sum(line.startswith("[") for line in lines) == aut.n_edges
    dot = aut.to_dot()
    arrows = [line for line in dot.splitlines() if re.match(r"\s+\w+ -> \w+", line)]
    assert dot.startswith("digraph") and len(arrows) == aut.n_edges + len(aut.initial)


def test_alphabet_with_extra_and_missing_propositions():
    aut = translate("F a", aps=["a", "z"])
    assert aut.aps == ("a", "z")
    with pytest.raises(ValueError, match="lacks the propositions"):
        translate("F a & F b", aps=["a"])


@pytest.mark.parametrize("formula", ["G(b & X F a)", "G(b & F a) | X(a U !b)", "(a M b) W X(c R a)"])
def test_regressions_found_by_hypothesis(formula):
    aut = translate(formula)
    props = sorted(aut.aps)
    for u, v in _all_lassos(props, at_most_one=False, max_len=3):
        assert aut.accepts(u, v) == satisfies(formula, u, v), (u, v)


def test_simulation_reduction_shrinks_the_office_automaton():
    office = REFERENCE[3][0]
    for disjoint in (False, True):
        aut = translate(office, disjoint=disjoint)
        assert aut.n_states == 9  # one initial state, then the 8 subsets of deliveries still to do
        assert len(aut.accepting) == 1 and aut.is_universal_sink(next(iter(aut.accepting)))
