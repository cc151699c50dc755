"""Parser, printer, negation normal form (SPEC §9; paper §2.2)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from htjax.planning.ltl_eval import evaluate
from htjax.planning.ltl_syntax import FALSE, TRUE, Ap, LTLSyntaxError, parse, raw, to_nnf

from .strategies import PROP_SETS, formulas, lassos

a, b, c = Ap("a"), Ap("b"), Ap("c")


@pytest.mark.parametrize(
    "text, tree",
    [
        ("a & b | c", raw("or", raw("and", a, b), c)),
        ("a | b & c", raw("or", a, raw("and", b, c))),
        ("a -> b -> c", raw("implies", a, raw("implies", b, c))),
        ("a -> b <-> c", raw("implies", a, raw("equiv", b, c))),
        ("a U b U c", raw("U", a, raw("U", b, c))),
        ("a U b & c", raw("and", raw("U", a, b), c)),
        ("!a U b", raw("U", raw("not", a), b)),
        ("F a U b", raw("U", raw("F", a), b)),
        ("X a & b", raw("and", raw("X", a), b)),
        ("GFa", raw("G", raw("F", a))),
        ("[]<> a && ~b || c", raw("or", raw("and", raw("G", raw("F", a)), raw("not", b)), c)),
        ("a xor b & c", raw("xor", a, raw("and", b, c))),
        ("a | b xor c", raw("or", a, raw("xor", b, c))),
        ("a V b", raw("R", a, b)),
        ("a W b M c", raw("W", a, raw("M", b, c))),
        ("(a -> b) => c", raw("implies", raw("implies", a, b), c)),
        ("true & 1 | false | 0", raw("or", raw("or", raw("or", raw("and", TRUE, TRUE), FALSE), FALSE))
         if False else raw("or", raw("or", raw("and", TRUE, TRUE), FALSE), FALSE)),
        ("p1Ud1", raw("U", Ap("p1"), Ap("d1"))),
    ],
)
def test_precedence_follows_spot(text, tree):
    assert parse(text) is tree


@pytest.mark.parametrize(
    "text, column, expected",
    [
        ("F(p1 & )", 8, "a formula after '&'"),
        ("a &", 4, "a formula after '&'"),
        ("(a | b", 7, "')' to close the '(' at column 1"),
        ("a b", 3, "an operator or end of input"),
        ("Ab", 1, "an operator (X F G U R V W M)"),
        ("G", 2, "a formula after 'G'"),
        ("a U", 4, "a formula after 'U'"),
        ("", 1, "a formula"),
        ("a & #", 5, "an operator, a proposition"),
        ("a )", 3, "an operator or end of input"),
        ("()", 2, "a formula after '('"),
    ],
)
def test_syntax_errors_name_the_position(text, column, expected):
    with pytest.raises(LTLSyntaxError) as info:
        parse(text)
    err = info.value
    assert err.position == column - 1
    assert f"column {column}" in str(err)
    assert expected in str(err)
    assert isinstance(err, ValueError)
    assert err.caret().splitlines()[1].index("^") == column + 1  # two spaces of indentation


def test_hash_consing_and_printing():
    f = parse("F((p1 | p2) & F d1) & G(u1 -> F d1)")
    assert parse(str(f)) is f
    assert parse("F((p1|p2)&Fd1)&G(u1->Fd1)") is f
    assert f.props() == {"p1", "p2", "d1", "u1"}


def test_nnf_shapes():
    assert str(to_nnf("!(a U b)")) == "!a R !b"
    assert str(to_nnf("!(a W b)")) == "!a M !b"
    assert str(to_nnf("!F a")) == "G !a"
    assert str(to_nnf("G(a -> F b)")) == "G(!a | F b)"
    assert to_nnf("F F a") is to_nnf("F a")
    assert to_nnf("a & !a") is FALSE
    assert to_nnf("X a & X b") is to_nnf("X(a & b)")
    assert to_nnf("G F a | G F b") is to_nnf("G F(a | b)")
    for g in to_nnf("!(a -> X(b <-> G c)) | (a xor c)").subformulas():
        assert g.op not in ("implies", "equiv", "xor")
        assert g.op != "not" or g.args[0].op == "ap"


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_print_parse_round_trip_and_nnf_preserves_meaning(data):
    props = data.draw(st.sampled_from(PROP_SETS))
    f = data.draw(formulas(props))
    assert parse(str(f)) is f
    g = to_nnf(f)
    n = to_nnf(f, negated=True)
    for _ in range(4):
        u, v = data.draw(lassos(props, at_most_one=False))
        assert evaluate(g, u, v) == evaluate(f, u, v)
        assert evaluate(n, u, v) == [not x for x in evaluate(f, u, v)]
