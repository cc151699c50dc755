"""Navigation map × NBA product and nested-Dijkstra plans (SPEC §9; paper §4.1.1)."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from htjax.planning.ltl_eval import satisfies
from htjax.planning.product import START, NavigationMap, NavNode, Planner, angle_difference

#: Region layouts of our own, shaped like the three built-in scenarios (disjoint regions).
OFFICE = {
    "p1": (1.0, 4.0), "p2": (5.0, 4.5), "d1": (0.5, 0.5),
    "d2": (3.0, 0.8), "d3": (6.0, 1.0), "u1": (3.0, 3.0),
}
CLUTTERED = {"d1": (1.0, 1.0), "d2": (5.0, 1.0), "d3": (5.0, 5.0), "d4": (1.0, 5.0)}
HARDWARE = {"p1": (0.0, 2.0), "d1": (2.0, 0.0), "d2": (2.5, 2.0), "d3": (2.0, 4.0)}
TASKS = {
    "office": ("F((p1 | p2) & F d1) & F((p1 | p2) & F d2) & F((p1 | p2) & F d3)", OFFICE, (3.0, 2.0, 0.0)),
    "cluttered": ("G F d1 & G F d2 & G F d3 & G F d4", CLUTTERED, (3.0, 3.0, math.pi / 2)),
    "hardware": ("F(p1 & F d1) & F(p1 & F d2) & F(p1 & F d3)", HARDWARE, (1.0, 1.0, 0.0)),
}


def _path_cost(nav: NavigationMap, nodes: list[NavNode]) -> float:
    return sum(nav.graph[a][b]["weight"] for a, b in itertools.pairwise(nodes))


def _check_plan(planner: Planner, plan, formula: str) -> None:
    """The plan is a lasso of the map, its costs add up, and its trace satisfies the formula."""
    assert plan.ok
    nav = planner.nav
    pre, suf = plan.nav_prefix, plan.nav_suffix
    assert suf[-1] == pre[-1]
    for a, b in itertools.pairwise(pre + suf):
        assert nav.graph.has_edge(a, b), (a, b)
    assert plan.prefix_cost == pytest.approx(_path_cost(nav, pre))
    assert plan.suffix_cost == pytest.approx(_path_cost(nav, [pre[-1]] + suf))
    u, v = plan.trace()
    assert satisfies(formula, u, v)


@pytest.mark.parametrize("name", sorted(TASKS))
def test_builtin_tasks_give_satisfying_plans(name):
    formula, regions, start = TASKS[name]
    planner = Planner(regions, formula, start=start)
    plan = planner.plan()
    _check_plan(planner, plan, formula)
    assert plan.nav_prefix[0] == NavNode(START, start[2])
    assert plan.product_states > 0 and plan.product_edges > 0
    if name == "cluttered":  # recurrence: the cycle visits every region
        assert {n.region for n in plan.nav_suffix} == set(regions)


def _brute_force(planner: Planner, formula: str, max_len: int) -> float:
    """Cheapest plan of the form of paper eq. (6), by enumeration: a map path start → x_1 … x_k and a
    cycle x_k → y_1 … y_j = x_k (k + j ≤ max_len) such that some run of the automaton is at an accepting
    state s after x and returns to s after the cycle; cost c(x) + β·c(cycle). Every improving lasso's
    word is also checked with the independent evaluator."""
    nav, aut, beta = planner.nav, planner.automaton, planner.beta
    g = nav.graph
    letter = {n: aut.alphabet.letter([n.region]) for n in g if n != nav.start}

    def run(states: set[int], path: list[NavNode]) -> set[int]:
        for n in path:
            states = {t for s in states for t in aut.successors(s, letter[n])}
        return states

    nodes = [n for n in g if n != nav.start]
    best = math.inf
    for k in range(1, max_len):
        for xs in itertools.product(nodes, repeat=k):
            path = [nav.start, *xs]
            if not all(g.has_edge(a, b) for a, b in itertools.pairwise(path)):
                continue
            pc = _path_cost(nav, path)
            if pc >= best:
                continue
            ends = run(set(aut.initial), list(xs)) & aut.accepting
            for j in range(1, max_len - k + 1):
                for ys in itertools.product(nodes, repeat=j - 1):
                    cyc = [xs[-1], *ys, xs[-1]]
                    if not all(g.has_edge(a, b) for a, b in itertools.pairwise(cyc)):
                        continue
                    total = pc + beta * _path_cost(nav, cyc)
                    if total < best and any(s in run({s}, cyc[1:]) for s in ends):
                        assert satisfies(formula, [{n.region} for n in xs], [{n.region} for n in cyc[1:]])
                        best = total
    return best


SMALL_TASKS = [
    "F a",
    "F(a & F b)",
    "G F a & G F b",
    "G(a -> F b) & F a",
    "F a & F b & F c",
    "!b U a",
    "G F c & G !a",
    "F(a & X b)",
    "G F(a & F c)",
    "F b & G(b -> X a)",
]


@settings(max_examples=60, deadline=None)
@given(
    formula=st.sampled_from(SMALL_TASKS),
    xy=st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=3, max_size=3, unique=True),
    beta=st.sampled_from([0.0, 0.5, 1.0, 3.0]),
    n_orientations=st.sampled_from([1, 2]),
)
def test_plan_cost_equals_brute_force(formula, xy, beta, n_orientations):
    regions = {"a": xy[0], "b": xy[1], "c": xy[2]}
    if n_orientations == 2 and "c" not in formula:
        del regions["c"]  # keep the enumeration small: 2 regions x 2 orientations
    planner = Planner(
        regions, formula, start=(3.0, 3.0, 0.5), n_orientations=n_orientations, beta=beta, w=0.3
    )
    max_len = 6 if len(planner.nav.graph) <= 5 else 5
    plan = planner.plan()
    _check_plan(planner, plan, formula)
    assert len(plan.prefix) - 1 + len(plan.suffix) <= max_len  # the optimum lies within the bound
    assert plan.cost == pytest.approx(_brute_force(planner, formula, max_len))


def test_default_cost_is_distance_plus_weighted_turn():
    nav = NavigationMap({"a": (0.0, 0.0), "b": (3.0, 4.0)}, start=(0.0, 0.0, 0.0), n_orientations=4, w=0.5)
    a0, b1 = NavNode("a", 0.0), NavNode("b", math.pi / 2)
    assert nav.graph[a0][b1]["weight"] == pytest.approx(5.0 + 0.5 * math.pi / 2)
    b3 = NavNode("b", 3 * math.pi / 2)
    assert nav.graph[a0][b3]["weight"] == pytest.approx(5.0 + 0.5 * math.pi / 2)  # wrapped angle
    assert nav.graph[a0][a0]["weight"] == 0.0
    assert not any(v == nav.start for _, v in nav.graph.edges)
    assert angle_difference(0.1, 2 * math.pi - 0.1) == pytest.approx(0.2)


def test_pluggable_cost_and_infeasible_pairs():
    def cost(p, q):  # forbid going straight from a to c
        if (p[0], q[0]) == (0.0, 2.0):
            return None
        return abs(q[0] - p[0])

    regions = {"a": (0.0, 0.0), "b": (1.0, 0.0), "c": (2.0, 0.0)}
    planner = Planner(regions, "F(a & X c)", start=(0.0, 0.0, 0.0), n_orientations=1, cost=cost)
    plan = planner.plan()
    assert not plan.ok and plan.reason == "infeasible"
    plan = Planner(regions, "F(a & F c)", start=(0.0, 0.0, 0.0), n_orientations=1, cost=cost).plan()
    assert [n.region for n in plan.nav_prefix] == [START, "a", "b", "c"]


def test_unsatisfiable_and_unknown_propositions_are_reported():
    regions = {"a": (0.0, 0.0), "b": (1.0, 0.0)}
    plan = Planner(regions, "F(a & b)").plan()  # regions are disjoint: never both
    assert not plan.ok and plan.reason == "unsatisfiable" and "no satisfying trace" in plan.message
    plan = Planner(regions, "G a & F b").plan()
    assert plan.reason == "unsatisfiable"
    with pytest.raises(ValueError, match=r"no region: \['z'\]"):
        Planner(regions, "F z")
    with pytest.raises(ValueError, match="column"):
        Planner(regions, "F (a &")
    with pytest.raises(ValueError, match="at least one region"):
        NavigationMap({})


def _executed(plan, k: int) -> list[frozenset]:
    """Letters read while executing the first k steps of a plan's prefix."""
    return plan.trace()[0][:k]


