"""The code follows the project's own lint rules (pyproject.toml's [tool.ruff]: line length 110, rule sets
E, F, I, UP, B, NPY) in every tracked Python file and notebook."""

import pathlib
import subprocess

from ruff.__main__ import find_ruff_bin

ROOT = pathlib.Path(__file__).parents[1]


def test_ruff_finds_nothing():
    """``ruff check`` over the repository exits 0 (it reads its settings from pyproject.toml and skips what
    .gitignore ignores, such as CI's virtual environment)."""
    out = subprocess.run([find_ruff_bin(), "check", "--no-cache", "--output-format", "concise", str(ROOT)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout[-5000:] + out.stderr[-2000:]


def test_ruff_would_catch_a_violation(tmp_path):
    """The check can fail: the same settings flag a line longer than 110 characters and an unused import."""
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n\nX = '" + "x" * 120 + "'\n")
    out = subprocess.run([find_ruff_bin(), "check", "--no-cache", "--output-format", "concise",
                          "--config", str(ROOT / "pyproject.toml"), str(bad)], capture_output=True, text=True)
    assert out.returncode == 1 and "E501" in out.stdout and "F401" in out.stdout, out.stdout
