"""Seeded random forests of overlapping squircles, for tests, benchmarks and built-in scenarios (NumPy)."""

import numpy as np

from htjax.forest import overlaps
from htjax.shapes import Squircle, beta_np, boundary_points_np, ray_length_np


def _gap(a: Squircle, b: Squircle) -> float:
    """Approximate distance between two disjoint squircles (boundary samples), 0 if they overlap."""
    if overlaps(a, b):
        return 0.0
    pa, pb = boundary_points_np(a, 96), boundary_points_np(b, 96)
    return float(np.min(np.linalg.norm(pa[:, None] - pb[None], axis=-1)))


def random_forest(
    seed: int,
    n_obstacles: int = 10,
    max_depth: int = 2,
    size: tuple[float, float] = (5.0, 5.0),
    gap: float = 0.3,
    margin: float = 0.3,
    max_tries: int = 4000,
    inflate: float = 0.0,
) -> tuple[Squircle, list[Squircle]]:
    """A workspace and a forest of ``n_obstacles`` squircles whose trees reach depth ``max_depth``.

    Trees are grown by attaching a child across a random point of a node's boundary; a candidate is
    kept only if it overlaps its parent and nothing else, stays ``margin`` inside the workspace and
    keeps ``gap`` from every other tree, all checked on the shapes grown by ``inflate`` (the robot
    radius the world will be built with). The first tree is a chain of depth ``max_depth``.

    Raises:
        ValueError: the obstacles did not fit after ``max_tries`` candidates.
    """
    rng = np.random.default_rng(seed)
    W, H = size
    ws = Squircle((W / 2, H / 2), (W, H), 0.0, 0.99)
    obs: list[Squircle] = []
    tree_of: list[int] = []
    depth: list[int] = []

    def inside(sq: Squircle) -> bool:
        pts = boundary_points_np(sq, 64)
        return bool(np.all((pts[:, 0] > margin) & (pts[:, 0] < W - margin) & (pts[:, 1] > margin)
                           & (pts[:, 1] < H - margin)))

    def fits(sq: Squircle, parent: int | None, tree: int) -> bool:
        if not inside(sq):
            return False
        sq = sq.grown(inflate)
        for j, o in enumerate(obs):
            o = o.grown(inflate)
            if j == parent:
                if not overlaps(sq, o) or beta_np(np.asarray(sq.center), o) < 0:
                    return False
            elif tree_of[j] == tree:
                if overlaps(sq, o):
                    return False
            elif _gap(sq, o) < gap:
                return False
        return True

    n_trees = 0
    tries = 0
    while len(obs) < n_obstacles:
        tries += 1
        if tries > max_tries:
            raise ValueError(f"could not place {n_obstacles} obstacles in {size} (seed {seed})")
        want_chain = n_trees == 1 and max(depth[k] for k in range(len(obs)) if tree_of[k] == 0) < max_depth
        new_tree = (n_trees == 0) or (not want_chain and rng.uniform() < 0.35)
        if new_tree:
            sq = Squircle(
                (rng.uniform(margin, W - margin), rng.uniform(margin, H - margin)),
                (rng.uniform(0.3, 0.8), rng.uniform(0.3, 0.8)),
                rng.uniform(-np.pi, np.pi),
                rng.uniform(0.5, 0.99),
            )
            if fits(sq, None, n_trees):
                obs.append(sq)
                tree_of.append(n_trees)
                depth.append(0)
                n_trees += 1
            continue
        if want_chain or n_trees == 1:
            cands = [k for k in range(len(obs)) if tree_of[k] == 0]
            par = max(cands, key=lambda k: depth[k])
        else:
            cands = [k for k in range(len(obs)) if depth[k] < max_depth]
            par = int(rng.choice(cands))
        if depth[par] >= max_depth:
            continue
        p = obs[par]
        a = rng.uniform(0, 2 * np.pi)
        n = np.array([np.cos(a), np.sin(a)])
        edge = np.asarray(p.center) + float(ray_length_np(n, p)) * n
        length, width = rng.uniform(0.35, 0.8), rng.uniform(0.15, 0.35)
        c = edge + n * (length / 2 - rng.uniform(0.08, 0.15))
        sq = Squircle(tuple(c), (length, width), float(a + rng.normal(0, 0.2)), rng.uniform(0.5, 0.99))
        if fits(sq, par, tree_of[par]):
            obs.append(sq)
            tree_of.append(tree_of[par])
            depth.append(depth[par] + 1)
    return ws, obs
