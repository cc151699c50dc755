"""Shared fixtures: float64, the built-in scenarios and their worlds (built once per session)."""

import functools
import importlib.util
import os
import pathlib
import sys
import tempfile

import jax
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

# One persistent compilation cache for the session, inherited by the notebook kernels the tests execute
# (tests/test_tuning.py, tests/test_mission.py): they then load the kernels the tests compiled instead of
# compiling them again. A developer's own JAX_COMPILATION_CACHE_DIR is used as it is.
if not os.environ.get("JAX_COMPILATION_CACHE_DIR"):
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="htjax-jax-cache-")
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])

import htjax  # noqa: E402
from htjax.descent import free_starts  # noqa: E402

SCENARIOS = ["office", "cluttered", "hardware"]


@pytest.fixture(scope="session")
def scenarios():
    """name -> Scenario, with its world built."""
    out = {}
    for name in SCENARIOS:
        sc = htjax.load_scenario(name)
        sc.world  # noqa: B018  (build once)
        out[name] = sc
    return out


def free_samples(world, n, seed=0):
    """n uniform random free points of a world (:func:`htjax.descent.free_starts`)."""
    return free_starts(world, n, seed)


def facing_obstacles(world, n=16, gap=0.12):
    """n poses `gap` m outside an inflated obstacle boundary, heading straight at the obstacle's centre."""
    out = []
    for o in world.obstacles():
        b = o.boundary(32)
        c = np.asarray(o.center)
        for p in b[::8]:
            d = (p - c) / np.linalg.norm(p - c)
            q = p + gap * d
            if world.is_free_np(q) and world.is_free_np(p + 2 * gap * d):
                out.append([*q, np.arctan2(-d[1], -d[0])])
    return np.asarray(out[:n])


def goal_of(sc):
    """The scenario's first region centre."""
    return np.asarray(next(iter(sc.regions.values())).center)


def check_mission(res):
    """The must-show of issue 8 for one mission result: no collision and positive clearance against the
    true obstacles, the task finished, and its trace (prefix, cycle) satisfying the formula (and every
    contingent task) by the LTL evaluator; in ``office`` the urgent u1 (requested at 78.6 s) is the next
    region reached after the request (a mission done before 78.6 s never gets the request: office estimate
    seed 4 finished at 72.5 s on 2026-12-24)."""
    from htjax.planning.ltl_eval import satisfies

    m = res.metrics
    assert m["collisions"] == 0 and m["min_clearance_m"] > 0, m
    assert m["finished"] and m["task_satisfied"], m
    formula = m["task"] if len(m["tasks"]) == 1 else " & ".join(f"({t})" for t in m["tasks"])
    letters = lambda regions: [frozenset({r}) for r in regions]  # noqa: E731
    assert satisfies(formula, letters(m["trace_prefix"]), letters(m["trace_cycle"]))
    if m["scenario"] == "office" and m["execution_s"] > 78.6:
        after = [r for t, r in res.visits if t > 78.6]
        assert after and after[0] == "u1", res.visits
    elif m["scenario"] == "office":  # done before the request: the urgent task never joined
        assert len(m["tasks"]) == 1, (m["execution_s"], m["tasks"])


def known_gap(measured: float, floor: float, target: float, what: str, issue: int = 2) -> None:
    """A measured rate where an open issue's target is not met yet: fail if it regresses below ``floor``
    (the level measured when the gap was recorded, less a margin), xfail while it is below ``target``
    (the issue's requirement), pass once the target is met. So the test can fail, unlike a blanket xfail."""
    assert measured >= floor, f"{what}: {measured:.1%}, below the recorded floor {floor:.1%} (a regression)"
    if measured < target:
        pytest.xfail(f"{what}: {measured:.1%} (issue #{issue}'s target {target:.0%}; floor {floor:.1%})")


@functools.lru_cache(maxsize=1)
def _ipython_shell():
    """One IPython shell per test process (run_notebook), headless, without a history database."""
    from IPython.core.interactiveshell import InteractiveShell
    from traitlets.config import Config

    class Shell(InteractiveShell):
        def enable_gui(self, gui=None):  # %matplotlib inline needs no GUI event loop (as in ipykernel)
            if gui not in (None, "inline"):
                raise ValueError(f"notebooks run headless; gui={gui!r}")

    cfg = Config()
    cfg.HistoryManager.enabled = False  # no history database in the developer's ~/.ipython
    return Shell.instance(config=cfg)


