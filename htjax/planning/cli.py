"""CLI verbs of the planning layer: ``htjax ltl`` and ``htjax plan`` (issue 4; SPEC §9).

Neither verb imports jax. Each handler returns the process exit code: 0 on success, 1 when a plan does
not exist (unsatisfiable or infeasible task, with a report), 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def add_parser(sub) -> None:
    """Register the planning verbs on the ``htjax`` sub-parser collection.

    Args:
        sub: the object returned by ``ArgumentParser.add_subparsers()``.
    """
    p = sub.add_parser(
        "ltl",
        help="translate an LTL formula into a Büchi automaton",
        description=(
            "Translate an LTL formula (Spot syntax: ! & | -> <-> xor X F G U R W M, aliases && || [] <> ~) "
            "into a nondeterministic Büchi automaton (LTL2BA construction) and print it."
        ),
        epilog='example: htjax ltl "F((p1 | p2) & F d1) & G(u1 -> F d1)" --format hoa --disjoint',
    )
    p.add_argument("formula", metavar="FORMULA", help="the LTL formula (quote it for the shell)")
    p.add_argument(
        "--format",
        choices=["json", "hoa", "dot"],
        default="json",
        help='output format: json {"aps","states","initial","accepting","edges"} (default), '
        "hoa (Hanoi Omega-Automata v1), dot (Graphviz)",
    )
    p.add_argument(
        "--disjoint",
        action="store_true",
        help="assume at most one proposition holds at a time (disjoint regions): smaller guards/automata",
    )
    p.add_argument("--stats", action="store_true", help="also print sizes and translation time on stderr")
    p.set_defaults(func=run_ltl)

    p = sub.add_parser(
        "plan",
        help="optimal task plan for a scenario (product of navigation map and task automaton)",
        description=(
            "Build the navigation map of a scenario's regions of interest (region x orientation nodes, "
            "cost |g - g'| + w|theta - theta'|), its product with the Büchi automaton of the task, and "
            "the prefix-suffix plan minimising prefix cost + beta * suffix cost (nested Dijkstra). "
            "Prints the automaton and product sizes, the plan and the time taken."
        ),
        epilog='example: htjax plan office --task "F(p1 & F d1) & F u1" --json plan.json',
    )
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="a built-in scenario (office, cluttered, hardware) or a scenario file",
    )
    p.add_argument(
        "--task", metavar="FORMULA", help="LTL task over the region names (default: the scenario's)"
    )
    p.add_argument("--json", metavar="FILE", help="also write the plan and its statistics as JSON to FILE")
    p.add_argument(
        "--orientations", type=int, default=8, metavar="N", help="orientations per region (default 8)"
    )
    p.add_argument("--beta", type=float, default=1.0, help="weight of the suffix cost (default 1)")
    p.add_argument("--w", type=float, default=0.2, help="cost of turning one radian (default 0.2)")
    p.set_defaults(func=run_plan)


def _syntax_error(verb: str, err) -> int:
    print(f"htjax {verb}: error: {err}", file=sys.stderr)
    print(err.caret(), file=sys.stderr)
    return 2


def run_ltl(args: argparse.Namespace) -> int:
    """``htjax ltl``: print the automaton of ``args.formula`` in ``args.format``."""
    from htjax.planning.buchi import translate
    from htjax.planning.ltl_syntax import LTLSyntaxError

    t0 = time.perf_counter()
    try:
        aut = translate(args.formula, disjoint=args.disjoint)
    except LTLSyntaxError as err:
        return _syntax_error("ltl", err)
    seconds = time.perf_counter() - t0
    if args.format == "json":
        print(aut.to_json())
    elif args.format == "hoa":
        print(aut.to_hoa(), end="")
    else:
        print(aut.to_dot(), end="")
    if getattr(args, "stats", False):
        print(
            f"{aut.n_states} states, {aut.n_edges} edges, {len(aut.accepting)} accepting; "
            f"{seconds * 1000:.1f} ms",
            file=sys.stderr,
        )
    return 0


def _fmt_nodes(nodes) -> str:
    return " -> ".join(f"({n.region}, {n.theta:.2f})" for n in nodes)


def run_plan(args: argparse.Namespace) -> int:
    """``htjax plan``: plan the scenario's (or ``--task``) task and print the report."""
    from htjax.planning.ltl_syntax import LTLSyntaxError
    from htjax.planning.product import Planner

    try:
        from htjax.scenario import read_scenario
    except ImportError as err:
        raise ValueError(f"the scenario reader htjax.scenario is not available ({err})") from None
    sc = read_scenario(args.scenario)
    task = args.task if args.task is not None else sc.task
    regions = {name: r.center for name, r in sc.regions.items()}
    t0 = time.perf_counter()
    try:
        planner = Planner(
            regions, task, start=tuple(sc.start), n_orientations=args.orientations, beta=args.beta, w=args.w
        )
    except LTLSyntaxError as err:
        return _syntax_error("plan", err)
    plan = planner.plan()
    total = time.perf_counter() - t0
    aut, nav = planner.automaton, planner.nav
    print(f"task: {task}")
    print(
        f"automaton: {aut.n_states} states, {aut.n_edges} edges (disjoint regions), "
        f"translated in {planner.translate_seconds:.3f} s"
    )
    print(
        f"navigation map: {nav.graph.number_of_nodes()} nodes ({len(nav.regions)} regions x "
        f"{len(nav.thetas)} orientations + start), {nav.graph.number_of_edges()} edges"
    )
    g = planner.product.graph
    print(
        f"product: {g.number_of_nodes()} states, {g.number_of_edges()} edges, "
        f"built in {planner.product_seconds:.3f} s"
    )
    report = {
        "scenario": args.scenario,
        "task": task,
        "automaton": {"states": aut.n_states, "edges": aut.n_edges},
        "navigation_map": {"nodes": nav.graph.number_of_nodes(), "edges": nav.graph.number_of_edges()},
        "product": {"states": g.number_of_nodes(), "edges": g.number_of_edges()},
        "seconds": {
            "translate": planner.translate_seconds,
            "product": planner.product_seconds,
            "search": plan.seconds,
            "total": total,
        },
    }
    if plan.ok:
        print(
            f"plan: cost {plan.cost:.3f} = prefix {plan.prefix_cost:.3f} + {plan.beta:g} x suffix "
            f"{plan.suffix_cost:.3f}"
        )
        print(f"  prefix: {_fmt_nodes(plan.nav_prefix)}")
        print(f"  suffix: {_fmt_nodes(plan.nav_suffix)} (repeated)")
        report["plan"] = plan.to_dict()
    else:
        print(f"no plan ({plan.reason}): {plan.message}")
        report["plan"] = plan.to_dict()
    print(f"time: {total:.3f} s (search {plan.seconds:.3f} s)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2, default=str)
    return 0 if plan.ok else 1
