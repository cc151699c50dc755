"""The planning layer is plain Python + NumPy + networkx: none of its modules imports jax."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import htjax.planning

PLANNING = pathlib.Path(htjax.planning.__file__).parent


def test_planning_modules_do_not_import_jax():
    # Load htjax.planning.* under a bare stand-in for the parent package, so that only the planning
    # modules' own imports count (htjax/__init__.py itself belongs to the engine and may import jax).
    code = f"""
import importlib, pkgutil, sys, types
pkg = types.ModuleType("htjax"); pkg.__path__ = [{str(PLANNING.parent)!r}]
sys.modules["htjax"] = pkg
import htjax.planning
for m in pkgutil.iter_modules(htjax.planning.__path__):
    importlib.import_module("htjax.planning." + m.name)
bad = sorted(k for k in sys.modules if k == "jax" or k.startswith("jax."))
assert not bad, bad
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
