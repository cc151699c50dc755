"""`htjax rollout`: the JSON summary keys, the figure, and clear errors."""

import json

from htjax.cli import main
from htjax.cli_rollout import SUMMARY_KEYS


def test_rollout_cli_writes_summary_and_figure(tmp_path, capsys):
    js, png = tmp_path / "r.json", tmp_path / "r.png"
    rc = main(["rollout", "hardware", "--goal", "0.6", "4.6", "1.5708", "--n", "16", "--seed", "2",
               "--steps", "200", "--K", "20", "--alignment", "0.9", "--barrier", "4", "--json", str(js),
               "--out", str(png)])
    assert rc == 0
    summary = json.loads(js.read_text())
    assert tuple(summary) == SUMMARY_KEYS
    assert summary["n"] == 16 and summary["collisions"] == 0
    assert summary["robot_steps_per_s"] > 0
    assert png.stat().st_size > 10_000


def test_rollout_cli_errors(capsys):
    assert main(["rollout", "hardware", "--steps", "0"]) == 2
    assert "--steps must be ≥ 1, got 0" in capsys.readouterr().err
    assert main(["rollout", "hardware", "--goal", "2.6", "2.6", "0"]) == 2
    assert "not in free space" in capsys.readouterr().err
    assert main(["rollout", "hardware", "--K", "6"]) == 2  # hardware has N = 6 trees
    assert "K must exceed the number of trees N=6, got K=6.0" in capsys.readouterr().err
    assert main(["rollout", "hardware", "--alignment", "1.5"]) == 2
    assert "alignment must lie in [0, 1], got alignment=1.5" in capsys.readouterr().err


def test_rollout_cli_runs_office_at_its_rollout_K(tmp_path, capsys):
    """Without --K, ``htjax rollout office`` runs at office.yaml's ``rollout.K`` = 30 with its rollout robot
    (the clearance barrier, α = 0.95) and says so; --K and --barrier win."""
    cases = [([], "K = 30 (the scenario's rollout.K)\n",
              "robot: alignment = 0.95 (the scenario's rollout.robot), barrier_rate = 4 (the scenario's "
              "rollout.robot)\n"),
             (["--K", "7", "--barrier", "0"], "K = 7\n",
              "robot: alignment = 0.95 (the scenario's rollout.robot), barrier_rate = 0\n")]
    for extra, said_k, said_robot in cases:
        js = tmp_path / "o.json"
        rc = main(["rollout", "office", "--n", "16", "--steps", "200", "--json", str(js),
                   "--out", str(tmp_path / "o.png"), *extra])
        err = capsys.readouterr().err
        assert rc == 0 and said_k in err and said_robot in err
        summary = json.loads(js.read_text())
        assert summary["n"] == 16 and summary["collisions"] == 0
