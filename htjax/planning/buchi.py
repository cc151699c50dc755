"""LTL → nondeterministic Büchi automaton (NBA), after LTL2BA (Gastin & Oddoux, CAV 2001).

The NBA ``A_φ = (S, 2^AP, δ, S_0, S_F)`` of the task (paper §2.2, Definition 2; SPEC §9) is built in three
steps, each with its on-the-fly simplifications:

1. **VWAA.** The simplified negation normal form of φ (:func:`htjax.planning.ltl_syntax.to_nnf`) gives a
   very weak alternating automaton whose states are the temporal subformulas; ``δ`` is defined by the
   expansion laws ``a U b ≡ b ∨ (a ∧ X(a U b))``, ``a R b ≡ b ∧ (a ∨ X(a R b))`` (and ``F G W M``);
   a transition ``(α, e)`` is a cube ``α`` and a set ``e`` of successor states. Transitions dominated by
   another one (weaker guard, fewer successors) are dropped. The final states are the ``U F M`` formulas.
2. **GBA.** The subset construction: a state is a set of VWAA states (a conjunction of obligations), its
   transitions the products of its members' transitions; a transition is in acceptance set ``T_u`` when
   it does not postpone the eventuality ``u`` (Gastin & Oddoux 2001, §4). Dominated transitions are
   dropped and states with the same transitions merged (bisimulation).
3. **BA.** Degeneralisation with a counter over the acceptance sets (§5), then: parallel edges merged into
   one DNF guard, states that are unreachable or cannot reach an accepting cycle removed, bisimilar
   states merged, and — beyond LTL2BA — a direct-simulation reduction (simulation-equivalent states
   merged, transitions to simulated "little brothers" dropped; Somenzi & Bloem 2000).

Over a *disjoint* alphabet (at most one proposition true at a time, as for the non-overlapping regions of
paper §3) the cubes are normalised and pruned with that knowledge at every step
(:class:`htjax.planning.guards.Alphabet`).

The result is a :class:`BuchiAutomaton`, with JSON, HOA v1 and Graphviz dot output.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import networkx as nx

from htjax.planning.guards import TOP, Alphabet, Cube, Dnf
from htjax.planning.ltl_syntax import FALSE, TRUE, Formula, as_formula, to_nnf

#: Translation stops with a ``ValueError`` beyond this many generalised Büchi states.
DEFAULT_MAX_STATES = 20000

Trans = frozenset  # frozenset[tuple[Cube, frozenset[Formula]]]


# --------------------------------------------------------------------------------------------------------
# The automaton
# --------------------------------------------------------------------------------------------------------


@dataclass
class BuchiAutomaton:
    """A state-based nondeterministic Büchi automaton with DNF guards (paper Definition 2).

    Attributes:
        alphabet: the propositions and whether the alphabet is disjoint.
        n_states: states are ``0 .. n_states-1``.
        initial: the initial states ``S_0``.
        accepting: the accepting states ``S_F``.
        edges: ``edges[s]`` lists ``(t, guard)``: one entry per successor, ``guard`` a DNF.
        formula: the formula it was built from (text), if any.
    """

    alphabet: Alphabet
    n_states: int
    initial: list[int]
    accepting: set[int]
    edges: list[list[tuple[int, Dnf]]]
    formula: str = ""
    stats: dict = field(default_factory=dict)
    #: optional label per state, kept apart by the reductions (see :func:`build_automaton`)
    classes: list | None = None

    @property
    def aps(self) -> tuple[str, ...]:
        """The atomic propositions."""
        return self.alphabet.aps

    @property
    def n_edges(self) -> int:
        """Number of (source, target) pairs with a transition."""
        return sum(len(e) for e in self.edges)

    def successors(self, s: int, letter: int) -> list[int]:
        """``δ(s, σ)`` for a letter given as a mask of true propositions."""
        holds = self.alphabet.dnf_holds
        return [t for t, g in self.edges[s] if holds(g, letter)]

    def is_universal_sink(self, s: int) -> bool:
        """``s`` is accepting with a ``true`` self-loop: every continuation is accepted from it."""
        return s in self.accepting and any(t == s and TOP in g for t, g in self.edges[s])

    def is_empty(self) -> bool:
        """Whether the language is empty (no initial state reaches an accepting cycle)."""
        return not self.initial

    def accepts(self, prefix: Sequence[Iterable[str]], cycle: Sequence[Iterable[str]]) -> bool:
        """Whether the automaton accepts the lasso word ``prefix · cycle^ω``.

        The run graph on (state, word position) is searched for a reachable cycle through an accepting
        state (strongly connected components, networkx).

        Args:
            prefix: letters of ``u``, each an iterable of true propositions.
            cycle: letters of ``v`` (non-empty).
        """
        if len(cycle) == 0:
            raise ValueError("the cycle v of a lasso word u·v^ω must have at least one letter")
        word = [self.alphabet.letter(a) for a in prefix] + [self.alphabet.letter(a) for a in cycle]
        n, loop = len(word), len(prefix)
        g = nx.DiGraph()
        stack = [(s, 0) for s in self.initial]
        g.add_nodes_from(stack)
        while stack:
            s, i = stack.pop()
            j = i + 1 if i + 1 < n else loop
            for t in self.successors(s, word[i]):
                if (t, j) not in g:
                    stack.append((t, j))
                g.add_edge((s, i), (t, j))
        for comp in nx.strongly_connected_components(g):
            if any(s in self.accepting for s, _ in comp):
                node = next(iter(comp))
                if len(comp) > 1 or g.has_edge(node, node):
                    return True
        return False

    # ---- output ----------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """``{"aps", "states", "initial", "accepting", "edges": [{"src", "dst", "guard"}]}`` (issue 4)."""
        lits = self.alphabet.dnf_literals
        return {
            "aps": list(self.aps),
            "states": list(range(self.n_states)),
            "initial": sorted(self.initial),
            "accepting": sorted(self.accepting),
            "edges": [
                {"src": s, "dst": t, "guard": lits(g)} for s in range(self.n_states) for t, g in self.edges[s]
            ],
        }

    def to_json(self, indent: int | None = None) -> str:
        """The automaton as JSON (see :meth:`to_dict`)."""
        return json.dumps(self.to_dict(), indent=indent)

    def to_hoa(self, name: str | None = None) -> str:
        """The automaton in the Hanoi Omega-Automata format v1 (state-based Büchi acceptance).

        Over a disjoint alphabet the guards are exact only on letters with at most one true proposition;
        the header then carries a comment saying so.
        """
        name = self.formula if name is None else name
        lines = ["HOA: v1", f"name: {json.dumps(name)}"]
        n = max(self.n_states, 1)
        lines.append(f"States: {n}")
        lines.extend(f"Start: {s}" for s in sorted(self.initial))
        lines.append(f"AP: {len(self.aps)}" + "".join(f" {json.dumps(p)}" for p in self.aps))
        lines += ["acc-name: Buchi", "Acceptance: 1 Inf(0)"]
        lines += ["properties: trans-labels explicit-labels state-acc"]
        if self.alphabet.disjoint:
            lines.append('htjax-alphabet: "at-most-one-proposition"')
        lines.append("--BODY--")
        for s in range(n):
            acc = " {0}" if s in self.accepting else ""
            lines.append(f"State: {s}{acc}")
            for t, g in self.edges[s] if s < self.n_states else []:
                lines.append(f"[{self.alphabet.dnf_text(g, 'hoa')}] {t}")
        lines.append("--END--")
        return "\n".join(lines) + "\n"

    def to_dot(self) -> str:
        """The automaton as a Graphviz digraph (accepting states double circles)."""
        lines = ["digraph buchi {", "  rankdir=LR;", f"  label={json.dumps(self.formula)};"]
        lines.append("  node [shape=circle];")
        for s in range(self.n_states):
            shape = "doublecircle" if s in self.accepting else "circle"
            lines.append(f"  {s} [shape={shape}];")
        for s in sorted(self.initial):
            lines.append(f'  init{s} [shape=point, label=""];')
            lines.append(f"  init{s} -> {s};")
        for s in range(self.n_states):
            for t, g in self.edges[s]:
                lines.append(f"  {s} -> {t} [label={json.dumps(self.alphabet.dnf_text(g))}];")
        lines.append("}")
        return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------------------
# Step 1: the very weak alternating automaton
# --------------------------------------------------------------------------------------------------------

_FINAL_OPS = ("U", "F", "M")


class _Vwaa:
    """Transitions ``δ(ψ)`` of the VWAA of an NNF formula (Gastin & Oddoux 2001, §3)."""

    def __init__(self, alphabet: Alphabet):
        self.ab = alphabet
        self._delta: dict[Formula, Trans] = {}
        self._bar: dict[Formula, Trans] = {}

    def prune(self, items: Iterable[tuple[Cube, frozenset]]) -> Trans:
        """Drop ``(α, e)`` when some other ``(β, e')`` has ``α ⇒ β`` and ``e' ⊆ e``."""
        items = list(set(items))
        implies = self.ab.implies
        return frozenset(
            (a, e)
            for a, e in items
            if not any(f <= e and implies(a, b) and (b, f) != (a, e) for b, f in items)
        )

    def product(self, x: Trans, y: Trans, prune: bool = True) -> Trans:
        """``x ⊗ y = {(α ∧ β, e ∪ f)}``, unsatisfiable guards removed.

        With ``prune`` (VWAA level) dominated transitions are dropped too; the GBA construction passes
        ``prune=False`` and prunes later, once the acceptance marks are known.
        """
        out = []
        for a, e in x:
            for b, f in y:
                c = self.ab.conj(a, b)
                if c is not None:
                    out.append((c, e | f))
        return self.prune(out) if prune else frozenset(out)

    def union(self, x: Trans, y: Trans) -> Trans:
        return self.prune(list(x) + list(y))

    def bar(self, f: Formula) -> Trans:
        """The propositional expansion of ``f``: ``{(true, e)}`` for each way ``e`` to satisfy it."""
        hit = self._bar.get(f)
        if hit is not None:
            return hit
        if f is TRUE:
            out = frozenset({(TOP, frozenset())})
        elif f is FALSE:
            out = frozenset()
        elif f.op == "and":
            out = frozenset({(TOP, frozenset())})
            for a in f.args:
                out = self.product(out, self.bar(a))
        elif f.op == "or":
            out = self.prune(t for a in f.args for t in self.bar(a))
        else:
            out = frozenset({(TOP, frozenset({f}))})
        self._bar[f] = out
        return out

    def delta(self, f: Formula) -> Trans:
        """``δ(f)`` for an NNF formula (expansion laws of ``U R W M F G X``)."""
        hit = self._delta.get(f)
        if hit is not None:
            return hit
        op = f.op
        self_loop = frozenset({(TOP, frozenset({f}))})
        if f is TRUE:
            out = frozenset({(TOP, frozenset())})
        elif f is FALSE:
            out = frozenset()
        elif op == "ap":
            out = frozenset({(self.ab.literal(f.name), frozenset())})
        elif op == "not":
            out = frozenset({(self.ab.literal(f.args[0].name, False), frozenset())})
        elif op == "and":
            out = frozenset({(TOP, frozenset())})
            for a in f.args:
                out = self.product(out, self.delta(a))
        elif op == "or":
            out = self.prune(t for a in f.args for t in self.delta(a))
        elif op == "X":
            out = self.bar(f.args[0])
        elif op == "F":
            out = self.union(self.delta(f.args[0]), self_loop)
        elif op == "G":
            out = self.product(self.delta(f.args[0]), self_loop)
        elif op in ("U", "W"):
            a, b = f.args
            out = self.union(self.delta(b), self.product(self.delta(a), self_loop))
        elif op in ("R", "M"):
            a, b = f.args
            out = self.product(self.delta(b), self.union(self.delta(a), self_loop))
        else:
            raise ValueError(f"formula not in negation normal form: operator {op!r} in {f}")
        self._delta[f] = out
        return out


# --------------------------------------------------------------------------------------------------------
# Step 2: the transition-based generalised Büchi automaton
# --------------------------------------------------------------------------------------------------------


@dataclass
class _Gba:
    initial: list[int]
    edges: list[list[tuple[Cube, int, int]]]  # (guard cube, target, acceptance marks bit mask)
    n_acc: int


def _build_gba(phi: Formula, vwaa: _Vwaa, max_states: int) -> _Gba:
    ab = vwaa.ab
    # outer eventualities first: their sets are met first by the counter of the degeneralisation
    finals = [g for g in reversed(phi.subformulas()) if g.op in _FINAL_OPS]
    index: dict[frozenset, int] = {}
    states: list[frozenset] = []
    edges: list[list[tuple[Cube, frozenset, int]]] = []

    def intern(q: frozenset) -> int:
        k = index.get(q)
        if k is None:
            if len(states) >= max_states:
                raise ValueError(f"formula too large to translate: more than {max_states} automaton states")
            k = index[q] = len(states)
            states.append(q)
            edges.append([])
            todo.append(k)
        return k

    todo: list[int] = []
    initial = [intern(e) for _, e in vwaa.bar(phi)]
    while todo:
        k = todo.pop()
        q = states[k]
        trans = frozenset({(TOP, frozenset())})
        for member in sorted(q, key=str):
            trans = vwaa.product(trans, vwaa.delta(member), prune=False)
        marked = []
        for a, e in trans:
            marks = 0
            for j, u in enumerate(finals):
                if u not in e or any(
                    u not in f and f <= e and ab.implies(a, b) for b, f in vwaa.delta(u)
                ):
                    marks |= 1 << j
            marked.append((a, e, marks))
        # drop t = (α, e, m) dominated by t' = (β, f, m') with α ⇒ β, f ⊆ e, m ⊆ m'
        keep = [
            (a, e, m)
            for a, e, m in marked
            if not any(
                f <= e and (m & ~n) == 0 and ab.implies(a, b) and (b, f, n) != (a, e, m) for b, f, n in marked
            )
        ]
        edges[k] = keep
        for _, e, _ in keep:
            intern(e)
    out_edges = [[(a, index[e], m) for a, e, m in es] for es in edges]
    # acceptance sets holding every transition constrain nothing: drop them
    all_marks = (1 << len(finals)) - 1
    for es in out_edges:
        for _, _, m in es:
            all_marks &= m
    live = [j for j in range(len(finals)) if not (all_marks >> j) & 1]

    def keep(m: int) -> int:
        return sum(((m >> j) & 1) << i for i, j in enumerate(live))

    out_edges = [[(a, t, keep(m)) for a, t, m in es] for es in out_edges]
    return _merge_gba(_Gba(initial, out_edges, len(live)), ab)


def _refine(n: int, block: list[int], signature) -> list[int]:
    """Coarsest stable refinement of ``block`` under ``signature(s, block)`` (bisimulation)."""
    while True:
        sigs: dict[tuple, int] = {}
        new = []
        for s in range(n):
            key = (block[s], signature(s, block))
            new.append(sigs.setdefault(key, len(sigs)))
        if len(sigs) == len(set(block)):
            return new
        block = new


def _merge_gba(gba: _Gba, ab: Alphabet) -> _Gba:
    """Quotient of the GBA by bisimulation (states with the same marked transitions merged)."""
    n = len(gba.edges)

    def sig(s: int, block: list[int]) -> frozenset:
        by: dict[tuple[int, int], list[Cube]] = {}
        for a, t, m in gba.edges[s]:
            by.setdefault((block[t], m), []).append(a)
        return frozenset((k, ab.key(ab.simplify(v))) for k, v in by.items())

    block = _refine(n, [0] * n, sig)
    if len(set(block)) == n:
        return gba
    rep: dict[int, int] = {}
    for s in range(n):
        rep.setdefault(block[s], s)
    edges = []
    for b in range(len(rep)):
        s = rep[b]
        edges.append(sorted({(a, block[t], m) for a, t, m in gba.edges[s]}))
    return _Gba(sorted({block[s] for s in gba.initial}), edges, gba.n_acc)


# --------------------------------------------------------------------------------------------------------
# Step 3: degeneralisation and the state-based Büchi automaton
# --------------------------------------------------------------------------------------------------------


def _degeneralise(
    gba: _Gba, ab: Alphabet, initial_level: int
) -> tuple[list[int], set[int], list[dict[int, list[Cube]]]]:
    """Counter construction (Gastin & Oddoux 2001, §5): states ``(q, level)``, accepting at level ``r``.

    ``(q, 0)`` and ``(q, r)`` have the same successors, so the initial states may start at either level
    (acceptance differs at one position only); :func:`translate` keeps the smaller result. Starting at
    ``r`` is what gives 2 states for ``G(a -> F b)``, starting at 0 3 states for ``F(a & F b)``.
    """
    r = gba.n_acc
    index: dict[tuple[int, int], int] = {}
    edges: list[dict[int, list[Cube]]] = []
    accepting: set[int] = set()
    todo: list[tuple[int, int]] = []

    def intern(q: int, level: int) -> int:
        k = index.get((q, level))
        if k is None:
            k = index[(q, level)] = len(edges)
            edges.append({})
            if level == r:
                accepting.add(k)
            todo.append((q, level))
        return k

    initial = [intern(q, initial_level) for q in gba.initial]
    while todo:
        q, level = todo.pop()
        k = index[(q, level)]
        start = 0 if level == r else level
        for a, t, m in gba.edges[q]:
            j = start
            while j < r and (m >> j) & 1:
                j += 1
            edges[k].setdefault(intern(t, j), []).append(a)
    return initial, accepting, edges


def build_automaton(
    initial: list[int],
    accepting: set[int],
    raw_edges: list[dict[int, list[Cube]]],
    ab: Alphabet,
    formula: str,
    classes: list | None = None,
) -> BuchiAutomaton:
    """A reduced :class:`BuchiAutomaton` from explicit states ``0 .. n-1``.

    Parallel edges are merged into one DNF guard, states unreachable or unable to reach an accepting cycle
    removed, bisimilar states merged (partition refinement, acceptance kept), and the states renumbered
    breadth-first from the initial ones.

    Args:
        initial: initial states.
        accepting: accepting states.
        raw_edges: ``raw_edges[s][t]`` lists the cubes (over ``ab``) of the transitions from s to t.
        ab: the alphabet of the cubes.
        formula: text recorded as the automaton's formula.
        classes: optional label per state; states with different labels are never merged, and the result
            carries the label of each of its states in ``classes``.
    """
    n = len(raw_edges)
    edges = [{t: ab.simplify(cs) for t, cs in es.items()} for es in raw_edges]
    edges = [{t: g for t, g in es.items() if g} for es in edges]
    useful = _useful_states(n, initial, accepting, edges)
    # bisimulation quotient, initial partition by acceptance
    start_classes: dict = {}
    block = []
    for s in range(n):
        key = (s in useful, s in accepting, None if classes is None else classes[s])
        block.append(start_classes.setdefault(key, len(start_classes)))

    def sig(s: int, blk: list[int]) -> frozenset:
        by: dict[int, list[Cube]] = {}
        for t, g in edges[s].items():
            if t in useful:
                by.setdefault(blk[t], []).extend(g)
        return frozenset((b, ab.key(ab.simplify(cs))) for b, cs in by.items())

    block = _refine(n, block, sig)
    rep: dict[int, int] = {}
    for s in sorted(useful):
        rep.setdefault(block[s], s)
    # number the blocks of useful states in breadth-first order from the initial ones
    order: dict[int, int] = {}
    for s in initial:
        if s in useful:
            order.setdefault(block[s], len(order))
    queue = list(order)
    for b in queue:
        for t in edges[rep[b]]:
            if t in useful and block[t] not in order:
                order[block[t]] = len(order)
                queue.append(block[t])
    out_edges: list[list[tuple[int, Dnf]]] = []
    for b in queue:
        by: dict[int, list[Cube]] = {}
        for t, g in edges[rep[b]].items():
            if t in useful:
                by.setdefault(order[block[t]], []).extend(g)
        out_edges.append(sorted((t, ab.simplify(cs)) for t, cs in by.items()))
    init = sorted({order[block[s]] for s in initial if s in useful})
    acc = {order[block[s]] for s in useful if s in accepting}
    labels = None if classes is None else [classes[rep[b]] for b in queue]
    return BuchiAutomaton(ab, len(queue), init, acc, out_edges, formula, classes=labels)


def _useful_states(n: int, initial: list[int], accepting: set[int], edges: list[dict]) -> set[int]:
    """States reachable from an initial state from which an accepting cycle is reachable."""
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from((s, t) for s in range(n) for t in edges[s])
    reach = set()
    for s in initial:
        if s not in reach:
            reach |= nx.descendants(g, s) | {s}
    sub = g.subgraph(reach)
    good: set[int] = set()
    for comp in nx.strongly_connected_components(sub):
        node = next(iter(comp))
        if (len(comp) > 1 or sub.has_edge(node, node)) and comp & accepting:
            good |= comp
    live = set(good)
    rev = sub.reverse(copy=False)
    for s in good:
        live |= nx.descendants(rev, s)
    return live


# --------------------------------------------------------------------------------------------------------
# Direct-simulation reduction
# --------------------------------------------------------------------------------------------------------

#: Above this many states the (quadratic) simulation reduction is skipped.
MAX_SIMULATION_STATES = 600


def direct_simulation(aut: BuchiAutomaton) -> list[list[bool]]:
    """The greatest direct simulation: ``sim[s][t]`` iff t simulates s.

    ``t`` simulates ``s`` when ``s`` accepting implies ``t`` accepting and every transition
    ``s -σ-> s′`` is matched by some ``t -σ-> t′`` with ``t′`` simulating ``s′`` (Somenzi & Bloem 2000).
    Guards are compared as letter sets, so the alphabet must be :attr:`Alphabet.semantic`.
    """
    ab, n = aut.alphabet, aut.n_states
    out = [[(t, ab.mask(g)) for t, g in aut.edges[s]] for s in range(n)]
    acc = aut.accepting
    sim = [[(s not in acc) or (t in acc) for t in range(n)] for s in range(n)]
    changed = True
    while changed:
        changed = False
        for s in range(n):
            row = sim[s]
            for t in range(n):
                if s == t or not row[t]:
                    continue
                for s2, m in out[s]:
                    cover = 0
                    for t2, m2 in out[t]:
                        if sim[s2][t2]:
                            cover |= m2
                    if m & ~cover:
                        row[t] = False
                        changed = True
                        break
    return sim


def reduce_by_simulation(aut: BuchiAutomaton) -> BuchiAutomaton:
    """Merge simulation-equivalent states and drop transitions to "little brothers".

    A transition ``s -σ-> t1`` is dropped when, for all its letters, ``s`` also moves to a state ``t2``
    that strictly simulates ``t1``; initial states strictly simulated by another initial state are
    dropped too. Both preserve the language for direct simulation (Somenzi & Bloem 2000, §4); the
    result is trimmed and bisimulation-reduced again by :func:`build_automaton`.
    """
    ab, n = aut.alphabet, aut.n_states
    if not ab.semantic or n <= 1 or n > MAX_SIMULATION_STATES or aut.classes is not None:
        return aut
    sim = direct_simulation(aut)
    cls = list(range(n))
    for s in range(n):
        for t in range(s):
            if sim[s][t] and sim[t][s]:
                cls[s] = cls[t]
                break

    def strictly_below(a: int, b: int) -> bool:  # b strictly simulates a (classes)
        return sim[a][b] and not sim[b][a]

    edges: list[dict[int, list]] = [dict() for _ in range(n)]
    for s in range(n):
        for t, g in aut.edges[s]:
            edges[cls[s]].setdefault(cls[t], []).extend(g)
    for s in range(n):
        if cls[s] != s:
            continue
        targets = {t: ab.mask(tuple(g)) for t, g in edges[s].items()}
        for t1, m1 in targets.items():
            cover = 0
            for t2, m2 in targets.items():
                if t2 != t1 and strictly_below(t1, t2):
                    cover |= m2
            if m1 & ~cover == 0:
                del edges[s][t1]
    initial = sorted({cls[i] for i in aut.initial})
    initial = [i for i in initial if not any(strictly_below(i, j) for j in initial if j != i)]
    accepting = {cls[s] for s in aut.accepting}
    out = build_automaton(initial, accepting, edges, ab, aut.formula)
    return out if (out.n_states, out.n_edges) < (aut.n_states, aut.n_edges) else aut


# --------------------------------------------------------------------------------------------------------
# Entry point
# --------------------------------------------------------------------------------------------------------


def translate(
    formula: str | Formula,
    disjoint: bool = False,
    aps: Sequence[str] | None = None,
    max_states: int = DEFAULT_MAX_STATES,
) -> BuchiAutomaton:
    """Translate an LTL formula into a nondeterministic Büchi automaton (paper §2.2; SPEC §9).

    Args:
        formula: the task formula (text in Spot syntax, or a parsed :class:`Formula`).
        disjoint: assume at most one proposition is true at a time (non-overlapping regions, paper §3);
            the automaton is then exact on such letters only, and usually much smaller.
        aps: the propositions of the alphabet, in order; default: those of the formula, sorted. Extra
            propositions are allowed (they simply never appear in a guard).
        max_states: bound on the generalised Büchi automaton, against exponential blow-up.

    Returns:
        The automaton; its language is ``{w : w ⊨ φ}`` (over the disjoint alphabet if ``disjoint``).

    Raises:
        LTLSyntaxError: for a malformed formula (a ``ValueError`` naming the position).
        ValueError: if ``aps`` misses a proposition of the formula, or the automaton grows too large.
    """
    f = as_formula(formula)
    props = f.props()
    if aps is None:
        aps = sorted(props)
    missing = props - set(aps)
    if missing:
        raise ValueError(f"the alphabet {list(aps)} lacks the propositions {sorted(missing)} of the formula")
    ab = Alphabet(aps, disjoint)
    phi = to_nnf(f)
    vwaa = _Vwaa(ab)
    gba = _build_gba(phi, vwaa, max_states)
    candidates = []
    for level in sorted({0, gba.n_acc}):
        initial, accepting, edges = _degeneralise(gba, ab, level)
        aut = build_automaton(initial, accepting, edges, ab, str(f))
        for _ in range(3):  # a reduction can enable another
            smaller = reduce_by_simulation(aut)
            if smaller is aut:
                break
            aut = smaller
        candidates.append(aut)
    aut = min(candidates, key=lambda a: (a.n_states, a.n_edges))
    aut.stats = {"nnf": str(phi), "gba_states": len(gba.edges), "acceptance_sets": gba.n_acc}
    return aut
