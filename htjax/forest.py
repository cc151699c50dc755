"""Forest construction (SPEC §2): which obstacles overlap, the trees they form, roots, walls, p_i.

Plain NumPy, run once when a world is built or an obstacle is added (never under jit).
Obstacles that reach outside the workspace are *walls*: children of the workspace, purged into
its boundary. Every other connected group of overlapping obstacles is a tree rooted at its
largest member, or at the member the caller names. Overlap graphs with a cycle are rejected (a star
forest must be a forest).
"""

import dataclasses
from collections import deque
from collections.abc import Sequence

import numpy as np

from htjax.shapes import Squircle, beta_np, interior_samples_np

WORKSPACE = -2  # parent index of a wall
ROOT = -1  # parent index of a tree's root


@dataclasses.dataclass(frozen=True)
class Forest:
    """The structure of a forest of stars.

    Attributes:
        parent: parent index per obstacle; ``ROOT`` (-1) for roots, ``WORKSPACE`` (-2) for walls.
        depth: 0 for roots, 1 for walls and children of roots, and so on.
        tree: tree id per obstacle (roots' trees first, in order; wall trees get id -1).
        center_common: p_i per obstacle (2,), a point strictly inside O_i ∩ O_{i*} (the root's own
            centre for roots).
        purge_order: non-root obstacles, deepest first: the order of leaf purging [13].
    """

    parent: np.ndarray
    depth: np.ndarray
    tree: np.ndarray
    center_common: np.ndarray
    purge_order: np.ndarray


def crosses_workspace(sq: Squircle, ws: Squircle) -> bool:
    """True when part of ``sq`` lies outside the workspace ``ws`` (β₀ = −β_ws ≤ 0 there)."""
    pts = interior_samples_np(sq, 180, 8)
    return bool(np.any(beta_np(pts, ws) >= 0.0))


def inside_workspace_somewhere(sq: Squircle, ws: Squircle) -> bool:
    """True when some of ``sq`` lies inside the workspace."""
    return bool(np.any(beta_np(interior_samples_np(sq, 180, 16), ws) < 0.0))


def overlaps(a: Squircle, b: Squircle) -> bool:
    """True when the open squircles a and b share area (dense samples of each tested in the other)."""
    # Quick reject with bounding circles.
    ra = np.hypot(*a.half)
    rb = np.hypot(*b.half)
    if np.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1]) >= ra + rb:
        return False
    return bool(np.any(beta_np(interior_samples_np(a), b) < 0)
                or np.any(beta_np(interior_samples_np(b), a) < 0))


def common_center(
    child: Squircle, parent: Squircle, n_ang: int = 192, n_rad: int = 48
) -> np.ndarray:
    """p_i: the centroid of O_i ∩ O_{i*}, from samples (SPEC §2: strictly inside the overlap)."""
    pts = np.concatenate(
        [interior_samples_np(child, n_ang, n_rad), interior_samples_np(parent, n_ang, n_rad)]
    )
    both = (beta_np(pts, child) < 0) & (beta_np(pts, parent) < 0)
    if not np.any(both):
        raise ValueError(f"obstacles {child} and {parent} do not overlap; cannot place p_i")
    p = pts[both].mean(axis=0)
    if not (beta_np(p, child) < 0 and beta_np(p, parent) < 0):  # convex sets: cannot happen
        inner = pts[both]
        p = inner[np.argmax(np.minimum(-beta_np(inner, child), -beta_np(inner, parent)))]
    return p


def wall_center(wall: Squircle, ws: Squircle) -> np.ndarray:
    """p_i of a wall: on its long axis, midway along the part outside the workspace (SPEC §2)."""
    long = 0 if wall.half[0] >= wall.half[1] else 1
    u = np.array([np.cos(wall.theta), np.sin(wall.theta)])
    if long == 1:
        u = np.array([-u[1], u[0]])
    a = wall.half[long]
    t = np.linspace(-a, a, 2001)[1:-1]
    pts = np.asarray(wall.center) + t[:, None] * u
    out = beta_np(pts, ws) > 0  # outside the workspace
    if np.any(out):
        # The outside part of the axis containing an end point; pick the longer end.
        ts = t[out]
        lo, hi = ts[ts < 0], ts[ts > 0]
        seg = lo if len(lo) >= len(hi) else hi
        p = np.asarray(wall.center) + 0.5 * (seg.min() + seg.max()) * u
        if beta_np(p, wall) < 0 and beta_np(p, ws) > 0:
            return p
    pts = interior_samples_np(wall, 192, 48)
    out = beta_np(pts, ws) > 0
    p = pts[out].mean(axis=0)
    if not (beta_np(p, wall) < 0 and beta_np(p, ws) > 0):
        p = pts[out][np.argmax(beta_np(pts[out], ws))]
    return p


