"""Navigation map, its product with the task automaton, and optimal prefix–suffix plans (SPEC §9).

Paper §4.1.1: the navigation map ``G = (G × Θ, E, d, (g_0, θ_0))`` has a node per region of interest and
orientation, is initially fully connected (feasibility and cost are only known once the harmonic-tree
controllers are built), and ``d((g, θ), (g′, θ′)) = ‖g − g′‖ + w|θ − θ′|``. Its product with the NBA
``A_φ`` has states ``(g, s)``; ``((g, s), (g′, s′))`` is a transition iff ``(g, g′) ∈ E`` and
``s′ ∈ δ(s, {g′})``, with cost ``d(g, g′)``: a transition reads the label of the node it enters (the
region's proposition; SPEC §9). The robot's start pose is an extra node, labelled with no proposition and
with no edge into it; the initial product states are ``(start, s_0)``, ``s_0 ∈ S_0``, so the trace of a
plan is the sequence of regions visited after leaving the start (the paper's ``w(q) = g_{u1} g_{u2} ...``).

An accepting plan (paper eq. (6)) is a prefix from an initial state to an accepting product state plus a
cycle back to it; the nested Dijkstra of P_MAS_TG (Guo & Dimarogonas 2015) picks the accepting state
minimising ``prefix cost + β · cycle cost``. :class:`Planner` keeps the product and re-plans from the
current product state when edge costs change or an edge becomes infeasible, and conjoins contingent
tasks at run time (:mod:`htjax.planning.contingent`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import networkx as nx

from htjax.planning.buchi import BuchiAutomaton, translate
from htjax.planning.contingent import intersect, serve_first
from htjax.planning.ltl_syntax import Formula, as_formula

#: Region name of the start node (not a valid proposition, so it never collides with a region).
START = "_start"


class NavNode(NamedTuple):
    """A node of the navigation map: a region of interest and an orientation (radians)."""

    region: str
    theta: float

    def __str__(self) -> str:
        return f"({self.region}, {self.theta:.3f})"


Pose = tuple[float, float, float]
#: ``cost(pose_a, pose_b)``: the cost of moving from pose a to pose b, ``math.inf``/``None`` if infeasible.
EdgeCost = Callable[[Pose, Pose], "float | None"]
ProductState = tuple[NavNode, Hashable]


def angle_difference(a: float, b: float) -> float:
    """``|a − b|`` wrapped to ``[0, π]``."""
    d = abs(a - b) % (2 * math.pi)
    return min(d, 2 * math.pi - d)


def euclidean_turn_cost(w: float = 0.2) -> EdgeCost:
    """The initial edge cost of the paper, §4.1.1: ``‖g − g′‖₂ + w |θ − θ′|`` (angle difference wrapped).

    Args:
        w: weight of a radian of turning, in units of distance (paper: ``w > 0``).
    """
    if not w > 0:
        raise ValueError(f"the turning weight w must be positive, got {w}")

    def cost(a: Pose, b: Pose) -> float:
        return math.hypot(b[0] - a[0], b[1] - a[1]) + w * angle_difference(a[2], b[2])

    return cost


def _center(value) -> tuple[float, float]:
    c = getattr(value, "center", value)
    try:
        x, y = (float(v) for v in c)
    except (TypeError, ValueError):
        raise ValueError(f"a region must be given by its centre (x, y), got {value!r}") from None
    return x, y


class NavigationMap:
    """The weighted directed navigation map over (region, orientation) nodes (paper §4.1.1).

    Args:
        regions: region name → centre ``(x, y)`` (or any object with a ``.center``).
        start: the robot's initial pose ``(x, y, θ)``.
        n_orientations: size of the orientation set ``Θ = {2πk/n}``.
        cost: the edge cost; default :func:`euclidean_turn_cost` with ``w``.
        w: turning weight of the default cost.
        self_loops: allow staying at a node (cost ``cost(p, p)``, 0 by default) — so that a task ending
            in a region can be satisfied by staying there.

    Raises:
        ValueError: for an invalid region name, centre or orientation count.
    """

    def __init__(
        self,
        regions: Mapping[str, object],
        start: Sequence[float] = (0.0, 0.0, 0.0),
        n_orientations: int = 8,
        cost: EdgeCost | None = None,
        w: float = 0.2,
        self_loops: bool = True,
    ):
        if not regions:
            raise ValueError("the navigation map needs at least one region of interest")
        if int(n_orientations) != n_orientations or n_orientations < 1:
            raise ValueError(f"n_orientations must be a positive integer, got {n_orientations!r}")
        if len(start) != 3:
            raise ValueError(f"the start pose must be (x, y, theta), got {start!r}")
        from htjax.planning.ltl_syntax import Ap

        self.centers = {}
        for name, value in regions.items():
            Ap(name)  # validates the name: it is the region's proposition
            self.centers[name] = _center(value)
        self.thetas = [2 * math.pi * k / n_orientations for k in range(int(n_orientations))]
        self.cost = cost if cost is not None else euclidean_turn_cost(w)
        self.start = NavNode(START, float(start[2]))
        self.poses: dict[NavNode, Pose] = {self.start: (float(start[0]), float(start[1]), float(start[2]))}
        for name, (x, y) in self.centers.items():
            for th in self.thetas:
                self.poses[NavNode(name, th)] = (x, y, th)
        self.graph = nx.DiGraph()
        self.graph.add_nodes_from(self.poses)
        nodes = list(self.poses)
        for a in nodes:
            for b in nodes:
                if b == self.start or (a == b and not self_loops):
                    continue
                c = self.cost(self.poses[a], self.poses[b])
                if c is not None and math.isfinite(c):
                    if c < 0:
                        raise ValueError(f"edge cost must be non-negative, got {c} for {a} -> {b}")
                    self.graph.add_edge(a, b, weight=float(c))

    @property
    def regions(self) -> list[str]:
        """The region names."""
        return list(self.centers)

    def nodes(self, region: str | NavNode) -> list[NavNode]:
        """The nodes of a region (all orientations), or ``[node]`` for a node.

        Raises:
            KeyError: for an unknown region or node.
        """
        if isinstance(region, NavNode):
            if region not in self.poses:
                raise KeyError(f"no node {region} in the navigation map")
            return [region]
        if region == START:
            return [self.start]
        if region not in self.centers:
            raise KeyError(f"no region {region!r} in the navigation map (regions: {sorted(self.centers)})")
        return [NavNode(region, th) for th in self.thetas]

    def node(self, region: str, theta: float | None = None) -> NavNode:
        """The node of ``region`` whose orientation is closest to ``theta`` (default: the first one)."""
        cands = self.nodes(region)
        if theta is None:
            return cands[0]
        return min(cands, key=lambda n: angle_difference(n.theta, theta))

    def label(self, node: NavNode) -> str | None:
        """The proposition true at a node: its region (``None`` for the start)."""
        return None if node.region == START else node.region


# --------------------------------------------------------------------------------------------------------
# Product and plans
# --------------------------------------------------------------------------------------------------------

_SOURCE = ("__source__", None)


class Product:
    """The product ``Ĝ = G × A_φ`` restricted to the states reachable from its initial states (SPEC §9).

    Args:
        nav: the navigation map.
        automaton: the NBA of the task (its propositions must be region names).
        initial: initial product states; default ``(start, s_0)`` for the initial automaton states.
    """

    def __init__(
        self, nav: NavigationMap, automaton: BuchiAutomaton, initial: Iterable[ProductState] | None = None
    ):
        self.nav = nav
        self.automaton = automaton
        ab = automaton.alphabet
        self._letter = {n: ab.letter([nav.label(n)] if nav.label(n) else []) for n in nav.poses}
        letters = set(self._letter.values())
        # δ(s, σ) for every automaton state and every letter that a node can carry
        self._succ = [{L: automaton.successors(s, L) for L in letters} for s in range(automaton.n_states)]
        if initial is None:
            initial = [(nav.start, s) for s in automaton.initial]
        self.initial = list(dict.fromkeys(initial))
        self.graph = nx.DiGraph()
        self._explore(self.initial)

    def _explore(self, frontier: Iterable[ProductState]) -> None:
        g, nav, succ, letter = self.graph, self.nav.graph, self._succ, self._letter
        # map successors of each node grouped by the letter they carry: one automaton step per group
        groups: dict[NavNode, dict[int, list[tuple[NavNode, float]]]] = {}
        for n in nav:
            by: dict[int, list[tuple[NavNode, float]]] = {}
            for m, data in nav[n].items():
                by.setdefault(letter[m], []).append((m, data["weight"]))
            groups[n] = by
        seen = set(g)
        todo = [p for p in dict.fromkeys(frontier) if p not in seen]
        seen.update(todo)
        g.add_nodes_from(todo)
        edges = []
        add = edges.append
        while todo:
            p = todo.pop()
            n, s = p
            step = succ[s]
            for L, targets in groups[n].items():
                for t in step[L]:
                    for m, w in targets:
                        q = (m, t)
                        if q not in seen:
                            seen.add(q)
                            todo.append(q)
                        add((p, q, w))
        g.add_weighted_edges_from(edges)

    @property
    def accepting(self) -> list[ProductState]:
        """The reachable accepting product states."""
        acc = self.automaton.accepting
        return [p for p in self.graph if p[1] in acc]

    def ensure(self, state: ProductState) -> None:
        """Add ``state`` and everything reachable from it to the product."""
        if state not in self.graph:
            self._explore([state])

    def update_edge(self, a: NavNode, b: NavNode, weight: float | None) -> None:
        """Give every product edge over the map edge ``(a, b)`` the new weight (``None``: remove them)."""
        g = self.graph
        letter = self._letter.get(b)
        for s in range(self.automaton.n_states):
            p = (a, s)
            if p not in g:
                continue
            adj = g.adj[p]
            # the product edges over (a, b) lead to (b, t) for t in δ(s, L(b)) only (_explore): look them up
            # instead of scanning every successor of p (2.2x faster re-costing in office's product)
            if letter is None:
                cand = [q for q in adj if q[0] == b]
            else:
                cand = [(b, t) for t in self._succ[s][letter]]
            for q in cand:
                if q not in adj:
                    continue
                if weight is None:
                    g.remove_edge(p, q)
                else:
                    adj[q]["weight"] = weight


@dataclass
class Plan:
    """An accepting plan ``prefix · suffix^ω`` in the product (paper eq. (6)).

    Attributes:
        prefix: product states from the initial (current) state to the accepting state, both included.
        suffix: the cycle: product states after the accepting state, ending with it again.
        prefix_cost: cost of the prefix path.
        suffix_cost: cost of one turn of the cycle.
        beta: weight of the suffix in the objective.
        automaton_states, automaton_edges, product_states, product_edges: sizes of what was searched.
        seconds: time to build the product and search it.
    """

    prefix: list[ProductState]
    suffix: list[ProductState]
    prefix_cost: float
    suffix_cost: float
    beta: float
    automaton_states: int = 0
    automaton_edges: int = 0
    product_states: int = 0
    product_edges: int = 0
    seconds: float = 0.0
    ok: bool = field(default=True, init=False)

    @property
    def cost(self) -> float:
        """The objective: prefix cost + β · suffix cost."""
        return self.prefix_cost + self.beta * self.suffix_cost

    @property
    def nav_prefix(self) -> list[NavNode]:
        """The prefix projected on the navigation map (the start node first, when planning from it)."""
        return [p[0] for p in self.prefix]

    @property
    def nav_suffix(self) -> list[NavNode]:
        """The cycle projected on the navigation map."""
        return [p[0] for p in self.suffix]

    def trace(self) -> tuple[list[frozenset], list[frozenset]]:
        """The word ``u · v^ω`` the plan produces: letters of the nodes entered (the first state is not
        read: it is where the robot already is)."""

        def letter(n: NavNode) -> frozenset:
            return frozenset() if n.region == START else frozenset({n.region})

        return [letter(p[0]) for p in self.prefix[1:]], [letter(p[0]) for p in self.suffix]

    def to_dict(self) -> dict:
        """JSON-ready description: prefix and suffix as ``[region, theta]`` lists, costs, sizes, time."""

        def nodes(states: list[ProductState]) -> list:
            return [[p[0].region, round(p[0].theta, 6)] for p in states]

        return {
            "ok": True,
            "prefix": nodes(self.prefix),
            "suffix": nodes(self.suffix),
            "prefix_cost": self.prefix_cost,
            "suffix_cost": self.suffix_cost,
            "beta": self.beta,
            "cost": self.cost,
            "automaton": {"states": self.automaton_states, "edges": self.automaton_edges},
            "product": {"states": self.product_states, "edges": self.product_edges},
            "seconds": self.seconds,
        }


@dataclass
class PlanFailure:
    """Why there is no plan: ``reason`` is ``"unsatisfiable"`` (no word satisfies the task over the
    disjoint-region alphabet) or ``"infeasible"`` (words exist but the map, from the current state,
    realises none)."""

    reason: str
    message: str
    automaton_states: int = 0
    product_states: int = 0
    seconds: float = 0.0
    ok: bool = field(default=False, init=False)

    def to_dict(self) -> dict:
        """JSON-ready description."""
        return {
            "ok": False,
            "reason": self.reason,
            "message": self.message,
            "automaton": {"states": self.automaton_states},
            "product": {"states": self.product_states},
            "seconds": self.seconds,
        }


def nested_dijkstra(
    product: Product, sources: Sequence[ProductState], beta: float = 1.0
) -> tuple[list[ProductState], list[ProductState], float, float] | None:
    """Prefix to, and cycle through, the accepting product state minimising prefix + β · cycle.

    One Dijkstra from the sources gives every prefix cost; then, by increasing prefix cost (stopping as
    soon as a prefix alone costs more than the best plan), one Dijkstra from each accepting state,
    cut off at the remaining budget, gives its cheapest cycle (P_MAS_TG's ``dijkstra_plan_networkX``).

    Args:
        product: the product graph.
        sources: states to start from (the initial or the current product state).
        beta: weight of the cycle (``β ≥ 0``).

    Returns:
        ``(prefix, suffix, prefix_cost, suffix_cost)`` or ``None`` when no accepting cycle is reachable.
    """
    g = product.graph
    sources = [s for s in sources if s in g]
    if not sources:
        return None
    dist, paths = nx.multi_source_dijkstra(g, sources, weight="weight")
    acc = product.automaton.accepting
    best = None
    best_cost = math.inf
    for a in sorted((p for p in dist if p[1] in acc), key=dist.__getitem__):
        d = dist[a]
        if d >= best_cost:
            break
        preds = list(g.predecessors(a))
        if not preds:
            continue
        cutoff = (best_cost - d) / beta if beta > 0 and math.isfinite(best_cost) else None
        cyc_dist, cyc_paths = nx.single_source_dijkstra(g, a, cutoff=cutoff, weight="weight")
        cycle = min(
            ((cyc_dist[p] + g[p][a]["weight"], p) for p in preds if p in cyc_dist),
            key=lambda x: x[0],
            default=None,
        )
        if cycle is None:
            continue
        total = d + beta * cycle[0]
        if total < best_cost:
            last = cycle[1]
            suffix = [a] if last == a else cyc_paths[last][1:] + [a]
            best_cost = total
            best = (paths[a], suffix, d, cycle[0])
    return best


class Planner:
    """Task planning for one robot: NBA, navigation map, product, plans and run-time revision (SPEC §9).

    Args:
        regions: region name → centre ``(x, y)`` (or an object with ``.center``); regions are disjoint.
        task: the LTL task over the region names.
        start: initial pose ``(x, y, θ)``.
        n_orientations: orientations per region (default 8).
        beta: weight of the suffix cost (paper/P_MAS_TG ``β``).
        cost: edge cost; default ``‖g − g′‖ + w|θ − θ′|``.
        w: turning weight of the default cost.

    Raises:
        ValueError: if the task names propositions that are not regions, or is malformed.
    """

    def __init__(
        self,
        regions: Mapping[str, object],
        task: str | Formula,
        start: Sequence[float] = (0.0, 0.0, 0.0),
        n_orientations: int = 8,
        beta: float = 1.0,
        cost: EdgeCost | None = None,
        w: float = 0.2,
    ):
        if not beta >= 0:
            raise ValueError(f"beta must be non-negative, got {beta}")
        t0 = time.perf_counter()
        self.beta = float(beta)
        self.nav = NavigationMap(regions, start, n_orientations, cost, w)
        self.task = as_formula(task)
        self._check_props(self.task)
        self.automaton = translate(self.task, disjoint=True)
        t1 = time.perf_counter()
        #: seconds spent translating the task into its automaton
        self.translate_seconds = t1 - t0
        self.product = Product(self.nav, self.automaton)
        #: seconds spent building the product
        self.product_seconds = time.perf_counter() - t1

    def _check_props(self, f: Formula) -> None:
        unknown = sorted(f.props() - set(self.nav.regions))
        if unknown:
            raise ValueError(
                f"the task names propositions that are no region: {unknown} "
                f"(regions: {sorted(self.nav.regions)})"
            )

    # ---- planning ------------------------------------------------------------------------------------
    def plan(self, state: ProductState | None = None) -> Plan | PlanFailure:
        """The optimal plan from ``state`` (default: the initial product states).

        Returns:
            A :class:`Plan`, or a :class:`PlanFailure` saying whether the task is unsatisfiable or the
            map cannot realise it from there.
        """
        t0 = time.perf_counter()
        sources = self.product.initial
        if state is not None:
            self.product.ensure(state)
            sources = [state]
        aut, g = self.automaton, self.product.graph
        found = nested_dijkstra(self.product, sources, self.beta)
        seconds = time.perf_counter() - t0
        if found is None:
            if aut.is_empty():
                reason = "unsatisfiable"
                message = f"the task {aut.formula} has no satisfying trace when regions are disjoint"
            else:
                reason = "infeasible"
                where = "the start" if state is None else f"node {state[0]}, automaton state {state[1]}"
                message = f"no accepting run of {aut.formula} is reachable on the navigation map from {where}"
            return PlanFailure(reason, message, aut.n_states, g.number_of_nodes(), seconds)
        prefix, suffix, pc, sc = found
        return Plan(
            prefix, suffix, pc, sc, self.beta, aut.n_states, aut.n_edges,
            g.number_of_nodes(), g.number_of_edges(), seconds,
        )

    def replan(self, state: ProductState) -> Plan | PlanFailure:
        """Re-plan from the current product state (after costs changed or an edge became infeasible).

        While a prioritised contingent task (:meth:`add_task`) is still pending in ``state``, the plan
        again serves it first (lexicographic cost), not merely somewhere on the cheapest accepting run.
        """
        aut = self.automaton
        if aut.classes is not None and 0 <= state[1] < aut.n_states and aut.classes[state[1]] == "both":
            self.product.ensure(state)
            return self._plan_first(time.perf_counter(), [state])
        return self.plan(state)

    # ---- revising the map ----------------------------------------------------------------------------
    def set_edge_cost(self, a: str | NavNode, b: str | NavNode, cost: float | None) -> int:
        """Change the cost of the map edges from ``a`` to ``b`` (regions mean all their orientations).

        Args:
            a: source region or node.
            b: target region or node.
            cost: the new cost; ``None`` or ``inf`` marks the edges infeasible (removed).

        Returns:
            The number of map edges changed.

        Raises:
            KeyError: for an unknown region or node.
            ValueError: for a negative cost.
        """
        if cost is not None and math.isinf(cost):
            cost = None
        if cost is not None and cost < 0:
            raise ValueError(f"edge cost must be non-negative, got {cost}")
        changed = 0
        nav = self.nav.graph
        rebuild = False
        for x in self.nav.nodes(a):
            for y in self.nav.nodes(b):
                if y == self.nav.start:
                    continue
                if cost is None:
                    if nav.has_edge(x, y):
                        nav.remove_edge(x, y)
                        changed += 1
                        self.product.update_edge(x, y, None)
                else:
                    rebuild |= not nav.has_edge(x, y)
                    nav.add_edge(x, y, weight=float(cost))
                    changed += 1
                    self.product.update_edge(x, y, float(cost))
        if rebuild:  # a new edge can make new product states reachable
            self.product = Product(self.nav, self.automaton, self.product.initial)
        return changed

    def remove_edge(self, a: str | NavNode, b: str | NavNode) -> int:
        """Mark the map edges from ``a`` to ``b`` infeasible; returns how many were removed."""
        return self.set_edge_cost(a, b, None)

    # ---- contingent tasks ----------------------------------------------------------------------------
    def add_task(self, formula: str | Formula, state: ProductState, first: bool = True) -> Plan | PlanFailure:
        """Add a contingent sub-task as a new conjunct at run time and re-synthesise from ``state``.

        With ``first`` and a co-safety ψ (e.g. ``F u1``), the task is prioritised as in the paper's office
        scenario (§5.1: "the robot must prioritize this task"): the plan first reaches, at least cost, a
        state where ψ is discharged (tracking the progress of the current task on the way), then
        continues with the cheapest plan for the rest of the current task. Otherwise the conjunction is
        planned as a whole (ψ served wherever cheapest).

        Args:
            formula: the new task ψ over region names.
            state: the current product state ``(node, automaton state)``.
            first: prioritise ψ (see above).

        Returns:
            The new plan from the current node. The planner now works on the conjunction, so later
            :meth:`replan` calls take product states of the new plan.
        """
        t0 = time.perf_counter()
        psi = as_formula(formula)
        self._check_props(psi)
        node, s = state
        if not 0 <= s < self.automaton.n_states:
            n = self.automaton.n_states
            raise ValueError(f"automaton state {s} does not exist (the automaton has {n} states)")
        new = translate(psi, disjoint=True)
        combined = serve_first(new, self.automaton, [s]) if first else None
        if combined is None:
            combined = intersect(new, self.automaton, [s])
        self.automaton = combined
        self.product = Product(self.nav, combined, [(node, i) for i in combined.initial])
        if combined.classes is None:
            return self.plan()
        return self._plan_first(t0)

    def _plan_first(self, t0: float, sources: list[ProductState] | None = None) -> Plan | PlanFailure:
        """Lexicographic plan: cheapest discharge of the contingent task, then the best plan after it."""
        g, aut = self.product.graph, self.automaton
        fallback = None if sources is None else sources[0]  # plan() from here when nothing is prioritised
        sources = [p for p in (self.product.initial if sources is None else sources) if p in g]
        if not sources or aut.is_empty():
            return self.plan(fallback)
        dist, paths = nx.multi_source_dijkstra(g, sources, weight="weight")
        entries = [p for p in dist if aut.classes[p[1]] == "rest"]
        if not entries:
            return self.plan(fallback)
        c1 = min(dist[p] for p in entries)
        best: Plan | PlanFailure | None = None
        for e in entries:
            if dist[e] > c1 + 1e-9 * max(1.0, c1):
                continue
            rest = nested_dijkstra(self.product, [e], self.beta)
            if rest is None:
                continue
            prefix, suffix, pc, sc = rest
            plan = Plan(paths[e] + prefix[1:], suffix, dist[e] + pc, sc, self.beta)
            if best is None or plan.cost < best.cost:
                best = plan
        if best is None:
            return self.plan(fallback)
        best.automaton_states, best.automaton_edges = aut.n_states, aut.n_edges
        best.product_states, best.product_edges = g.number_of_nodes(), g.number_of_edges()
        best.seconds = time.perf_counter() - t0
        return best
