"""Adding a contingent sub-task at run time: a new conjunct for the automaton of the remaining task.

When the robot is at product state ``(g, s)`` and a new task ψ arrives (e.g. ``F u1``), what is left to do
is the language of ``A_φ`` from ``s`` intersected with the words satisfying ψ (SPEC §9: "a contingent task
adds a conjunct and rebuilds the product"). Two constructions, both over the union of the propositions:

* :func:`intersect` — the standard Büchi intersection (two copies, Baier & Katoen 2008, Thm. 4.56): the
  planner then serves ψ wherever it is cheapest.
* :func:`serve_first` — for a ψ whose automaton reaches a universal accepting sink (a *co-safety* task
  such as ``F u1`` or ``F(a & F b)``): states ``(s_ψ, s_φ)`` track both tasks until ψ is discharged, then
  the run continues in a copy of ``A_φ``. Its language is the same conjunction restricted to the words
  that discharge ψ in finite time, and the synthesised plan serves ψ first and then resumes φ, which is
  how the paper's robot reacts to a contingent task (paper §4.2).
"""

from __future__ import annotations

from collections.abc import Iterable

from htjax.planning.buchi import BuchiAutomaton, build_automaton
from htjax.planning.guards import Alphabet, Cube


def _remap(c: Cube, src: Alphabet, dst: Alphabet) -> Cube:
    pos = neg = 0
    for i, p in enumerate(src.aps):
        bit = 1 << dst.index[p]
        if (c[0] >> i) & 1:
            pos |= bit
        if (c[1] >> i) & 1:
            neg |= bit
    return (pos, neg)


def _joint_alphabet(a: BuchiAutomaton, b: BuchiAutomaton) -> Alphabet:
    aps = list(a.aps) + [p for p in b.aps if p not in a.alphabet.index]
    return Alphabet(aps, disjoint=a.alphabet.disjoint and b.alphabet.disjoint)


def _guard_product(ab: Alphabet, ga: Iterable[Cube], gb: Iterable[Cube]) -> list[Cube]:
    out = []
    for x in ga:
        for y in gb:
            c = ab.conj(x, y)
            if c is not None:
                out.append(c)
    return out


def intersect(
    new: BuchiAutomaton, current: BuchiAutomaton, current_states: Iterable[int] | None = None
) -> BuchiAutomaton:
    """Büchi automaton of ``L(new) ∩ L(current from current_states)``.

    Args:
        new: automaton of the new conjunct ψ.
        current: automaton of the task being executed.
        current_states: the states of ``current`` to start from (default: its initial states).

    Returns:
        The reduced intersection automaton (states ``(s_new, s_cur, copy)``, accepting in copy 0 at
        accepting states of ``new``).
    """
    ab = _joint_alphabet(current, new)
    start = list(current.initial if current_states is None else current_states)
    na = [[(t, [_remap(c, new.alphabet, ab) for c in g]) for t, g in es] for es in new.edges]
    ca = [[(t, [_remap(c, current.alphabet, ab) for c in g]) for t, g in es] for es in current.edges]
    index: dict[tuple[int, int, int], int] = {}
    edges: list[dict[int, list[Cube]]] = []
    accepting: set[int] = set()
    todo: list[tuple[int, int, int]] = []

    def intern(key: tuple[int, int, int]) -> int:
        k = index.get(key)
        if k is None:
            k = index[key] = len(edges)
            edges.append({})
            if key[2] == 0 and key[0] in new.accepting:
                accepting.add(k)
            todo.append(key)
        return k

    initial = [intern((i, s, 0)) for i in new.initial for s in start]
    while todo:
        x, y, copy = key = todo.pop()
        k = index[key]
        if copy == 0:
            nxt = 1 if x in new.accepting else 0
        else:
            nxt = 0 if y in current.accepting else 1
        for tx, gx in na[x]:
            for ty, gy in ca[y]:
                cubes = _guard_product(ab, gx, gy)
                if cubes:
                    edges[k].setdefault(intern((tx, ty, nxt)), []).extend(cubes)
    return build_automaton(initial, accepting, edges, ab, f"({new.formula}) & ({current.formula})")


def discharged_states(aut: BuchiAutomaton) -> set[int]:
    """States of ``aut`` from which every word is accepted (accepting with a ``true`` self-loop)."""
    return {s for s in range(aut.n_states) if aut.is_universal_sink(s)}


def serve_first(
    new: BuchiAutomaton, current: BuchiAutomaton, current_states: Iterable[int] | None = None
) -> BuchiAutomaton | None:
    """Automaton for "discharge the co-safety task ``new`` first, then go on with ``current``".

    Args:
        new: automaton of the contingent task ψ.
        current: automaton of the task being executed.
        current_states: states of ``current`` to start from (default: its initial states).

    Returns:
        The reduced automaton, its ``classes`` saying for each state whether ψ is still pending
        (``"both"``) or discharged (``"rest"``); or ``None`` if ``new`` has no universal accepting sink
        (ψ is not a co-safety task in this sense; use :func:`intersect`).
    """
    done = discharged_states(new)
    if not done:
        return None
    ab = _joint_alphabet(current, new)
    start = list(current.initial if current_states is None else current_states)
    na = [[(t, [_remap(c, new.alphabet, ab) for c in g]) for t, g in es] for es in new.edges]
    ca = [[(t, [_remap(c, current.alphabet, ab) for c in g]) for t, g in es] for es in current.edges]
    index: dict[tuple, int] = {}
    edges: list[dict[int, list[Cube]]] = []
    accepting: set[int] = set()
    todo: list[tuple] = []

    def intern(key: tuple) -> int:
        k = index.get(key)
        if k is None:
            k = index[key] = len(edges)
            edges.append({})
            if key[0] == "rest" and key[1] in current.accepting:
                accepting.add(k)
            todo.append(key)
        return k

    def state(x: int, y: int) -> tuple:
        return ("rest", y) if x in done else ("both", x, y)

    initial = [intern(state(i, s)) for i in new.initial for s in start]
    while todo:
        key = todo.pop()
        k = index[key]
        if key[0] == "rest":
            for ty, gy in ca[key[1]]:
                edges[k].setdefault(intern(("rest", ty)), []).extend(gy)
            continue
        _, x, y = key
        for tx, gx in na[x]:
            for ty, gy in ca[y]:
                cubes = _guard_product(ab, gx, gy)
                if cubes:
                    edges[k].setdefault(intern(state(tx, ty)), []).extend(cubes)
    inv = sorted(index, key=index.__getitem__)
    classes = [key[0] for key in inv]  # "both" (ψ pending) or "rest" (ψ discharged)
    return build_automaton(
        initial, accepting, edges, ab, f"({new.formula}) first, then ({current.formula})", classes=classes
    )