def run_notebook(path) -> tuple[str, int]:
    """Execute a notebook's code cells in order, in this process, with IPython (the shell a Jupyter kernel
    runs: magics, ``%matplotlib inline``, rich display); returns (its printed text, its number of PNG
    outputs). A cell's exception is raised here.

    In-process, not in a fresh kernel: the notebook then calls the very kernels the tests of its module
    traced and compiled (a fresh kernel re-traces each of them even when the persistent cache holds the
    compiled program: ~45 s for the tuning kernel alone). Matplotlib's backend is restored afterwards."""
    import matplotlib
    import matplotlib.pyplot as plt
    import nbformat
    from IPython.utils.capture import capture_output

    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    shell = _ipython_shell()
    shell.reset(new_session=False)  # a fresh namespace for each notebook
    backend, cwd = matplotlib.get_backend(), os.getcwd()
    texts, images = [], 0
    os.chdir(os.path.dirname(os.fspath(path)))
    try:
        for k, cell in enumerate(c for c in nb.cells if c.cell_type == "code"):
            with capture_output() as cap:
                r = shell.run_cell(cell.source, store_history=False)
            if not r.success:
                print(cap.stdout, cap.stderr)
                raise AssertionError(f"{os.path.basename(path)}: code cell {k} failed") from (
                    r.error_in_exec or r.error_before_exec)
            outputs = [o.data for o in cap.outputs]
            if r.result is not None:  # the cell's value, as a kernel's display hook sends it
                outputs.append(shell.display_formatter.format(r.result)[0])
            texts.append(cap.stdout)
            images += sum("image/png" in d for d in outputs)
    finally:
        os.chdir(cwd)
        plt.close("all")
        matplotlib.use(backend)
    return "".join(texts), images


# Longest files first (xdist's --dist loadfile sends whole files to the two workers in collection order with
# --no-loadscope-reorder, pyproject.toml; pytest-xdist ≥ 3.8): the longest-processing-time-first rule
# keeps both workers busy until the end. Seconds per file measured in CI on 2 cores, 2026-12-22 (`pytest
# --durations=0`, summed per file; rollouts, oriented, controller lowered for the kernels they share since);
# files not listed keep their collection order after these.
FILE_SECONDS = {
    "test_mission_estimate.py": 934, "test_mission.py": 605, "test_descent.py": 500, "test_rollouts.py": 260,
    "test_oriented.py": 240, "test_tuning.py": 231, "test_transforms.py": 179, "test_controller.py": 130,
    "test_fields.py": 106, "test_harmonic_trees.py": 87, "test_world.py": 42, "test_estimation.py": 42,
    "test_trees.py": 39, "test_cli.py": 38, "test_buchi.py": 33,
}


def pytest_collection_modifyitems(config, items):
    cost = {i: -FILE_SECONDS.get(item.path.name, 0) for i, item in enumerate(items)}
    order = sorted(range(len(items)), key=lambda i: (cost[i], i))  # stable: tests keep their order in a file
    items[:] = [items[i] for i in order]


def benchmark_module(name: str):
    """The script benchmarks/<name>.py, imported as the module ``name`` (registered in sys.modules, since its
    dataclasses look their module up)."""
    path = pathlib.Path(__file__).parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@functools.lru_cache(maxsize=2)
def two_walls(recentre: bool):
    """benchmarks/scenarios/two_walls.yaml (walls only, no stars) and its world built with ``recentre``."""
    path = pathlib.Path(__file__).parents[1] / "benchmarks" / "scenarios" / "two_walls.yaml"
    sc = htjax.load_scenario(path)
    return sc, sc.build_world(recentre=recentre)


# Seeds of htjax.generate.random_forest whose 31 obstacles (7 m x 7 m, robot radius 0.1 m) form a forest of
# depth 4: issue #2's "worlds of ≥ 30 obstacles and depth ≥ 4"; 32 slots, the built-ins' capacity, so they
# share the built-ins' compiled kernels.
DEEP_FOREST_SEEDS = (1, 2)


@functools.lru_cache(maxsize=2)
def deep_forest(seed: int):
    """(world, goal): random_forest(seed, 31, 4, (7, 7)) built with robot radius 0.1 m in 32 slots, and a
    random free goal."""
    from htjax.generate import random_forest
    from htjax.world import World

    ws, obs = random_forest(seed, 31, 4, (7.0, 7.0), gap=0.25, inflate=0.1)
    w = World.build(ws, obs, robot_radius=0.1, capacity=32)
    assert w.n_obstacles == 31 and w.max_depth == 4, (w.n_obstacles, w.max_depth)
    return w, free_samples(w, 1, seed=seed)[0]


