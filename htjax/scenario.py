"""Scenario files: a world, a start pose, named regions and an LTL task (YAML; no jax needed to read).

Format (every field is checked, errors name the field and the value)::

    name: office                       # optional, default: the file name
    description: free text             # optional
    workspace: {center: [3.5, 2.0], size: [7.0, 4.0], theta: 0.0, s: 0.99}
    robot_radius: 0.1                  # [m], ≥ 0; obstacles are inflated, the workspace deflated
    start: [3.2, 0.4, 3.14159]         # x [m], y [m], heading [rad]; must be free
    obstacles:                         # squircles; overlaps form trees, boundary-crossers are walls
      - {center: [2.56, 1.35], size: [0.5, 1.2], theta: 0.0, s: 0.99}
                                       # no overlap cycles, and one boundary-crosser per group: an L corner
                                       # is a wall and a piece inside that hangs from it (errors name a cycle)
    regions:                           # name -> disk; the centre must be free with clearance ≥ radius
      p1: {center: [0.5, 0.6], radius: 0.2, theta: 0.0}   # theta: default goal heading [rad]
    task: "F(p1 & F d1)"               # LTL over region names (optional)
    params: {lambda: 10, xi: [0.1, 0.1, 0.2], delta: 0.1, K: 7, mu: 1.0, capacity: 30}  # optional; also
                                       # E, rho0_factor, recentre: true|false (World.build's arguments)
    rollout: {K: 30, robot: {alignment: 0.95, barrier_rate: 4}}  # optional: for single-potential rollouts,
                                       # params overrides and robot settings (htjax.make_robot's arguments)
    events:                            # optional: contingent tasks requested during a mission (htjax run)
      - {time: 78.6, task: "F u1"}     # at 78.6 s of simulated time, serve "F u1" first

Region names are LTL propositions: ``[a-z][a-z0-9_]*``. Built-in scenarios: ``htjax scenarios``.
"""

import dataclasses
import math
import re
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from htjax.shapes import Squircle, beta_np

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
# htjax.controller.make_robot's arguments (a test keeps the two in step; reading a file needs no jax)
_ROBOT = ("k_v", "k_w", "v_max", "w_max", "eta_s", "k_s", "eps", "alignment", "ff_max", "guard",
          "barrier_rate", "barrier_margin")
_PARAMS = {"lambda": "lam", "xi": "xi", "delta": "delta", "K": "K", "mu": "mu", "capacity": "capacity",
           "E": "E", "rho0_factor": "rho0_factor", "recentre": "recentre"}


@dataclasses.dataclass(frozen=True)
class Region:
    """A task region: a disk with a default goal heading."""

    name: str
    center: tuple[float, float]
    radius: float
    theta: float = 0.0


@dataclasses.dataclass(frozen=True)
class Event:
    """A contingent task requested at a simulated time during a mission (paper §5.1: u1 at 78.6 s)."""

    time: float
    task: str