def _xy(c) -> tuple[float, float]:
    """A centre for an error message: the raw obstacle's (growing by the robot radius keeps it), rounded."""
    return tuple(round(float(v), 6) for v in c)


def build_forest(
    obstacles: list[Squircle], ws: Squircle, roots: Sequence[int] = (), strict: bool = True
) -> Forest:
    """Detect overlaps, build trees, choose roots, mark walls and compute each p_i (SPEC §2).

    Each tree is rooted at the obstacle of ``roots`` it holds, else at its largest obstacle. The root is the
    star that the tree's leaves are purged into, and it changes how well conditioned φ is, by a goal-dependent
    amount: in the 20 random forests of ``tests/test_descent.py`` forest 11 rooted at its obstacle 6 instead
    of the largest, 0, takes plain descents to the goal from 99% instead of 78% of the starts (2026-12-24).

    Args:
        obstacles: the (already inflated) obstacles.
        ws: the (already deflated) workspace.
        roots: indices of obstacles to root their trees at.
        strict: raise for an entry of ``roots`` that is a wall's or shares a tree with an earlier entry;
            with False such entries are skipped (:meth:`htjax.World.add_obstacle` keeps the roots asked for
            at build time this way when it rebuilds the forest).

    Raises:
        ValueError: an obstacle lies wholly outside the workspace, or the overlap graph has a cycle
            (including two obstacles of one group both reaching the workspace boundary), or (``strict``) an
            entry of ``roots`` is out of range, a wall's, or in the tree of an earlier one.
    """
    n = len(obstacles)
    wall = np.zeros(n, bool)
    for i, o in enumerate(obstacles):
        if not inside_workspace_somewhere(o, ws):
            raise ValueError(f"obstacle {i} (center={_xy(o.center)}) lies entirely outside the workspace")
        wall[i] = crosses_workspace(o, ws)
    adj: list[list[int]] = [[] for _ in range(n + 1)]  # node n is the workspace
    n_edges = 0
    for i in range(n):
        if wall[i]:
            adj[i].append(n)
            adj[n].append(i)
            n_edges += 1
        for j in range(i + 1, n):
            if overlaps(obstacles[i], obstacles[j]):
                adj[i].append(j)
                adj[j].append(i)
                n_edges += 1
    parent = np.full(n, ROOT, np.int64)
    depth = np.zeros(n, np.int64)
    tree = np.full(n, -1, np.int64)
    seen = np.zeros(n + 1, bool)
    areas = np.array([o.area() for o in obstacles])

    def bfs(root: int, tree_id: int) -> list[int]:
        comp, pred, cycle = [root], {root: -1}, None
        seen[root] = True
        queue = deque([root])
        while queue:
            u = queue.popleft()
            for v in adj[u]:
                if seen[v]:
                    if cycle is None and v != pred[u] and pred[v] != u:  # an edge off the BFS tree
                        cycle = _cycle_through(pred, u, v)
                    continue
                seen[v] = True
                pred[v] = u
                comp.append(v)
                if v < n:
                    parent[v] = WORKSPACE if u == n else u
                    depth[v] = (depth[u] if u < n else 0) + 1
                    tree[v] = tree_id
                queue.append(v)
        if cycle is not None:
            names = sorted(c for c in cycle if c < n)
            where = "with the workspace boundary " if n in cycle else ""
            ring = " – ".join("workspace boundary" if c == n else str(c) for c in [*cycle, cycle[0]])
            group = sorted(c for c in comp if c < n)
            among = "" if len(group) == len(names) else f", one cycle in the group {group}"
            fix = "merge or separate them"
            if n in cycle:  # the two obstacles next to the workspace in the cycle both cross its boundary
                k = cycle.index(n)
                i, j = sorted((cycle[k - 1], cycle[(k + 1) % len(cycle)]))
                stay = f"shorten wall {i} or {j} so that it stays inside the workspace"
                fix += f" (e.g. {stay}: it then hangs from the other)" if len(cycle) == 3 else f", or {stay}"
            raise ValueError(
                f"obstacles {names} overlap in a cycle {where}({ring}{among}; a group's overlap graph "
                f"must be a tree): {fix}"
            )
        return comp

    bfs(n, -1)
    tree_id = 0
    asked: dict[int, int] = {}  # tree id -> the entry of roots that rooted it
    for k, r in enumerate([*(int(r) for r in roots), *np.argsort(-areas, kind="stable")]):
        named = k < len(roots)  # the caller's roots first, then the largest obstacle of each tree left
        if named and not 0 <= r < n:
            if strict:
                raise ValueError(f"roots: {r} is not an obstacle index (0..{n - 1})")
            continue
        if seen[r]:
            if named and strict and tree[r] == -1:
                raise ValueError(f"roots: obstacle {r} is a wall or overlaps one; walls are rooted at "
                                 "the workspace boundary")
            if named and strict:
                raise ValueError(f"roots: obstacles {asked[int(tree[r])]} and {r} lie in one tree")
            continue
        if named:
            asked[tree_id] = int(r)
        parent[r] = ROOT
        depth[r] = 0
        tree[r] = tree_id
        bfs(int(r), tree_id)
        tree_id += 1
    center_common = np.zeros((n, 2))
    for i in range(n):
        if parent[i] == ROOT:
            center_common[i] = obstacles[i].center
        elif parent[i] == WORKSPACE:
            center_common[i] = wall_center(obstacles[i], ws)
        else:
            center_common[i] = common_center(obstacles[i], obstacles[parent[i]])
    return Forest(parent=parent, depth=depth, tree=tree, center_common=center_common,
                  purge_order=purge_order(parent, depth))