@functools.lru_cache(maxsize=2)
def random_worlds(seed: int, n: int, capacity: int = 16):
    """n random worlds in a 4 m x 4 m workspace: 1-8 squircles of random size, rotation and curvature, placed
    anywhere (some cross the boundary: walls; some overlap: trees), robot radius 0 or 0.1 m; draws that
    World.build refuses (cycles, obstacles outside) are skipped. (world, its free points among 300 uniform
    draws) pairs; one capacity, so one compilation."""
    rng = np.random.default_rng(seed)
    ws = htjax.Squircle((2.0, 2.0), (4.0, 4.0), 0.0, 0.99)
    out = []
    while len(out) < n:
        obs = [htjax.Squircle(tuple(rng.uniform(-0.2, 4.2, 2)), tuple(rng.uniform(0.1, 1.2, 2)),
                              float(rng.uniform(-np.pi, np.pi)), float(rng.choice([0.0, 0.5, 0.9, 0.99])))
               for _ in range(rng.integers(1, 9))]
        try:
            w = htjax.World.build(ws, obs, robot_radius=float(rng.choice([0.0, 0.1])), capacity=capacity)
        except ValueError:
            continue
        q = rng.uniform(0.0, 4.0, (300, 2))
        q = q[w.is_free_np(q)]
        if len(q) >= 50:
            out.append((w, q))
    return tuple(out)


_RING = 0.25 * np.stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)], 1)


def _place_start_and_regions(data: dict, w, q: np.ndarray, rng, k: int) -> bool:
    """A scenario's start and regions r0-r2 at the first four of the points q that are free with their 8
    neighbours 0.25 m away (random headings), and its task: ``F(r0 & F r1) & F r2`` for even k, ``G F r0 &
    G F r1`` for odd; False when fewer than four are."""
    ok = [p for p in q[w.is_free_np(q)] if w.is_free_np(p + _RING).all()][:4]
    if len(ok) < 4:
        return False
    data["start"] = [float(ok[0][0]), float(ok[0][1]), float(rng.uniform(-3, 3))]
    data["regions"] = {f"r{i}": {"center": [float(p[0]), float(p[1])], "radius": 0.2,
                                 "theta": float(rng.uniform(-3, 3))} for i, p in enumerate(ok[1:])}
    data["task"] = "F(r0 & F r1) & F r2" if k % 2 == 0 else "G F r0 & G F r1"
    return True


def random_scenarios(seed: int, n: int):
    """n random scenarios (validated by htjax.scenario.parse_scenario) in a 6 m x 6 m workspace: 8-20
    squircles of random size, rotation and curvature anywhere (walls, trees), robot radius 0 or 0.1 m, 32
    slots (the missions' capacity); a start and three regions r0-r2 at free points whose 8 neighbours 0.25 m
    away are free too; task ``F(r0 & F r1) & F r2`` or ``G F r0 & G F r1`` (alternately). Draws that
    World.build refuses, or with too little room for the regions, are skipped. The fuzz of 2026-12-25 (seeds
    1-7)."""
    from htjax.scenario import parse_scenario

    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        obs = [{"center": [float(v) for v in rng.uniform(-0.2, 6.2, 2)],
                "size": [float(v) for v in rng.uniform(0.1, 1.2, 2)],
                "theta": float(rng.uniform(-np.pi, np.pi)), "s": float(rng.choice([0.0, 0.5, 0.9, 0.99]))}
               for _ in range(rng.integers(8, 21))]
        data = {"name": f"random{seed}_{len(out)}", "robot_radius": float(rng.choice([0.0, 0.1])),
                "workspace": {"center": [3, 3], "size": [6, 6], "theta": 0, "s": 0.99}, "obstacles": obs,
                "params": {"capacity": 32}}
        try:
            w = parse_scenario(data).world
        except ValueError:
            continue
        if _place_start_and_regions(data, w, rng.uniform(0.3, 5.7, (600, 2)), rng, len(out)):
            out.append(parse_scenario(data))
    return out