def test_replan_after_edge_removed():
    formula, regions, start = TASKS["office"]
    planner = Planner(regions, formula, start=start)
    plan = planner.plan()
    k = 1  # the robot has reached the first region of the plan
    here, nxt = plan.prefix[k], plan.nav_prefix[k + 1]
    removed = planner.remove_edge(here[0].region, nxt.region)
    assert removed == len(planner.nav.thetas) ** 2
    new = planner.replan(here)
    assert new.ok and new.prefix[0] == here
    steps = new.nav_prefix + new.nav_suffix
    assert all(not (a.region == here[0].region and b.region == nxt.region)
               for a, b in itertools.pairwise(steps))
    u, v = new.trace()
    assert satisfies(formula, _executed(plan, k) + u, v)  # what was done plus the new plan
    remaining = plan.cost - _path_cost(planner.nav, plan.nav_prefix[: k + 1])
    assert new.cost >= remaining - 1e-9  # removing an edge cannot make things cheaper

    # in-place revision of the product equals a product built from scratch on the revised map
    def cost(p, q, base=planner.nav.cost):
        blocked = (p[:2], q[:2]) == (regions[here[0].region], regions[nxt.region])
        return None if blocked else base(p, q)

    fresh = Planner(regions, formula, start=start, cost=cost)
    assert planner.plan().cost == pytest.approx(fresh.plan().cost)


