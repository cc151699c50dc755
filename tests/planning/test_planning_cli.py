"""The ``htjax ltl`` and ``htjax plan`` verbs, driven through their own argparse registration."""

from __future__ import annotations

import argparse
import json
import math
import types

import pytest

from htjax.planning import cli
from htjax.planning.ltl_eval import satisfies


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="htjax")
    sub = parser.add_subparsers(dest="verb")
    cli.add_parser(sub)
    args = parser.parse_args(argv)
    return args.func(args)


def test_ltl_json(capsys):
    assert _run(["ltl", "F(p1 & F d1)"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) == {"aps", "states", "initial", "accepting", "edges"} and len(d["states"]) == 3


@pytest.mark.parametrize("fmt, head", [("hoa", "HOA: v1"), ("dot", "digraph")])
def test_ltl_other_formats(capsys, fmt, head):
    assert _run(["ltl", "G(u1 -> F d1)", "--format", fmt, "--disjoint", "--stats"]) == 0
    out = capsys.readouterr()
    assert out.out.startswith(head)
    assert "2 states" in out.err


def test_ltl_syntax_error_names_the_column(capsys):
    assert _run(["ltl", "F(p1 & )"]) == 2
    err = capsys.readouterr().err
    assert "column 8" in err and "^" in err


def test_help_texts_exist():
    parser = argparse.ArgumentParser(prog="htjax")
    sub = parser.add_subparsers(dest="verb")
    cli.add_parser(sub)
    for verb in ("ltl", "plan"):
        text = sub.choices[verb].format_help()
        assert "example:" in text and len(text) > 300


def test_plan_with_a_stub_scenario(monkeypatch, tmp_path, capsys):
    region = types.SimpleNamespace
    sc = types.SimpleNamespace(
        regions={"p1": region(center=(0.0, 2.0), radius=0.3, theta=0.0),
                 "d1": region(center=(2.0, 0.0), radius=0.3, theta=0.0)},
        task="F(p1 & F d1)",
        start=(1.0, 1.0, 0.0),
    )
    fake = types.ModuleType("htjax.scenario")
    fake.read_scenario = lambda name: sc
    monkeypatch.setitem(__import__("sys").modules, "htjax.scenario", fake)
    out_file = tmp_path / "plan.json"
    assert _run(["plan", "stub", "--json", str(out_file), "--orientations", "4"]) == 0
    text = capsys.readouterr().out
    assert "automaton: 3 states" in text and "product:" in text and "prefix:" in text
    report = json.loads(out_file.read_text())
    plan = report["plan"]
    assert plan["ok"] and [r for r, _ in plan["prefix"]] == ["_start", "p1", "d1"]
    assert math.isclose(plan["cost"], plan["prefix_cost"] + plan["beta"] * plan["suffix_cost"])
    assert _run(["plan", "stub", "--task", "F(p1 & d1)"]) == 1  # unsatisfiable: a report, exit 1
    assert "no plan (unsatisfiable)" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["office", "cluttered", "hardware"])
def test_plan_builtin_scenarios(name, tmp_path):
    scenario = pytest.importorskip("htjax.scenario")
    try:
        sc = scenario.read_scenario(name)
    except FileNotFoundError:
        pytest.skip(f"no built-in scenario {name!r} yet")
    out_file = tmp_path / "plan.json"
    assert _run(["plan", name, "--json", str(out_file)]) == 0
    plan = json.loads(out_file.read_text())["plan"]
    u = [{r} for r, _ in plan["prefix"][1:]]
    v = [{r} for r, _ in plan["suffix"]]
    assert satisfies(sc.task, u, v)
