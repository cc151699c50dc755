"""The CLI: --help for every verb, `htjax field` writes a figure and an .npz with the documented keys."""

import subprocess
import sys

import numpy as np
import pytest

from htjax.cli import build_parser, main


def test_help_for_every_verb(capsys):
    parser = build_parser()
    verbs = parser._subparsers._group_actions[0].choices
    assert {"field", "scenarios", "ltl", "plan"} <= set(verbs)
    for verb in verbs:
        with pytest.raises(SystemExit) as e:
            main([verb, "--help"])
        assert e.value.code == 0
    out = subprocess.run([sys.executable, "-m", "htjax", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "field" in out.stdout


def test_field_writes_figure_and_npz(tmp_path, capsys):
    png, npz = tmp_path / "f.png", tmp_path / "f.npz"
    rc = main(["field", "hardware", "--resolution", "0.1", "--out", str(png), "--npz", str(npz)])
    assert rc == 0
    assert "points/s" in capsys.readouterr().out
    assert png.stat().st_size > 10_000
    d = np.load(npz)
    assert d["phi"].shape == (d["y"].size, d["x"].size) and d["grad"].shape == d["phi"].shape + (2,)
    free = d["free"]
    assert np.all(np.isfinite(d["phi"][free])) and np.all(np.isnan(d["phi"][~free]))


def test_field_probes_the_roots_for_its_goal(tmp_path, capsys):
    """`htjax field --probe-roots` builds the world with the roots htjax.probe_roots picks for the goal."""
    import json

    import htjax

    js = tmp_path / "f.json"
    rc = main(["field", "hardware", "--resolution", "0.2", "--out", str(tmp_path / "f.png"),
               "--json", str(js), "--probe-roots"])
    assert rc == 0 and "probe roots (" in capsys.readouterr().out
    sc = htjax.load_scenario("hardware")
    goal = next(iter(sc.regions.values())).center
    probe = htjax.probe_roots(sc.workspace, sc.obstacles, sc.robot_radius, goals=[goal], **sc.params)
    assert len(probe.rates) >= 2 and json.loads(js.read_text())["roots"] == probe.roots


def test_user_errors_are_one_line(capsys):
    assert main(["field", "nope"]) == 2
    err = capsys.readouterr().err
    assert "no built-in scenario 'nope'" in err and "Traceback" not in err
    assert main(["field", "hardware", "--goal", "2.6", "2.6", "0"]) == 2
    assert "not in free space" in capsys.readouterr().err


@pytest.mark.parametrize("verb", [["field", "hardware"], ["rollout", "hardware"], ["run", "hardware"],
                                  ["sense", "hardware", "--pose", "0.6", "0.6", "0"], ["plan", "hardware"]])
def test_output_paths_are_checked_before_any_work(tmp_path, capsys, verb):
    """An output file in a folder that does not exist, or a folder given as the file, is refused at once
    (htjax field computed its grid and wrote its figure before failing on its --npz), by every verb."""
    flag = "--npz" if verb[0] == "field" else "--json"
    assert main(verb + [flag, str(tmp_path / "missing" / "x.out")]) == 2
    err = capsys.readouterr()
    assert f"{flag} " in err.err and "no folder" in err.err and err.out == ""
    assert main(verb + ["--json" if verb[0] == "field" else flag, str(tmp_path)]) == 2
    assert "is a folder; give a file name" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_goal_pose_defaults_to_the_first_region(tmp_path, capsys):
    """The verbs' goal (htjax.cli.goal_pose): --goal when given, else the scenario's first region; a scenario
    without regions asks for --goal (one line from the CLI, exit 2)."""
    import htjax
    from htjax.cli import goal_pose

    sc = htjax.load_scenario("office")
    p1 = sc.regions["p1"]
    assert goal_pose(sc, None) == (p1.center[0], p1.center[1], p1.theta)
    assert goal_pose(sc, [1, 2, 3]) == (1.0, 2.0, 3.0)
    bare = tmp_path / "bare.yaml"
    bare.write_text("name: bare\nworkspace: {center: [1, 1], size: [2, 2]}\nstart: [0.5, 0.5, 0.0]\n")
    for verb in ("field", "rollout"):
        assert main([verb, str(bare), "--out", str(tmp_path / "x.png")]) == 2
        assert "scenario bare has no regions: give --goal X Y THETA" in capsys.readouterr().err


def test_the_jax_verbs_keep_compiled_programs_on_disk(tmp_path):
    """`htjax field` (any JAX verb) fills $HTJAX_CACHE_DIR with compiled programs; empty disables it."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    cache = tmp_path / "cache"
    args = [sys.executable, "-m", "htjax", "field", "hardware", "--resolution", "0.2",
            "--out", str(tmp_path / "f.png")]
    out = subprocess.run(args, capture_output=True, text=True, env=dict(env, HTJAX_CACHE_DIR=str(cache)))
    assert out.returncode == 0, out.stderr
    assert any(cache.iterdir()), "no compiled program was cached"
    code = "from htjax._config import enable_persistent_cache as e; print(e())"
    off = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=dict(env, HTJAX_CACHE_DIR=""))
    assert off.stdout.strip() == "None"
