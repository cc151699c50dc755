"""Choosing each tree's root by probe descents (issue #2's conditioning; not in the paper).

A tree's root is the star its other members are purged into (SPEC §2, [13]). Any root gives a valid
navigation function (exact, single minimum), but the choice changes how well conditioned φ is, and by how
much depends on the goal: in the 20 random forests of ``tests/test_descent.py`` (2026-12-24, the tests'
goals and starts, 800 plain steps of 2 cm) forest 11 rooted at its obstacle 6 instead of its largest, 0,
reaches the goal from 99% of the starts instead of 78%, while other forests lose a few points with roots
that suit other goals. No geometric rule tried predicted the good roots (the squeeze of a leaf's perimeter
into its parent's arc, the purge's condition numbers, the distance to the goal), so :func:`probe_roots` asks
the descents themselves: per tree and per candidate root, plain descents from random free starts to the goals
given (or to random free ones), and the candidate that reaches most often wins.

    probe = htjax.probe_roots(workspace, obstacles, robot_radius=0.1, goals=[goal])
    world = htjax.World.build(workspace, obstacles, robot_radius=0.1, roots=probe.roots)

(~0.15 s per candidate root and goal on two cores after compiling, at the defaults of 40 starts × 800 steps;
0.4 s before the descents took ∇φ by forward mode.)

``benchmarks/probe_roots.py`` measures it on the 20 forests: probed for each forest's goal (40 starts of the
probe's own), plain descents reach it from 98.05% of the tests' starts at 2 cm and 99.45% at 5 mm, against
94.75% and 98.0% with the default roots; probed for 6 random goals, 95.55% and 97.3%. So probe for the goals
you will use. The probe must also run long enough for the world: in ``cluttered`` (descents of 3,000 steps)
a probe of 40 starts × 800 steps picked roots that took d4 from 85.2% to 71.4% of 500 starts, one of 100
starts × 3,000 steps roots that took it to 94.6% (and d2 96.4 → 99.2%).
"""

import dataclasses
import sys
from collections.abc import Sequence

import numpy as np

from htjax.descent import free_starts, reach_rate
from htjax.forest import ROOT
from htjax.shapes import Squircle
from htjax.world import World


@dataclasses.dataclass(frozen=True)
class RootProbe:
    """What :func:`probe_roots` found.

    Attributes:
        roots: the chosen root of every tree of two or more obstacles (indices into ``obstacles``), for
            ``World.build(..., roots=roots)``.
        rates: per candidate obstacle index, the share of probe descents that reached their goal when it
            rooted its tree (the other trees at their default roots).
        default: each of those trees' default root (its largest obstacle), in the order of ``roots``.
    """

    roots: list[int]
    rates: dict[int, float]
    default: list[int]


def probe_roots(
    workspace: Squircle,
    obstacles: Sequence[Squircle],
    robot_radius: float = 0.0,
    *,
    goals=None,
    n_goals: int = 6,
    n_starts: int = 40,
    n_steps: int = 800,
    h: float = 0.02,
    seed: int = 0,
    progress: bool = False,
    **build_kwargs,
) -> RootProbe:
    """Root each tree where plain descents reach the probe goals most often.

    For every tree of two or more obstacles (walls are rooted at the workspace boundary and not probed),
    each member in turn roots it, with the other trees at their default roots, and ``n_starts`` plain
    normalised descents (:func:`htjax.descent.descend`, ``n_steps`` steps of ``h``) run to each of
    ``n_goals`` goals; starts and goals are uniform random free points (:func:`htjax.descent.free_starts`,
    seeds ``seed`` and ``seed + 1``), or the goals are those given (a task's regions, say). The member with
    the highest share of descents ending within 2 cm of their goal wins; ties go to the default root. The
    worlds differ in values, not shapes, so the descent compiles once.

    Args:
        workspace, obstacles, robot_radius, build_kwargs: as for :meth:`htjax.World.build` (not ``roots``).
        goals: the probe goals (G, 2), free points (default: ``n_goals`` random ones).
        n_goals, n_starts, n_steps, h: the probe descents.
        seed: the seed of the probe goals (the starts use ``seed + 1``).
        progress: show a tqdm bar over the candidates.

    Raises:
        ValueError: with the argument and value, for invalid input (or as :meth:`htjax.World.build` does).
    """
    for name, v in (("n_goals", n_goals), ("n_starts", n_starts), ("n_steps", n_steps)):
        if not isinstance(v, int | np.integer) or isinstance(v, bool) or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {name}={v!r}")
    if not np.isfinite(h) or h <= 0:
        raise ValueError(f"h must be a positive step [m], got h={h!r}")
    if "roots" in build_kwargs:
        raise ValueError("probe_roots chooses the roots: do not pass roots=")
    w0 = World.build(workspace, obstacles, robot_radius, **build_kwargs)
    n = w0.n_obstacles
    parent, tree = np.asarray(w0.parent)[:n], np.asarray(w0.tree)[:n]
    trees = [np.flatnonzero(tree == t).tolist() for t in sorted(set(tree[tree >= 0].tolist()))]
    trees = [m for m in trees if len(m) >= 2]
    if goals is None:
        goals = free_starts(w0, n_goals, seed)
    else:
        goals = np.asarray(goals, np.float64)
        if goals.ndim != 2 or goals.shape[1] != 2 or len(goals) == 0 or not np.all(np.isfinite(goals)):
            raise ValueError(f"goals must be finite points of shape (G, 2), got goals={goals.tolist()!r}")
        bad = np.flatnonzero(~w0.is_free_np(goals))
        if bad.size:
            raise ValueError(f"goals[{bad[0]}]={goals[bad[0]].tolist()} is not in free space")
    starts = free_starts(w0, n_starts, seed + 1)
    todo = [(m, c) for m in trees for c in m]
    if progress:
        from tqdm import tqdm

        todo = tqdm(todo, desc="probe roots", unit="candidate", file=sys.stderr)
    rates: dict[int, float] = {}
    for _, c in todo:
        w = World.build(workspace, obstacles, robot_radius, roots=[c], **build_kwargs)
        rates[c] = float(np.mean([reach_rate(w, g, starts, n_steps, h) for g in goals]))
    default = [next(i for i in m if parent[i] == ROOT) for m in trees]
    roots = [max(m, key=lambda c: (rates[c], c == d, -c)) for m, d in zip(trees, default, strict=True)]
    return RootProbe(roots=roots, rates=rates, default=default)


__all__ = ["RootProbe", "probe_roots"]
