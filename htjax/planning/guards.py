"""Transition guards: conjunctions of literals (cubes) and their disjunctions (DNF), optionally over a
disjoint alphabet.

A guard of the Büchi automaton of a task (paper §2.2, Definition 2; SPEC §9) is a set of letters
σ ∈ 2^AP. We write it as a DNF over the propositions: a tuple of cubes, each cube a conjunction of literals
stored as two bit masks ``(pos, neg)`` over the proposition indices. ``((0, 0),)`` is ``true``; the empty
tuple is ``false``.

With ``disjoint=True`` the alphabet holds only the letters with at most one true proposition (the regions
of interest do not overlap, paper §3): a cube with two positive literals is empty, and a cube with one
positive literal ``p`` needs no negative literals (``p ∧ ¬q ≡ p``). No general-purpose LTL tool uses this
knowledge; it shrinks the automata of robotics tasks considerably (see ``benchmarks/bench_ltl.py``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import lru_cache

Cube = tuple[int, int]
Dnf = tuple[Cube, ...]

TOP: Cube = (0, 0)
#: Above this many letters, guards are compared syntactically instead of as letter sets.
MAX_SEMANTIC_LETTERS = 4096


def _one_bit(x: int) -> bool:
    return x != 0 and x & (x - 1) == 0


class Alphabet:
    """The propositions of a formula and the letters over them.

    Args:
        aps: the atomic propositions, in order (bit ``i`` of a mask is ``aps[i]``).
        disjoint: only letters with at most one true proposition exist.

    Raises:
        ValueError: if a proposition repeats.
    """

    def __init__(self, aps: Sequence[str], disjoint: bool = False):
        self.aps = tuple(aps)
        if len(set(self.aps)) != len(self.aps):
            raise ValueError(f"repeated atomic propositions in {list(self.aps)}")
        self.index = {p: i for i, p in enumerate(self.aps)}
        self.disjoint = bool(disjoint)
        n = len(self.aps)
        #: every letter of the alphabet, as a mask of the true propositions
        self.size = n + 1 if self.disjoint else (1 << n)
        self.semantic = self.size <= MAX_SEMANTIC_LETTERS
        self._mask = lru_cache(maxsize=None)(self._mask_uncached)

    # ---- letters -------------------------------------------------------------------------------------
    def letters(self) -> list[int]:
        """All letters, as masks of their true propositions (∅ first)."""
        if self.disjoint:
            return [0] + [1 << i for i in range(len(self.aps))]
        return list(range(1 << len(self.aps)))

    def letter(self, props: Iterable[str]) -> int:
        """The mask of a letter given by its true propositions; propositions outside ``aps`` are ignored.

        Raises:
            ValueError: in disjoint mode, if two of the propositions are true together.
        """
        mask = 0
        for p in props:
            i = self.index.get(p)
            if i is not None:
                mask |= 1 << i
        if self.disjoint and mask & (mask - 1):
            raise ValueError(f"letter {sorted(props)} has two true propositions over a disjoint alphabet")
        return mask

    # ---- cubes ---------------------------------------------------------------------------------------
    def literal(self, name: str, positive: bool = True) -> Cube:
        """The cube of the literal ``name`` or ``!name``."""
        bit = 1 << self.index[name]
        return self.normalise((bit, 0) if positive else (0, bit))

    def normalise(self, c: Cube) -> Cube | None:
        """The canonical form of a cube, or ``None`` if it holds for no letter."""
        pos, neg = c
        if pos & neg:
            return None
        if self.disjoint and pos:
            if not _one_bit(pos):
                return None
            neg = 0
        return (pos, neg)

    def conj(self, a: Cube, b: Cube) -> Cube | None:
        """``a ∧ b`` (``None`` when unsatisfiable)."""
        return self.normalise((a[0] | b[0], a[1] | b[1]))

    def implies(self, a: Cube, b: Cube) -> bool:
        """Every letter of ``a`` is a letter of ``b``."""
        if self.disjoint:
            if a[0]:  # a = {p}
                return (b[0] | a[0]) == a[0] and not (b[1] & a[0])
            return b[0] == 0 and (b[1] | a[1]) == a[1]  # a = {∅} ∪ {q : q ∉ N}
        return (b[0] | a[0]) == a[0] and (b[1] | a[1]) == a[1]

    def merge(self, a: Cube, b: Cube) -> Cube | None:
        """A single cube equal to ``a ∨ b`` when there is one (else ``None``)."""
        if self.implies(a, b):
            return b
        if self.implies(b, a):
            return a
        if self.disjoint:
            if a[0] == 0 and b[0] == 0:
                return (0, a[1] & b[1])
            if a[0] and b[0] == 0 and b[1] & a[0]:
                return (0, b[1] & ~a[0])
            if b[0] and a[0] == 0 and a[1] & b[0]:
                return (0, a[1] & ~b[0])
            return None
        flip = a[0] ^ b[0]
        if _one_bit(flip) and flip == a[1] ^ b[1] and (a[0] | a[1]) == (b[0] | b[1]):
            return (a[0] & ~flip, a[1] & ~flip)
        return None

    def holds(self, c: Cube, letter: int) -> bool:
        """Whether the cube holds for the letter (a mask of true propositions)."""
        return (c[0] & ~letter) == 0 and (c[1] & letter) == 0

    # ---- DNF -----------------------------------------------------------------------------------------
    def simplify(self, cubes: Iterable[Cube]) -> Dnf:
        """A short DNF for the disjunction of the cubes: implied cubes dropped, mergeable pairs merged.

        Over a disjoint alphabet the result is canonical (equal letter sets give equal DNFs).
        """
        items = [c for c in (self.normalise(c) for c in cubes) if c is not None]
        if self.disjoint:
            return self._from_mask(self.mask(tuple(items)))
        changed = True
        while changed:
            changed = False
            for i in range(len(items)):
                for j in range(i + 1, len(items)):
                    m = self.merge(items[i], items[j])
                    if m is not None:
                        items[i] = m
                        del items[j]
                        changed = True
                        break
                if changed:
                    break
        return tuple(sorted(set(items), key=lambda c: (bin(c[0] | c[1]).count("1"), c)))

    def _from_mask(self, mask: int) -> Dnf:
        """Canonical DNF over the disjoint alphabet of a letter set (bit 0 = ∅, bit i+1 = {aps[i]})."""
        n = len(self.aps)
        if mask & 1:
            neg = 0
            for i in range(n):
                if not (mask >> (i + 1)) & 1:
                    neg |= 1 << i
            return ((0, neg),)
        return tuple((1 << i, 0) for i in range(n) if (mask >> (i + 1)) & 1)

    def _mask_uncached(self, dnf: Dnf) -> int:
        out = 0
        for k, letter in enumerate(self.letters()):
            if any(self.holds(c, letter) for c in dnf):
                out |= 1 << k
        return out

    def mask(self, dnf: Dnf) -> int:
        """The set of letters of a DNF, as a bit mask over :meth:`letters` (only if :attr:`semantic`)."""
        return self._mask(tuple(dnf))

    def key(self, dnf: Dnf):
        """A hashable key equal for equal guards: the letter set when small, else the sorted cubes."""
        return self.mask(dnf) if self.semantic else tuple(sorted(set(dnf)))

    def dnf_holds(self, dnf: Dnf, letter: int) -> bool:
        """Whether some cube of the DNF holds for the letter."""
        return any(self.holds(c, letter) for c in dnf)

    def cube_literals(self, c: Cube) -> list[str]:
        """The literals of a cube as strings ``"p"`` / ``"!p"``, in proposition order."""
        out = []
        for i, p in enumerate(self.aps):
            if (c[0] >> i) & 1:
                out.append(p)
            elif (c[1] >> i) & 1:
                out.append("!" + p)
        return out

    def dnf_literals(self, dnf: Dnf) -> list[list[str]]:
        """A DNF as a list of conjunctions of literal strings (``[[]]`` is true, ``[]`` false)."""
        return [self.cube_literals(c) for c in dnf]

    def dnf_text(self, dnf: Dnf, style: str = "ltl") -> str:
        """A DNF as text: ``style="ltl"`` gives ``p & !q | r``; ``style="hoa"`` gives ``0&!1 | 2``."""
        if not dnf:
            return "f" if style == "hoa" else "false"
        terms = []
        for c in dnf:
            lits = self.cube_literals(c)
            if style == "hoa":
                lits = [lit[: lit.count("!")] + str(self.index[lit.lstrip("!")]) for lit in lits]
            terms.append(("&" if style == "hoa" else " & ").join(lits) or ("t" if style == "hoa" else "true"))
        return " | ".join(terms)