@dataclasses.dataclass
class Scenario:
    """A validated scenario. ``.world`` is built on first use (that imports jax)."""

    name: str
    description: str
    workspace: Squircle
    obstacles: list[Squircle]
    robot_radius: float
    start: tuple[float, float, float]
    regions: dict[str, Region]
    task: str
    params: dict
    events: tuple[Event, ...] = ()
    source: str = ""
    rollout_params: dict = dataclasses.field(default_factory=dict)
    rollout_robot_params: dict = dataclasses.field(default_factory=dict)
    _world: object = dataclasses.field(default=None, repr=False)
    _rollout_world: object = dataclasses.field(default=None, repr=False)

    @property
    def world(self):
        """The :class:`htjax.World` of this scenario (built once, then cached)."""
        if self._world is None:
            self._world = self.build_world()
        return self._world

    def build_world(self, **overrides):
        """A new :class:`htjax.World` of this scenario with ``overrides`` of its ``params`` (e.g. ``K=50``,
        ``capacity=32``); the keyword arguments of :meth:`htjax.World.build`."""
        import jax

        from htjax.world import World

        # concrete even when first used inside a jit trace (the cached world would hold leaked tracers)
        with jax.ensure_compile_time_eval():
            return World.build(self.workspace, self.obstacles, self.robot_radius,
                               **{**self.params, **overrides})

    @property
    def rollout_world(self):
        """The world of single-potential rollouts (``htjax rollout``): :attr:`world` with the file's
        ``rollout`` overrides of ``params`` (built once; :attr:`world` itself where there are none).

        They exist because one potential serves a whole walled world badly at the mission's K = N + 1:
        office's rollouts to its six regions reach 7–100% of 256 starts at K = 7, 92–100% at K = 30
        (office.yaml; cluttered.yaml sets K = 20), while missions, which follow short tree segments, are
        slower at a larger K (:func:`htjax.world.default_K`).
        The overrides change values only, so the rollout kernels are not compiled again."""
        if not self.rollout_params:
            return self.world
        if self._rollout_world is None:
            try:
                self._rollout_world = self.build_world(**self.rollout_params)
            except ValueError as err:
                raise ValueError(f"{self.name}: rollout={self.rollout_params}: {err}") from None
        return self._rollout_world

    @property
    def rollout_robot(self):
        """The robot of single-potential rollouts (``htjax rollout``): :func:`htjax.make_robot` with the
        file's ``rollout.robot`` settings (its defaults where there are none). office sets the clearance
        barrier and α = 0.95, with which its rollouts reach every region from 100% of 256 starts
        (office.yaml); missions keep the defaults (their segments are short, see :mod:`htjax.controller`)."""
        from htjax.controller import make_robot

        try:
            return make_robot(**self.rollout_robot_params)
        except ValueError as err:
            raise ValueError(f"{self.name}: rollout.robot={self.rollout_robot_params}: {err}") from None


def builtin_dir() -> Path:
    """Folder of the built-in scenario files."""
    return Path(str(resources.files("htjax") / "scenarios"))