def test_replan_after_cost_change():
    formula, regions, start = TASKS["cluttered"]
    planner = Planner(regions, formula, start=start)
    plan = planner.plan()
    a, b = plan.nav_suffix[0].region, plan.nav_suffix[1].region
    planner.set_edge_cost(a, b, 100.0)
    state = plan.suffix[0]
    new = planner.replan(state)
    steps = new.nav_prefix + new.nav_suffix
    assert all((x.region, y.region) != (a, b) for x, y in itertools.pairwise(steps))
    u, v = new.trace()
    assert satisfies(formula, plan.trace()[0] + plan.trace()[1][:1] + u, v)


def test_revised_product_equals_the_product_of_the_revised_map():
    """set_edge_cost rewrites the product's edges in place (Product.update_edge looks them up through δ):
    after re-costs and removals, every edge among the states a fresh product of the revised map reaches is
    there, with the fresh product's weight, and no other."""
    from htjax.planning.product import Product

    formula, regions, start = TASKS["office"]
    planner = Planner(regions, formula, start=start)
    old = planner.product.graph.number_of_edges()
    changes = [("p1", "d1", 7.5), ("d2", "p2", None), ("u1", "d3", 0.25), (planner.nav.start, "p2", 3.0),
               ("d1", "p1", None), ("p1", "d1", 1.5)]
    for a, b, c in changes:
        assert planner.set_edge_cost(a, b, c) > 0
    g = planner.product.graph
    assert g.number_of_edges() < old  # removals happened in place (no rebuild: every edge set existed)
    fresh = Product(planner.nav, planner.automaton, planner.product.initial).graph
    sub = g.subgraph(fresh.nodes)
    assert set(sub.edges) == set(fresh.edges)
    assert all(sub[p][q]["weight"] == w for p, q, w in fresh.edges(data="weight"))
    assert any(w == 1.5 for *_, w in fresh.edges(data="weight"))


def test_edge_removal_can_make_the_task_infeasible():
    regions = {"a": (0.0, 0.0), "b": (1.0, 0.0)}
    planner = Planner(regions, "G F a & G F b", n_orientations=1)
    assert planner.plan().ok
    planner.remove_edge("a", "b")
    failure = planner.plan()
    assert not failure.ok and failure.reason == "infeasible"
    assert "no accepting run" in failure.message
    planner.set_edge_cost("a", "b", 1.0)  # feasible again: the product is rebuilt
    assert planner.plan().ok


@pytest.mark.parametrize("first", [True, False])
def test_contingent_task_is_added_as_a_conjunct(first):
    formula, regions, start = TASKS["office"]
    planner = Planner(regions, formula, start=start)
    plan = planner.plan()
    k = 2
    here = plan.prefix[k]
    new = planner.add_task("F u1", here, first=first)
    assert new.ok and new.prefix[0][0] == here[0]
    u, v = new.trace()
    word_u = _executed(plan, k) + u
    assert satisfies(formula, word_u, v)
    assert satisfies("F u1", u, v)  # served after the request
    if first:  # prioritised: u1 is the next region visited
        assert new.nav_prefix[1].region == "u1"
    # the planner now carries the conjunction: re-planning keeps serving both
    again = planner.replan(new.prefix[1])
    u2, v2 = again.trace()
    assert satisfies(formula, word_u[: k + 1] + u2, v2)
    if first:
        # re-planning before u1 was served (costs changed on the way) still serves it first, even when the
        # cheapest accepting run would now put it last
        for reg in planner.nav.regions:
            if reg != "u1":
                planner.set_edge_cost(here[0], reg, 0.01)
                planner.set_edge_cost(reg, "u1", 1e3)  # no detour makes u1 cheaper to reach
        still = planner.replan(new.prefix[0])
        assert still.ok and still.nav_prefix[1].region == "u1", still.nav_prefix


def test_contingent_recurrence_uses_the_intersection():
    formula, regions, start = TASKS["hardware"]
    planner = Planner(regions, formula, start=start)
    plan = planner.plan()
    new = planner.add_task("G F d1", plan.prefix[1], first=True)  # not co-safety: no "first" phase
    u, v = new.trace()
    assert satisfies(formula, _executed(plan, 1) + u, v)
    assert satisfies("G F d1", u, v)
    assert any(n.region == "d1" for n in new.nav_suffix)