def _cycle_through(pred: dict[int, int], u: int, v: int) -> list[int]:
    """The cycle that the edge u–v closes in a BFS tree given by ``pred`` (node → its predecessor, -1 at
    the root): v's path up to the first node it shares with u's path, then back down to u."""
    up_u = [u]
    while pred[up_u[-1]] != -1:
        up_u.append(pred[up_u[-1]])
    on_u = {x: k for k, x in enumerate(up_u)}
    up_v = [v]
    while up_v[-1] not in on_u:
        up_v.append(pred[up_v[-1]])
    return up_v[::-1] + up_u[: on_u[up_v[-1]]]  # lca … v, then u … the lca's child


@dataclasses.dataclass(frozen=True)
class Attachment:
    """Where a new obstacle goes in an existing forest (:func:`attach`).

    Attributes:
        parent: ``ROOT`` (a new independent star), ``WORKSPACE`` (a wall) or the slot of the obstacle it
            overlaps (a new leaf).
        depth: its depth (0, 1, or the parent's depth + 1).
        center_common: its p_i (its own centre for a root).
    """

    parent: int
    depth: int
    center_common: np.ndarray


def attach(new: Squircle, obstacles: list[Squircle], depth: np.ndarray, ws: Squircle) -> Attachment | None:
    """Place one new (inflated) obstacle into an existing forest without rebuilding it (SPEC §11).

    Tests ``new`` against the workspace and, after a bounding-circle reject, against each existing
    obstacle only: O(n) instead of the O(n²) of :func:`build_forest`. The new obstacle becomes an
    independent star (no overlap), a wall (crosses the workspace boundary, no overlap) or a leaf of the
    one obstacle it overlaps. Any other case (it overlaps several obstacles, or an obstacle and the
    boundary: trees merge or re-root) returns None, and the caller rebuilds the forest.

    Raises:
        ValueError: the obstacle lies entirely outside the workspace.
    """
    if not inside_workspace_somewhere(new, ws):
        raise ValueError(f"the new obstacle (center={_xy(new.center)}) lies entirely outside the workspace")
    wall = crosses_workspace(new, ws)
    hits = [j for j, o in enumerate(obstacles) if overlaps(o, new)]
    if not hits:
        if wall:
            return Attachment(WORKSPACE, 1, wall_center(new, ws))
        return Attachment(ROOT, 0, np.asarray(new.center, np.float64))
    if len(hits) == 1 and not wall:
        j = hits[0]
        # a quarter of build_forest's samples: p_i only has to lie well inside the overlap
        return Attachment(j, int(depth[j]) + 1, common_center(new, obstacles[j], 96, 24))
    return None


def purge_order(parent: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Non-root obstacles, deepest first (stable in slot order): the leaf-purging order [13]."""
    non_root = np.flatnonzero(parent != ROOT)
    return non_root[np.argsort(-depth[non_root], kind="stable")]