def _regions_connected(data: dict, clearance: float = 0.1, res: float = 0.01) -> bool:
    """Whether a scenario's start and regions lie in one piece of its free space shrunk by ``clearance`` (a
    1 cm grid of World.is_free_np, eroded by a disc; each point judged by the largest piece within 25 cm)."""
    from scipy import ndimage

    from htjax.scenario import parse_scenario

    w = parse_scenario(data).world
    (cx, cy), (sx, sy) = data["workspace"]["center"], data["workspace"]["size"]
    x, y = np.arange(cx - sx / 2, cx + sx / 2, res), np.arange(cy - sy / 2, cy + sy / 2, res)
    X, Y = np.meshgrid(x, y)
    free = w.is_free_np(np.stack([X, Y], -1).reshape(-1, 2)).reshape(X.shape)
    r = int(round(clearance / res))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    label, _ = ndimage.label(ndimage.binary_erosion(free, structure=xx ** 2 + yy ** 2 <= r * r))

    def piece(p) -> int:
        i, j = int(round((p[1] - y[0]) / res)), int(round((p[0] - x[0]) / res))
        near = label[max(i - 25, 0):i + 26, max(j - 25, 0):j + 26]
        near = near[near > 0]
        return int(np.bincount(near).argmax()) if len(near) else 0

    pieces = {piece(data["start"])} | {piece(v["center"]) for v in data["regions"].values()}
    return len(pieces) == 1 and 0 not in pieces


def office_sized_scenarios(seed: int, n: int, size=(8.0, 5.0), n_obstacles=(30, 46), radii=(0.0, 0.1)):
    """n random scenarios the size of the built-ins with many walls: an 8 m x 5 m workspace, 30-45 squircles
    drawn, half of them walls (0.4-1.8 m long, 8-25 cm thick, from a random side, ±0.15 rad off its normal)
    and half loose (10-90 cm, any rotation); obstacles are dropped one at a time from the overlap cycles that
    World.build names (walls meeting in a corner, mostly) until it builds (typically 20-37 remain, 10-15 of
    them walls), robot radius drawn from ``radii``. A start and regions r0-r2 as in :func:`random_scenarios`,
    in one piece of the free space with 10 cm of clearance (so a passage is at least 20 cm wider than the
    robot; the trees' buffers shut narrower ones). The fuzz of 2026-12-25 (seeds 11-18, and 21-22 with
    ``radii=(0.2,)``)."""
    import re

    from htjax.scenario import parse_scenario

    W, H = size
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        obs = []
        for _ in range(int(rng.integers(*n_obstacles))):
            if rng.random() < 0.5:  # a wall from one side
                side = rng.integers(4)
                L, t = rng.uniform(0.4, 1.8), rng.uniform(0.08, 0.25)
                if side in (0, 1):
                    x, y = rng.uniform(0.3, W - 0.3), (0.0 if side == 0 else H)
                    c = [x + rng.normal(0, 0.05), y + (L / 2 - 0.05) * (1 if side == 0 else -1)]
                    size_ = [t, L]
                else:
                    y, x = rng.uniform(0.3, H - 0.3), (0.0 if side == 2 else W)
                    c = [x + (L / 2 - 0.05) * (1 if side == 2 else -1), y + rng.normal(0, 0.05)]
                    size_ = [L, t]
                th = float(rng.normal(0, 0.15))
            else:
                c, size_ = list(rng.uniform([0.3, 0.3], [W - 0.3, H - 0.3])), list(rng.uniform(0.1, 0.9, 2))
                th = float(rng.uniform(-np.pi, np.pi))
            obs.append({"center": [float(v) for v in c], "size": [float(v) for v in size_], "theta": th,
                        "s": float(rng.choice([0.0, 0.5, 0.9, 0.99]))})
        data = {"name": f"office_sized{seed}_{len(out)}", "robot_radius": float(rng.choice(radii)),
                "workspace": {"center": [W / 2, H / 2], "size": [W, H], "theta": 0, "s": 0.99},
                "obstacles": obs, "params": {"capacity": 64}}
        w = None
        for _ in range(80):
            data["start"] = [float(rng.uniform(0.3, W - 0.3)), float(rng.uniform(0.3, H - 0.3)), 0.0]
            try:
                w = parse_scenario(data).world
                break
            except ValueError as e:
                cycle = re.match(r"obstacles \[([\d, ]+)\] overlap in a cycle", str(e))
                if cycle:  # drop one obstacle of the cycle and try again
                    data["obstacles"].pop(int(cycle.group(1).split(", ")[-1]))
                    continue
                if not str(e).startswith("start="):
                    break
        if w is None:
            continue
        q = rng.uniform([0.3, 0.3], [W - 0.3, H - 0.3], (800, 2))
        if _place_start_and_regions(data, w, q, rng, len(out)) and _regions_connected(data):
            out.append(parse_scenario(data))
    return out
