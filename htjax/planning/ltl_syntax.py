"""LTL formulas: abstract syntax, a parser with Spot's precedence, negation normal form, simplification.

The task of the robot is an LTL formula over the regions of interest (paper §2.2, §3; SPEC §9):
``φ ::= true | false | p | ¬φ | φ ∧ φ | φ ∨ φ | φ → φ | φ ↔ φ | φ xor φ | X φ | F φ | G φ | φ U φ | φ R φ
| φ W φ | φ M φ``.

Formulas are immutable, hash-consed :class:`Formula` nodes: building the same formula twice gives the same
object, so equality is identity and formulas are cheap dictionary keys (the translator in
:mod:`htjax.planning.buchi` memoises on them).

Concrete syntax (as in Spot): ``true``/``1``, ``false``/``0``, propositions ``[a-z][a-z0-9_]*``, ``!`` or
``~``, ``&``/``&&``, ``|``/``||``, ``^``/``xor``, ``->``/``=>``, ``<->``/``<=>``, ``X``, ``F``/``<>``,
``G``/``[]``, ``U``, ``R``/``V``, ``W``, ``M`` and parentheses. Precedence, loosest first (Spot's
``ltlparse.yy``): ``->`` and ``<->`` (right-associative), ``|``, ``xor``, ``&``, then ``U R W M``
(right-associative), then the prefix operators ``! X F G``. Operator letters are upper case and may be glued
to their operand: ``GFp1`` is ``G(F(p1))``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

# --------------------------------------------------------------------------------------------------------
# Abstract syntax
# --------------------------------------------------------------------------------------------------------

#: Operators by arity. ``and``/``or`` are n-ary (n ≥ 2) after construction through :func:`And`/:func:`Or`.
NULLARY = ("true", "false", "ap")
UNARY = ("not", "X", "F", "G")
BINARY = ("U", "R", "W", "M", "implies", "equiv", "xor")
NARY = ("and", "or")
TEMPORAL_BINARY = ("U", "R", "W", "M")

_TABLE: dict[tuple, Formula] = {}


class Formula:
    """One hash-consed LTL formula node.

    Attributes:
        op: the operator, one of :data:`NULLARY`, :data:`UNARY`, :data:`BINARY`, :data:`NARY`.
        args: the operand formulas (empty for ``true``, ``false`` and propositions).
        name: the proposition's name for ``op == "ap"``, else ``None``.

    Build formulas with the module functions (:func:`Ap`, :func:`Not`, :func:`And`, :func:`U`, ...) or
    :func:`parse`; never with the constructor.
    """

    __slots__ = ("op", "args", "name", "_text", "_size", "__weakref__")

    def __init__(self, op: str, args: tuple, name: str | None):
        self.op = op
        self.args = args
        self.name = name
        self._text: str | None = None
        self._size: int | None = None

    @staticmethod
    def make(op: str, args: tuple = (), name: str | None = None) -> Formula:
        """The unique node with this operator, operands and name (hash-consing)."""
        key = (op, args, name)
        node = _TABLE.get(key)
        if node is None:
            node = Formula(op, args, name)
            _TABLE[key] = node
        return node

    # Identity equality and hashing come from object: hash-consing makes them structural.

    def __repr__(self) -> str:
        return f"Formula({str(self)!r})"

    def __str__(self) -> str:
        if self._text is None:
            self._text = _to_text(self)
        return self._text

    @property
    def size(self) -> int:
        """Number of nodes of the syntax tree."""
        if self._size is None:
            self._size = 1 + sum(a.size for a in self.args)
        return self._size

    @property
    def is_literal(self) -> bool:
        """True for a proposition or a negated proposition."""
        return self.op == "ap" or (self.op == "not" and self.args[0].op == "ap")

    def props(self) -> set[str]:
        """The atomic propositions occurring in the formula."""
        out: set[str] = set()
        stack = [self]
        while stack:
            f = stack.pop()
            if f.op == "ap":
                out.add(f.name)
            stack.extend(f.args)
        return out

    def subformulas(self) -> list[Formula]:
        """All distinct subformulas, children before parents."""
        seen: dict[Formula, None] = {}

        def visit(f: Formula) -> None:
            if f in seen:
                return
            for a in f.args:
                visit(a)
            seen[f] = None

        visit(self)
        return list(seen)


def _sort_key(f: Formula) -> tuple:
    return (f.size, str(f))


TRUE = Formula.make("true")
FALSE = Formula.make("false")

_AP_RE = re.compile(r"[a-z][a-z0-9_]*\Z")
_KEYWORDS = {"true", "false", "xor"}


def Ap(name: str) -> Formula:
    """The atomic proposition ``name`` (``[a-z][a-z0-9_]*``, not a keyword)."""
    if not isinstance(name, str) or not _AP_RE.match(name) or name in _KEYWORDS:
        raise ValueError(f"invalid atomic proposition {name!r}: expected [a-z][a-z0-9_]*, not true/false/xor")
    return Formula.make("ap", (), name)


def raw(op: str, *args: Formula) -> Formula:
    """A node exactly as written: no flattening, no simplification (the parser's output)."""
    if op in NULLARY or op not in UNARY + BINARY + NARY:
        raise ValueError(f"unknown LTL operator {op!r}")
    want = 1 if op in UNARY else 2
    if (op in NARY and len(args) < 2) or (op not in NARY and len(args) != want):
        raise ValueError(f"operator {op!r} takes {want} operand(s), got {len(args)}")
    return Formula.make(op, tuple(args))


# --------------------------------------------------------------------------------------------------------
# Printing (Spot syntax, always re-parseable to the same tree)
# --------------------------------------------------------------------------------------------------------

_BIN_SYMBOL = {"U": "U", "R": "R", "W": "W", "M": "M", "implies": "->", "equiv": "<->", "xor": "xor"}
_NARY_SYMBOL = {"and": "&", "or": "|"}
_UNARY_SYMBOL = {"not": "!", "X": "X", "F": "F", "G": "G"}


def _to_text(f: Formula) -> str:
    if f.op == "true":
        return "true"
    if f.op == "false":
        return "false"
    if f.op == "ap":
        return f.name

    def operand(a: Formula) -> str:
        text = str(a)
        return text if a.op in NULLARY or a.op in UNARY else f"({text})"

    if f.op in UNARY:
        sym = _UNARY_SYMBOL[f.op]
        inner = operand(f.args[0])
        sep = "" if f.op == "not" or inner.startswith("(") else " "
        return f"{sym}{sep}{inner}"
    if f.op in NARY:
        return f" {_NARY_SYMBOL[f.op]} ".join(operand(a) for a in f.args)
    return f"{operand(f.args[0])} {_BIN_SYMBOL[f.op]} {operand(f.args[1])}"


# --------------------------------------------------------------------------------------------------------
# Parser
# --------------------------------------------------------------------------------------------------------


class LTLSyntaxError(ValueError):
    """A malformed formula; names the position (0-based ``position``, 1-based column in the message).

    Attributes:
        text: the formula as given.
        position: 0-based offset of the offending token.
        expected: what the parser expected there.
    """

    def __init__(self, text: str, position: int, expected: str, found: str):
        self.text = text
        self.position = position
        self.expected = expected
        self.found = found
        super().__init__(
            f"malformed LTL formula at column {position + 1}: expected {expected}, found {found} in {text!r}"
        )

    def caret(self) -> str:
        """Two lines: the formula and a caret under the offending position."""
        return f"  {self.text}\n  {' ' * self.position}^"


_TOKEN_SPEC = [
    ("ws", r"\s+"),
    ("lpar", r"\("),
    ("rpar", r"\)"),
    ("equiv", r"<->|<=>"),
    ("implies", r"->|=>"),
    ("F", r"<>"),
    ("G", r"\[\]"),
    ("and", r"&&|&|/\\"),
    ("or", r"\|\||\||\\/"),
    ("xor", r"\^"),
    ("not", r"!|~"),
    ("const", r"[01](?![0-9a-z_])"),
    ("ident", r"[a-z][a-z0-9_]*"),
    ("upper", r"[A-Z]"),
]
_TOKEN_RE = re.compile("|".join(f"(?P<{k}>{v})" for k, v in _TOKEN_SPEC))
_UPPER_OPS = {"X": "X", "F": "F", "G": "G", "U": "U", "R": "R", "V": "R", "W": "W", "M": "M"}


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    tokens: list[tuple[str, str, int]] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN_RE.match(text, pos)
        if m is None:
            raise LTLSyntaxError(text, pos, "an operator, a proposition or a parenthesis", f"{text[pos]!r}")
        kind, value = m.lastgroup, m.group()
        if kind == "upper":
            if value not in _UPPER_OPS:
                raise LTLSyntaxError(
                    text, pos, "an operator (X F G U R V W M) or a lower-case proposition", f"{value!r}"
                )
            kind = _UPPER_OPS[value]
        elif kind == "ident":
            kind = {"true": "true", "false": "false", "xor": "xor"}.get(value, "ap")
        elif kind == "const":
            kind = "true" if value == "1" else "false"
        if kind != "ws":
            tokens.append((kind, value, pos))
        pos = m.end()
    tokens.append(("end", "", len(text)))
    return tokens


class _Parser:
    """Recursive descent over the precedence levels listed in the module docstring."""

    def __init__(self, text: str):
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0

    def peek(self) -> tuple[str, str, int]:
        return self.tokens[self.i]

    def take(self) -> tuple[str, str, int]:
        tok = self.tokens[self.i]
        self.i += 1
        return tok

    def fail(self, expected: str) -> LTLSyntaxError:
        kind, value, pos = self.peek()
        found = "end of input" if kind == "end" else repr(value)
        return LTLSyntaxError(self.text, pos, expected, found)

    def parse(self) -> Formula:
        if self.peek()[0] == "end":
            raise self.fail("a formula")
        f = self.implication()
        if self.peek()[0] != "end":
            raise self.fail("an operator or end of input")
        return f

    def implication(self) -> Formula:
        left = self.disjunction()
        kind = self.peek()[0]
        if kind in ("implies", "equiv"):
            _, value, _ = self.take()
            right = self.implication()  # right-associative
            return raw(kind, left, right)
        return left

    def _left_assoc(self, op: str, sub) -> Formula:
        left = sub()
        while self.peek()[0] == op:
            self.take()
            left = raw(op, left, sub())
        return left

    def disjunction(self) -> Formula:
        return self._left_assoc("or", self.exclusive)

    def exclusive(self) -> Formula:
        return self._left_assoc("xor", self.conjunction)

    def conjunction(self) -> Formula:
        return self._left_assoc("and", self.temporal)

    def temporal(self) -> Formula:
        left = self.unary()
        kind = self.peek()[0]
        if kind in TEMPORAL_BINARY:
            self.take()
            return raw(kind, left, self.temporal())  # right-associative
        return left

    def unary(self) -> Formula:
        kind, value, _ = self.peek()
        if kind in ("not", "X", "F", "G"):
            self.take()
            return raw(kind, self.unary_operand(value))
        return self.primary()

    def unary_operand(self, op_text: str) -> Formula:
        if self.peek()[0] in ("end", "rpar") or self.peek()[0] in BINARY + NARY:
            raise self.fail(f"a formula after {op_text!r}")
        return self.unary()

    def primary(self) -> Formula:
        kind, value, pos = self.peek()
        if kind == "true":
            self.take()
            return TRUE
        if kind == "false":
            self.take()
            return FALSE
        if kind == "ap":
            self.take()
            return Ap(value)
        if kind == "lpar":
            self.take()
            if self.peek()[0] in ("rpar", "end"):
                raise self.fail("a formula after '('")
            f = self.implication()
            if self.peek()[0] != "rpar":
                raise self.fail(f"')' to close the '(' at column {pos + 1}")
            self.take()
            return f
        prev = self.tokens[self.i - 1][1] if self.i > 0 else None
        after = f" after {prev!r}" if prev else ""
        raise self.fail(f"a formula{after}")


def parse(text: str) -> Formula:
    """Parse an LTL formula written in Spot's syntax into its syntax tree, exactly as written.

    No simplification is done (see :func:`simplify` / :func:`to_nnf`): ``a -> b`` stays an implication, so
    that :mod:`htjax.planning.ltl_eval` checks the formula the user wrote.

    Args:
        text: the formula, e.g. ``"F(p1 & F d1) & G(u1 -> F d1)"``.

    Returns:
        The formula.

    Raises:
        LTLSyntaxError: (a ``ValueError``) naming the column and what was expected there.
    """
    if not isinstance(text, str):
        raise ValueError(f"an LTL formula must be a string, got {type(text).__name__}")
    return _Parser(text).parse()


def as_formula(f: str | Formula) -> Formula:
    """``f`` itself if it is a :class:`Formula`, else ``parse(f)``."""
    return f if isinstance(f, Formula) else parse(f)


# --------------------------------------------------------------------------------------------------------
# Simplifying constructors (negation normal form only: negations on propositions)
# --------------------------------------------------------------------------------------------------------


def Not(f: Formula) -> Formula:
    """¬f for a literal or constant (the NNF negation of an arbitrary formula is :func:`negate`)."""
    if f is TRUE:
        return FALSE
    if f is FALSE:
        return TRUE
    if f.op == "not":
        return f.args[0]
    if f.op == "ap":
        return Formula.make("not", (f,))
    return negate(f)


def _complement(f: Formula, g: Formula) -> bool:
    return (f.op == "not" and f.args[0] is g) or (g.op == "not" and g.args[0] is f)


def _nary(op: str, args: Iterable[Formula]) -> Formula:
    unit, zero = (TRUE, FALSE) if op == "and" else (FALSE, TRUE)
    flat: dict[Formula, None] = {}
    for a in args:
        for b in a.args if a.op == op else (a,):
            if b is zero:
                return zero
            if b is not unit:
                flat[b] = None
    items = list(flat)
    present = set(items)
    if any(a.op == "not" and a.args[0] in present for a in items):
        return zero
    items, merged = _absorb(op, items)
    if merged:
        return _nary(op, items)
    if not items:
        return unit
    if len(items) == 1:
        return items[0]
    items.sort(key=_sort_key)
    return Formula.make(op, tuple(items))


def _absorb(op: str, items: list[Formula]) -> tuple[list[Formula], bool]:
    """LTL2BA-style rewriting of a conjunction / disjunction (Gastin & Oddoux 2001, §5).

    Conjunction: ``a & (b U a) = a``, ``a & F a = a``, ``a & (b R a) = b R a``, ``a & G a = G a``,
    ``X a & X b = X(a & b)``, ``F G a & F G b = F G(a & b)``. Disjunction: the duals, with
    ``G F a | G F b = G F(a | b)``. Returns the new operands and whether operands were merged (then the
    caller simplifies again).
    """
    present = set(items)
    weak, strong = (("U", "F"), ("R", "G")) if op == "and" else (("R", "G"), ("U", "F"))
    drop: set[Formula] = set()
    for a in items:
        if a.op in weak and a.args[-1] in present:
            drop.add(a)  # implied by (and) / implying (or) its last operand
        elif a.op in strong and a.args[-1] in present:
            drop.add(a.args[-1])
    out = [a for a in items if a not in drop]
    inner_op = "G" if op == "and" else "F"
    outer_op = "F" if op == "and" else "G"
    nexts = [a for a in out if a.op == "X"]
    recur = [a for a in out if a.op == outer_op and a.args[0].op == inner_op]
    merged = False
    if len(nexts) >= 2:
        out = [a for a in out if a.op != "X"] + [X(_nary(op, [a.args[0] for a in nexts]))]
        merged = True
    if len(recur) >= 2:
        wrap = (lambda x: F(G(x))) if op == "and" else (lambda x: G(F(x)))
        out = [a for a in out if a not in recur] + [wrap(_nary(op, [a.args[0].args[0] for a in recur]))]
        merged = True
    return out, merged


def And(*args: Formula) -> Formula:
    """Simplified conjunction (flattened, deduplicated, sorted; ``p & !p = false``; LTL2BA rules)."""
    return _nary("and", args)


def Or(*args: Formula) -> Formula:
    """Simplified disjunction (flattened, deduplicated, sorted; ``p | !p = true``; LTL2BA rules)."""
    return _nary("or", args)


def _eventual(f: Formula) -> bool:
    """f ≡ F f (f is a suffix-closed eventuality: F a, G F a, F G a)."""
    return f.op == "F" or (f.op == "G" and f.args[0].op == "F") or f is TRUE


def X(a: Formula) -> Formula:
    """Simplified next: ``X true = true``, ``X false = false``."""
    if a is TRUE or a is FALSE:
        return a
    return Formula.make("X", (a,))


def F(a: Formula) -> Formula:
    """Simplified eventually: ``F F a = F a``, ``F G F a = G F a``, ``F X a = X F a``."""
    if a is TRUE or a is FALSE or _eventual(a):
        return a
    if a.op == "X":
        return X(F(a.args[0]))
    if a.op == "G" and a.args[0].op == "F":
        return a
    return Formula.make("F", (a,))


def G(a: Formula) -> Formula:
    """Simplified always: ``G G a = G a``, ``G F G a = F G a``, ``G X a = X G a``."""
    if a is TRUE or a is FALSE or a.op == "G":
        return a
    if a.op == "F" and a.args[0].op == "G":
        return a
    if a.op == "X":
        return X(G(a.args[0]))
    return Formula.make("G", (a,))


def U(a: Formula, b: Formula) -> Formula:
    """Simplified until: ``a U a = a``, ``true U b = F b``, ``false U b = b``, ``a U F b = F b``."""
    if b is TRUE or b is FALSE or a is b or a is FALSE or _eventual(b):
        return b
    if a is TRUE:
        return F(b)
    if a.op == "X" and b.op == "X":
        return X(U(a.args[0], b.args[0]))
    if b.op == "U" and b.args[0] is a:  # a U (a U b) = a U b
        return b
    return Formula.make("U", (a, b))


def R(a: Formula, b: Formula) -> Formula:
    """Simplified release (``a R b``): ``a R a = a``, ``false R b = G b``, ``true R b = b``."""
    if b is TRUE or b is FALSE or a is b or a is TRUE:
        return b
    if a is FALSE:
        return G(b)
    if b.op == "G":  # a R G b = G b
        return b
    if a.op == "X" and b.op == "X":
        return X(R(a.args[0], b.args[0]))
    if b.op == "R" and b.args[0] is a:  # a R (a R b) = a R b
        return b
    return Formula.make("R", (a, b))


def W(a: Formula, b: Formula) -> Formula:
    """Simplified weak until ``a W b = (a U b) | G a``."""
    if b is TRUE or a is TRUE:
        return TRUE
    if a is FALSE or a is b:
        return b
    if b is FALSE:
        return G(a)
    return Formula.make("W", (a, b))


def M(a: Formula, b: Formula) -> Formula:
    """Simplified strong release ``a M b = b U (a & b)``."""
    if b is FALSE or a is FALSE:
        return FALSE
    if a is TRUE or a is b:  # true M b = b U b = b
        return b
    if b is TRUE:
        return F(a)
    return Formula.make("M", (a, b))


# --------------------------------------------------------------------------------------------------------
# Negation normal form
# --------------------------------------------------------------------------------------------------------

_NNF_CACHE: dict[tuple[Formula, bool], Formula] = {}


def to_nnf(f: str | Formula, negated: bool = False) -> Formula:
    """Negation normal form of ``f`` (or of ``¬f``), simplified on the way.

    The result uses only ``true false p !p & | X F G U R W M``: implications, equivalences and ``xor`` are
    expanded, negations pushed to the propositions by the dualities ``¬X a = X ¬a``, ``¬F a = G ¬a``,
    ``¬(a U b) = ¬a R ¬b``, ``¬(a W b) = ¬a M ¬b`` (and back), and the LTL2BA rewriting rules applied by the
    simplifying constructors. This is the first step of the translation (Gastin & Oddoux 2001, §2).

    Args:
        f: the formula (text is parsed).
        negated: return the NNF of ``¬f`` instead.

    Returns:
        An equivalent formula in negation normal form.
    """
    f = as_formula(f)
    key = (f, negated)
    hit = _NNF_CACHE.get(key)
    if hit is not None:
        return hit
    out = _nnf(f, negated)
    _NNF_CACHE[key] = out
    return out


def _nnf(f: Formula, neg: bool) -> Formula:
    op, args = f.op, f.args
    if op == "true":
        return FALSE if neg else TRUE
    if op == "false":
        return TRUE if neg else FALSE
    if op == "ap":
        return Formula.make("not", (f,)) if neg else f
    if op == "not":
        return to_nnf(args[0], not neg)
    if op == "X":
        return X(to_nnf(args[0], neg))
    if op == "F":
        return G(to_nnf(args[0], True)) if neg else F(to_nnf(args[0]))
    if op == "G":
        return F(to_nnf(args[0], True)) if neg else G(to_nnf(args[0]))
    if op in NARY:
        parts = [to_nnf(a, neg) for a in args]
        return (Or if (op == "and") == neg else And)(*parts)
    a, b = args
    if op == "implies":
        return And(to_nnf(a), to_nnf(b, True)) if neg else Or(to_nnf(a, True), to_nnf(b))
    if op in ("equiv", "xor"):
        same = (op == "equiv") != neg  # ¬(a ↔ b) = a xor b
        pa, na, pb, nb = to_nnf(a), to_nnf(a, True), to_nnf(b), to_nnf(b, True)
        if same:
            return Or(And(pa, pb), And(na, nb))
        return Or(And(pa, nb), And(na, pb))
    dual = {"U": R, "R": U, "W": M, "M": W}
    keep = {"U": U, "R": R, "W": W, "M": M}
    build = dual[op] if neg else keep[op]
    return build(to_nnf(a, neg), to_nnf(b, neg))


def negate(f: str | Formula) -> Formula:
    """NNF of ``¬f``."""
    return to_nnf(f, True)


def simplify(f: str | Formula) -> Formula:
    """Alias of :func:`to_nnf`: the simplified negation normal form used by the translator."""
    return to_nnf(f)
