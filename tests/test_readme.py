"""The README is what a newcomer runs first: its Python tour runs as written, and its two set-up commands are
the ones CI runs (.ci/run)."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_the_readme_has_exactly_two_set_up_commands_and_ci_runs_the_test_one():
    """The set-up section names two commands (install + main job, install + tests), and .ci/run runs the
    second one."""
    setup = README.split("## Set-up", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"^    (pip install .+)$", setup, re.M)
    assert commands == ["pip install -e . && htjax run office",
                        'pip install -e ".[dev]" && python -m pytest -q']
    assert commands[1] in (ROOT / ".ci" / "run").read_text()


@pytest.mark.slow
def test_the_readme_python_tour_runs_as_written(tmp_path, monkeypatch):
    """Every ```python block of the README runs top to bottom, unchanged (its `res.metrics.reached` raised
    AttributeError until 2026-12-25: metrics are a dict). About 2 min on two cores, most of it compiling
    (htjax.tune's differentiable rollouts alone ~55 s)."""
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks, "no python block in the README"
    monkeypatch.chdir(tmp_path)  # whatever it writes lands here
    for k, src in enumerate(blocks):
        namespace: dict = {"__name__": f"readme_block_{k}"}
        exec(compile(src, f"README.md python block {k}", "exec"), namespace)
    import numpy as np

    import htjax

    ns = namespace
    # what its comments promise: the attributes they name, and the incremental field equal to φ from scratch
    assert ns["phi"].shape == (1000,) and ns["grad"].shape == (1000, 2) and ns["ups"].shape == (1000, 2)
    assert len(ns["probe"].roots) == len(ns["probe"].default) and ns["probe"].rates
    assert ns["tuned"].params_after and len(ns["tuned"].history) > 0
    assert ns["path"].poses.shape[1] == 3 and np.isfinite(ns["path"].cost)
    assert set(ns["res"].metrics) >= {"reached", "path_length", "min_clearance"}
    f, q = ns["f"], ns["q"]
    scratch = htjax.potential(f.world, (0.5, 0.5), q)
    np.testing.assert_allclose(np.asarray(f.phi), np.asarray(scratch), atol=1e-9)