def list_scenarios() -> dict[str, str]:
    """Built-in scenario names and their descriptions."""
    out = {}
    for p in sorted(builtin_dir().glob("*.yaml")):
        with open(p) as f:
            out[p.stem] = str(yaml.safe_load(f).get("description", ""))
    return out


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name (``office``, ``cluttered``, ``hardware``) or a YAML file by path.

    Raises:
        FileNotFoundError: no such built-in and no such file.
        ValueError: a field is missing or invalid (the message names it and its value).
    """
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        cand = builtin_dir() / f"{name_or_path}.yaml"
        if not cand.exists():
            raise FileNotFoundError(
                f"no built-in scenario {str(name_or_path)!r} (built-ins: {', '.join(list_scenarios())}) "
                "and no such file"
            )
        p = cand
    if not p.exists():
        raise FileNotFoundError(f"scenario file {str(p)!r} does not exist")
    if not p.is_file():
        raise ValueError(f"scenario {str(p)!r} is not a file (a YAML scenario file or a built-in's name)")
    try:
        with open(p) as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as err:
        raise ValueError(f"{p}: not valid YAML: {err}") from None
    return parse_scenario(data, default_name=p.stem, source=str(p))


read_scenario = load_scenario


def _num(path: str, v, lo=None, lo_open=False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float | str):
        raise ValueError(f"{path} must be a number, got {path}={v!r}")
    try:
        f = float(v)
    except ValueError:
        raise ValueError(f"{path} must be a number, got {path}={v!r}") from None
    if not math.isfinite(f):
        raise ValueError(f"{path} must be finite, got {path}={v!r}")
    if lo is not None and (f <= lo if lo_open else f < lo):
        raise ValueError(f"{path} must be {'>' if lo_open else '≥'} {lo}, got {path}={v!r}")
    return f


def _vec(path: str, v, n: int) -> tuple[float, ...]:
    if not isinstance(v, list | tuple) or len(v) != n:
        raise ValueError(f"{path} must be a list of {n} numbers, got {path}={v!r}")
    return tuple(_num(f"{path}[{k}]", x) for k, x in enumerate(v))


def _squircle(path: str, d) -> Squircle:
    if not isinstance(d, dict):
        raise ValueError(f"{path} must be a mapping with center, size, theta, s; got {path}={d!r}")
    unknown = set(d) - {"center", "size", "theta", "s", "name"}
    if unknown:
        raise ValueError(f"{path} has unknown field(s) {sorted(unknown)}")
    for key in ("center", "size"):
        if key not in d:
            raise ValueError(f"{path}.{key} is missing")
    c = _vec(f"{path}.center", d["center"], 2)
    size = _vec(f"{path}.size", d["size"], 2)
    for k in range(2):
        if size[k] <= 0:
            raise ValueError(f"{path}.size[{k}] must be > 0, got {path}.size={list(d['size'])}")
    th = _num(f"{path}.theta", d.get("theta", 0.0))
    s = _num(f"{path}.s", d.get("s", 0.99))
    if not 0.0 <= s < 1.0:
        raise ValueError(f"{path}.s must lie in [0, 1), got {path}.s={d.get('s')!r}")
    return Squircle(c, size, th, s)


def parse_scenario(data, default_name: str = "scenario", source: str = "") -> Scenario:
    """Validate a scenario mapping (the parsed YAML), field by field."""
    if not isinstance(data, dict):
        raise ValueError(f"a scenario must be a mapping, got {type(data).__name__}")
    known = {"name", "description", "workspace", "robot_radius", "start", "obstacles", "regions", "task",
             "params", "events", "rollout"}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"unknown scenario field(s) {sorted(unknown)}; known: {sorted(known)}")
    if "workspace" not in data:
        raise ValueError("workspace is missing")
    ws = _squircle("workspace", data["workspace"])
    r = _num("robot_radius", data.get("robot_radius", 0.0), lo=0.0)
    obs_raw = data.get("obstacles") or []
    if not isinstance(obs_raw, list):
        raise ValueError(f"obstacles must be a list, got obstacles={obs_raw!r}")
    obstacles = [_squircle(f"obstacles[{i}]", o) for i, o in enumerate(obs_raw)]
    ws_in = ws.inflated(-r) if min(ws.size) > 2 * r else None
    if ws_in is None:
        raise ValueError(f"robot_radius={r} leaves no workspace of size {list(ws.size)}")
    inflated = [o.grown(r) for o in obstacles]

    def clearance(q) -> float:
        """Signed free margin: min over β (≥ 0 means free), NumPy."""
        q = np.asarray(q, np.float64)
        vals = [-float(beta_np(q, ws_in))] + [float(beta_np(q, o)) for o in inflated]
        return min(vals)

    def blocker(q) -> str:
        q = np.asarray(q, np.float64)
        if beta_np(q, ws_in) >= 0:
            return "it lies outside the workspace (deflated by robot_radius)"
        for i, o in enumerate(inflated):
            if beta_np(q, o) <= 0:
                return f"it lies inside obstacles[{i}] (inflated by robot_radius)"
        return ""

    start = _vec("start", data.get("start", [*ws.center, 0.0]), 3)
    if clearance(start[:2]) <= 0:
        raise ValueError(f"start={list(start)} is in collision: {blocker(start[:2])}")
    regions_raw = data.get("regions") or {}
    if not isinstance(regions_raw, dict):
        raise ValueError("regions must be a mapping name -> {center, radius, theta}, "
                         f"got regions={regions_raw!r}")
    regions = {}
    for name, reg in regions_raw.items():
        path = f"regions.{name}"
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(f"region name {name!r} must match [a-z][a-z0-9_]* (it is an LTL proposition)")
        if not isinstance(reg, dict) or "center" not in reg:
            raise ValueError(f"{path} must be a mapping with center, radius, theta; got {path}={reg!r}")
        c = _vec(f"{path}.center", reg["center"], 2)
        rad = _num(f"{path}.radius", reg.get("radius", 0.2), lo=0.0, lo_open=True)
        th = _num(f"{path}.theta", reg.get("theta", 0.0))
        if clearance(c) <= 0:
            raise ValueError(f"{path}.center={list(c)} is in collision: {blocker(c)}")
        regions[name] = Region(name, c, rad, th)
    task = data.get("task", "") or ""
    if not isinstance(task, str):
        raise ValueError(f"task must be an LTL string, got task={task!r}")
    if task.strip():
        _check_task("task", task, set(regions))
    params = _params("params", data.get("params") or {}, len(obstacles))
    rollout_raw = data.get("rollout") or {}
    robot = {}
    if isinstance(rollout_raw, dict) and "robot" in rollout_raw:
        rollout_raw = dict(rollout_raw)
        robot = _robot("rollout.robot", rollout_raw.pop("robot"))
    rollout = _params("rollout", rollout_raw, len(obstacles))
    if "capacity" in rollout:
        raise ValueError(f"rollout.capacity={rollout['capacity']!r}: rollouts keep the world's shapes (set "
                         "params.capacity instead)")
    events = _events(data.get("events") or [], set(regions))
    name = str(data.get("name", default_name))
    return Scenario(
        name=name,
        description=str(data.get("description", "")),
        workspace=ws,
        obstacles=obstacles,
        robot_radius=r,
        start=start,
        regions=regions,
        task=task,
        params=params,
        events=events,
        source=source,
        rollout_params=rollout,
        rollout_robot_params=robot,
    )


def _robot(field: str, raw) -> dict:
    """Robot settings (names of :func:`htjax.make_robot`, finite numbers; make_robot checks their ranges when
    the robot is made, :attr:`Scenario.rollout_robot`)."""
    return {k: _num(f"{field}.{k}", v)
            for k, v in _known_items(field, raw, _ROBOT, "of make_robot arguments")}


def _known_items(field: str, raw, known, what: str = "") -> list:
    """The items of the mapping ``raw`` (field ``field``), every key one of ``known``; ValueError
    otherwise."""
    if not isinstance(raw, dict):
        raise ValueError(f"{field} must be a mapping{' ' + what if what else ''}, got {field}={raw!r}")
    for k in raw:
        if k not in known:
            raise ValueError(f"unknown {field}.{k}; known: {sorted(known)}")
    return list(raw.items())


def _params(field: str, raw, n_obstacles: int) -> dict:
    """World.build keyword arguments from a ``params``-like mapping (``params``, ``rollout``), checked."""
    params = {}
    for k, v in _known_items(field, raw, _PARAMS):
        if k == "xi" and isinstance(v, list):
            params["xi"] = [_num(f"{field}.xi[{j}]", x, lo=0.0, lo_open=True) for j, x in enumerate(v)]
        elif k == "capacity":
            if not isinstance(v, int) or v < n_obstacles:
                raise ValueError(f"{field}.capacity must be an int ≥ {n_obstacles}, "
                                 f"got {field}.capacity={v!r}")
            params["capacity"] = v
        elif k == "recentre":
            if not isinstance(v, bool):
                raise ValueError(f"{field}.recentre must be true or false, got {field}.recentre={v!r}")
            params["recentre"] = v
        else:
            params[_PARAMS[k]] = _num(f"{field}.{k}", v, lo=0.0, lo_open=True)
    return params


def _check_task(path: str, task: str, region_names: set[str]) -> None:
    """ValueError naming ``path`` unless ``task`` parses as LTL over the region names only."""
    from htjax.planning.ltl_syntax import LTLSyntaxError, parse

    try:
        props = parse(task).props()
    except LTLSyntaxError as err:
        raise ValueError(f"{path}={task!r} is not LTL: {err}") from None
    unknown = sorted(props - region_names)
    if unknown:
        raise ValueError(f"{path}={task!r} names propositions that are no region: {unknown} (regions: "
                         f"{sorted(region_names)})")


def _events(raw, region_names: set[str]) -> tuple[Event, ...]:
    """Validate ``events``: a list of ``{time: t ≥ 0, task: LTL over region names}``, sorted by time."""
    if not isinstance(raw, list):
        raise ValueError(f"events must be a list of {{time, task}}, got events={raw!r}")
    out = []
    for i, ev in enumerate(raw):
        path = f"events[{i}]"
        if not isinstance(ev, dict) or set(ev) != {"time", "task"}:
            raise ValueError(f"{path} must be a mapping with exactly time and task, got {path}={ev!r}")
        t = _num(f"{path}.time", ev["time"], lo=0.0)
        task = ev["task"]
        if not isinstance(task, str) or not task.strip():
            raise ValueError(f"{path}.task must be a non-empty LTL string, got {path}.task={task!r}")
        _check_task(f"{path}.task", task, region_names)
        out.append(Event(t, task))
    return tuple(sorted(out, key=lambda e: e.time))
