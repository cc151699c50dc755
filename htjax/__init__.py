"""htjax: harmonic trees in JAX — navigation functions, oriented fields and LTL task planning.

The JAX API is loaded lazily, so the planning layer (``htjax.planning``) and the scenario reader can
be used without importing jax. Any JAX module of htjax turns on float64 (``jax_enable_x64``) before
creating an array: navigation functions multiply many small β values and break in float32.
"""

import importlib

__version__ = "0.1.0"

_API = {
    "Squircle": "htjax.shapes",
    "World": "htjax.world",
    "potential": "htjax.api",
    "gradient": "htjax.api",
    "potential_and_gradient": "htjax.api",
    "is_free": "htjax.api",
    "to_model_space": "htjax.api",
    "oriented_field": "htjax.oriented",
    "oriented_jacobian": "htjax.oriented",
    "Robot": "htjax.controller",
    "make_robot": "htjax.controller",
    "rollout": "htjax.rollouts",
    "tune": "htjax.tuning",
    "RolloutResult": "htjax.rollouts",
    "build_harmonic_trees": "htjax.harmonic_trees",
    "execute_paths": "htjax.harmonic_trees",
    "Region": "htjax.scenario",
    "Scenario": "htjax.scenario",
    "load_scenario": "htjax.scenario",
    "read_scenario": "htjax.scenario",
    "list_scenarios": "htjax.scenario",
    "scan": "htjax.lidar",
    "Scan": "htjax.lidar",
    "perceive": "htjax.estimation",
    "Mapper": "htjax.estimation",
    "IncrementalField": "htjax.incremental",
    "probe_roots": "htjax.rooting",
}

__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'htjax' has no attribute {name!r}")


def __dir__():
    return __all__ + ["__version__"]
