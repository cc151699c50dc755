"""Direct evaluation of LTL on ultimately periodic words ``u · v^ω`` (the test oracle).

Independent of the automaton construction: it works on the syntax tree exactly as parsed (implications,
equivalences, ``xor``, ``W``, ``M`` included, no normal form, no simplification) by the fixpoint
characterisation of the temporal operators on the finitely many positions of a lasso (Baier & Katoen 2008,
§5.1; paper §2.2): with positions ``0 .. n-1`` (``n = |u| + |v|``) and successor ``succ(n-1) = |u|``,

* ``a U b`` is the least and ``a R b`` the greatest solution of ``y_i = b_i ∨ (a_i ∧ y_succ(i))`` resp.
  ``y_i = b_i ∧ (a_i ∨ y_succ(i))``; ``F``/``M`` are least, ``G``/``W`` greatest fixpoints likewise.

Each fixpoint is reached in at most ``n`` rounds of a Kleene iteration, so one formula costs
``O(|φ| · n²)`` at worst.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from htjax.planning.ltl_syntax import Formula, as_formula

Letter = Iterable[str]


def _fixpoint(n: int, succ: list[int], step, least: bool) -> list[bool]:
    vals = [not least] * n
    while True:
        new = [step(i, vals[succ[i]]) for i in range(n)]
        if new == vals:
            return vals
        vals = new


def evaluate(formula: str | Formula, prefix: Sequence[Letter], cycle: Sequence[Letter]) -> list[bool]:
    """Truth value of ``formula`` at every position of the lasso word ``prefix · cycle^ω``.

    Args:
        formula: the formula (text is parsed).
        prefix: the letters of ``u``, each an iterable of the propositions true there (may be empty).
        cycle: the letters of ``v`` (at least one).

    Returns:
        A list of ``len(prefix) + len(cycle)`` booleans: entry ``i`` tells whether the suffix of the word
        from position ``i`` satisfies the formula.

    Raises:
        ValueError: if ``cycle`` is empty (the word would be finite).
    """
    f = as_formula(formula)
    word = [frozenset(letter) for letter in prefix] + [frozenset(letter) for letter in cycle]
    if len(cycle) == 0:
        raise ValueError("the cycle v of a lasso word u·v^ω must have at least one letter")
    n = len(word)
    loop = len(prefix)
    succ = list(range(1, n)) + [loop]
    memo: dict[Formula, list[bool]] = {}

    def ev(g: Formula) -> list[bool]:
        hit = memo.get(g)
        if hit is not None:
            return hit
        op = g.op
        if op == "true":
            out = [True] * n
        elif op == "false":
            out = [False] * n
        elif op == "ap":
            out = [g.name in w for w in word]
        elif op == "not":
            out = [not x for x in ev(g.args[0])]
        elif op == "and":
            parts = [ev(a) for a in g.args]
            out = [all(p[i] for p in parts) for i in range(n)]
        elif op == "or":
            parts = [ev(a) for a in g.args]
            out = [any(p[i] for p in parts) for i in range(n)]
        elif op == "implies":
            a, b = ev(g.args[0]), ev(g.args[1])
            out = [(not x) or y for x, y in zip(a, b, strict=True)]
        elif op == "equiv":
            a, b = ev(g.args[0]), ev(g.args[1])
            out = [x == y for x, y in zip(a, b, strict=True)]
        elif op == "xor":
            a, b = ev(g.args[0]), ev(g.args[1])
            out = [x != y for x, y in zip(a, b, strict=True)]
        elif op == "X":
            a = ev(g.args[0])
            out = [a[succ[i]] for i in range(n)]
        elif op == "F":
            a = ev(g.args[0])
            out = _fixpoint(n, succ, lambda i, nxt: a[i] or nxt, least=True)
        elif op == "G":
            a = ev(g.args[0])
            out = _fixpoint(n, succ, lambda i, nxt: a[i] and nxt, least=False)
        elif op in ("U", "W"):
            a, b = ev(g.args[0]), ev(g.args[1])
            out = _fixpoint(n, succ, lambda i, nxt: b[i] or (a[i] and nxt), least=(op == "U"))
        elif op in ("R", "M"):
            a, b = ev(g.args[0]), ev(g.args[1])
            out = _fixpoint(n, succ, lambda i, nxt: b[i] and (a[i] or nxt), least=(op == "M"))
        else:  # pragma: no cover - every operator of ltl_syntax is handled above
            raise ValueError(f"cannot evaluate operator {op!r}")
        memo[g] = out
        return out

    return ev(f)


def satisfies(formula: str | Formula, prefix: Sequence[Letter], cycle: Sequence[Letter]) -> bool:
    """Whether the lasso word ``prefix · cycle^ω`` satisfies ``formula`` (at position 0).

    Args:
        formula: the formula (text is parsed).
        prefix: the letters of ``u`` (each an iterable of true propositions).
        cycle: the letters of ``v`` (non-empty).

    Returns:
        ``w ⊨ φ``.
    """
    return evaluate(formula, prefix, cycle)[0]
