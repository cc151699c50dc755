"""The world model: a PyTree of fixed-capacity padded arrays with masks (SPEC §1–§5).

A :class:`World` holds the (inflated) obstacles, their forest structure, the sphere world they
map to and the parameters of the navigation function. Its array shapes depend only on the
*capacity* (obstacle slots) and ``depth_capacity`` (ξ levels), so adding an obstacle changes
values, never shapes, and jitted functions of a world do not recompile.

Padded slots hold a harmless unit circle far from nothing in particular (at the workspace centre)
and are masked out of every sum and product.
"""

import dataclasses
import math
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

import htjax._config  # noqa: F401
from htjax.forest import ROOT, WORKSPACE, attach, build_forest, purge_order
from htjax.shapes import Squircle, as_squircle, beta_np, boundary_points_np, inradius_np, local_np, max_ray_np

DEFAULT_LAMBDA = 10.0  # SPEC §3, validated
# SPEC §2: geometric margin E_i (a floor: forest_to_star.purge_margin raises it to cover the support)
DEFAULT_E = 0.5
DEFAULT_XI = 0.1  # compact purge switch, every depth level (see default_xi)
DEFAULT_DEPTH_CAPACITY = 6
DEFAULT_HEADROOM = 8
# SPEC §3; larger values help goals near the boundary but fold cluttered (1.5: 7 folds)
DEFAULT_RHO0_FACTOR = 1.05


def default_K(n_trees: int) -> float:
    """K = N + 1 (SPEC §5, validated), the strongest obstacle barrier that keeps K > N.

    Measured trade-off (plain normalised descents, 2 cm steps): in 6 random forests of 8 obstacles,
    94% of starts reach the goal at K = N + 1 but 73% at K = 2(N + 1): a weaker barrier lets descents
    fall into the thin layers at concave leaf–parent junctions. In ``hardware`` (goal in a corner)
    a larger K helps instead: 50% at K = 7, 98–100% at K = 14, 88–95% at K = 28 (1500–2000 steps),
    because the workspace term (1 − N/K) ln‖x‖² then keeps descents off the outer boundary. Near
    boundaries φ also rises monotonically only for small K (at K = 4(N + 1) it dips by ~1e-5 first).

    Walls (measured 2026-12-18, ``office``, N = 6): a wall is purged into the outer boundary, so the free
    space along its faces maps near infinity, where φ_P ≈ (1 − N/K) ln‖x‖² plus the goal–obstacle dipole;
    on the obstacles' side away from the goal the radial force points *outwards* up to a valley at distance
    ≈ N|P_G − P̄|/(K − N) (~150 at K = 7), and single-potential descents and robots are carried out to it
    and crawl round it along the wall faces. A larger K pulls the valley in: model-space descents (2,000
    steps, no controller) reach the goal from 69% of 500 starts at K = 7, 85% at 50, 99.8% at 100. Of 256
    rollouts to p1 in 200 s, K = 7: 11.3%, 24: 61%, 50: 75%, 100: 82%, 1000: 90% reach (0 collisions), but
    there the gain comes from the oriented field's goal switch s_d, a function of φ's *value*: a larger K
    lifts φ towards μ almost everywhere, so s_d ≈ 0 and Υ ≈ −∇φ outside a small zone round the goal.
    Measured: K = 50 for ∇φ with s_d read from φ at K = 7: 11.7% reach; K = 7 for ∇φ with s_d read from φ
    at K = 50: 58%; s_d times exp(−‖q − q_G‖²/r²): r = 1 m 27%, r = 0.5 m 62%. Each way of confining the
    dipole slows the harmonic-tree path p2 → d2 (short segments, what missions run) from 19–21 s to
    37–53 s, with 2–4× the turn reversals (r = 1 m: 23.5 s), and at K = 50 the tuning test's cost no
    longer falls; φ's monotone rise at the boundary probes holds at K ≤ 50 only (99.5% at 100, 92% at
    1000). So the default stays N + 1; pass ``K=50`` to :meth:`World.build` for long single-potential
    runs in a walled world. (2026-12-21, with purge supports of uniform width: 12.5% at K = 7, 94.9% at
    K = 50; the tree path p2 → d2 from 4 starts: 22.7–24.0 s, 2.1–2.7 reversals/m at K = 7, 32.3–32.8 s,
    3.9/m at K = 50.)
    """
    return n_trees + 1.0


def default_xi(depth_capacity: int) -> np.ndarray:
    """ξ per depth level d = 0..D−1 of the compact purge switch σ = A/(A + ξ β̂): 0.1 at every level.

    Measured (share of boundary probes where φ rises monotonically to 1, office / cluttered): ξ = 3: 79% /
    99%; 1: 89% / 100%; 0.3: 98% / 100%; 0.1: 100% / 100%; 0.03: 100% / 100% but plain descents in
    ``cluttered`` fall from 72% to 46% (the switch then stays near 1 over most of the support).
    """
    return np.full(depth_capacity, DEFAULT_XI)


class World(eqx.Module):
    """A forest-of-stars world, padded to a fixed capacity.

    Obstacle arrays have leading dimension C (capacity); ``active`` marks real obstacles.
    All lengths in metres; obstacles are stored already inflated by ``robot_radius`` and the
    workspace already deflated by it.
    """

    # workspace squircle (deflated)
    ws_center: Float[Array, "2"]
    ws_half: Float[Array, "2"]
    ws_theta: Float[Array, ""]
    ws_kappa: Float[Array, ""]
    ws_rot: Float[Array, "2"]  # (cos ϑ₀, sin ϑ₀), see htjax.squircles.rotation
    # obstacles (inflated), padded
    centers: Float[Array, "C 2"]
    half: Float[Array, "C 2"]
    theta: Float[Array, " C"]
    kappa: Float[Array, " C"]
    rot: Float[Array, "C 2"]  # (cos ϑ, sin ϑ) per slot: computed once here, not per point inside kernels
    active: Bool[Array, " C"]
    # forest structure (SPEC §2)
    parent: Int[Array, " C"]  # ROOT (-1), WORKSPACE (-2) for walls, else the parent's slot
    depth: Int[Array, " C"]
    tree: Int[Array, " C"]
    p: Float[Array, "C 2"]  # common centre p_i with the parent
    E: Float[Array, " C"]
    support: Float[Array, " C"]  # D_i [m]: leaf i's purge acts within D_i of O_i (see purge_supports)
    order: Int[Array, " C"]  # purge order (slots), deepest leaves first, padded with 0
    order_mask: Bool[Array, " C"]
    rank: Int[Array, " C"]  # position of each slot in the purge order; C for roots and padding
    root_pref: Bool[Array, " C"]  # the slots World.build was asked to root trees at (add_obstacle keeps them)
    # sphere world (SPEC §3)
    sphere_radius: Float[Array, " C"]  # ρ_i for roots, 1 elsewhere
    rho0: Float[Array, ""]
    # parameters
    lam: Float[Array, ""]
    xi: Float[Array, " D"]
    delta: Float[Array, ""]
    K: Float[Array, ""]
    mu: Float[Array, ""]
    robot_radius: Float[Array, ""]
    auto_delta: Bool[Array, ""]
    auto_K: Bool[Array, ""]
    # the bounded point world recentred on the goal (htjax.fields.model_alpha): static, a choice of model made
    # when the world is built (add_obstacle keeps it), so the default chain compiles to exactly the paper's
    recentre: bool = eqx.field(static=True, default=False)

    # ------------------------------------------------------------------ construction

    @classmethod
    def build(
        cls,
        workspace: Squircle,
        obstacles: Sequence[Squircle] = (),
        robot_radius: float = 0.0,
        capacity: int | None = None,
        *,
        depth_capacity: int = DEFAULT_DEPTH_CAPACITY,
        lam: float | None = None,
        xi: Sequence[float] | float | None = None,
        delta: float | None = None,
        K: float | None = None,
        mu: float = 1.0,
        E: float = DEFAULT_E,
        rho0_factor: float = DEFAULT_RHO0_FACTOR,
        recentre: bool = False,
        roots: Sequence[int] | None = None,
    ) -> "World":
        """Build a world from raw (un-inflated) squircles.

        Args:
            workspace: the outer boundary (a Squircle).
            obstacles: the obstacles; overlapping ones form trees, those reaching outside the
                workspace become walls (SPEC §2).
            robot_radius: r_r [m] ≥ 0; obstacles are inflated (:meth:`Squircle.grown`: by r_r and the least
                more that holds every point within r_r of them) and the workspace deflated by r_r.
            capacity: obstacle slots (default: the count plus 8 of head-room).
            depth_capacity: number of ξ levels (static); trees may be at most this deep − 1.
            lam: λ of the star→sphere switches (default 10, SPEC §3).
            xi: ξ per depth level of the purge switch, a float for all levels or a sequence (default 0.1).
            delta: δ of the sphere→point switch (default: half the smallest disk gap, SPEC §4).
            K: the harmonic potential's K > N (default N + 1, see :func:`default_K`).
            mu: μ, the navigation function's value on the boundary.
            E: the purging margin E_i.
            rho0_factor: ρ₀ of the sphere world as a multiple (≥ 1.05, SPEC §3) of the workspace's
                largest ray length.
            recentre: move the goal's image to the centre of the bounded point world by a Möbius map of its
                disk before Ψ (not in the paper; :func:`htjax.fields.model_alpha`): plain descents in worlds
                of walls and no other obstacles then reach the goal far more often; with other obstacles
                less.
            roots: indices into ``obstacles`` of the obstacles to root their trees at (default: each tree's
                largest obstacle; :func:`htjax.forest.build_forest`). One per tree at most, no walls. The root
                is the star a tree's leaves are purged into; choosing it changes the conditioning of φ (not
                its correctness), by a goal-dependent amount.

        Raises:
            ValueError: with the field and value, for any invalid input.
        """
        workspace = as_squircle(workspace)
        try:
            obstacles = [as_squircle(o) for o in obstacles]
        except TypeError:
            raise ValueError(f"obstacles must be a sequence of Squircles, got {obstacles!r}") from None
        r = _nonneg("robot_radius", robot_radius)
        if capacity is None:
            capacity = len(obstacles) + DEFAULT_HEADROOM
        if not isinstance(capacity, int | np.integer) or capacity < max(len(obstacles), 1):
            raise ValueError(f"capacity must be an int ≥ the number of obstacles ({len(obstacles)}), "
                             f"got {capacity!r}")
        if not isinstance(depth_capacity, int) or depth_capacity < 2:
            raise ValueError(f"depth_capacity must be an int ≥ 2, got {depth_capacity!r}")
        ws_in = workspace.inflated(-r)
        obs_in = [o.grown(r) for o in obstacles]
        lam_v = DEFAULT_LAMBDA if lam is None else _pos("lam", lam)
        if xi is None:
            xi_v = default_xi(depth_capacity)
        elif np.ndim(xi) == 0:
            xi_v = np.full(depth_capacity, _pos("xi", xi))
        else:
            xi_v = np.asarray(xi, np.float64).reshape(-1)
            if len(xi_v) > depth_capacity or np.any(~np.isfinite(xi_v)) or np.any(xi_v <= 0):
                raise ValueError(f"xi must be positive, at most depth_capacity={depth_capacity} levels, "
                                 f"got {xi!r}")
            xi_v = np.concatenate([xi_v, np.full(depth_capacity - len(xi_v), xi_v[-1])])
        mu_v = _pos("mu", mu)
        E_v = _pos("E", E)
        delta_v = None if delta is None else _pos("delta", delta)
        K_v = None if K is None else _pos("K", K)
        f = _pos("rho0_factor", rho0_factor)
        if f < 1.05:
            raise ValueError("rho0_factor must be ≥ 1.05 (smaller folds the map, SPEC §3), "
                             f"got rho0_factor={rho0_factor!r}")
        if not isinstance(recentre, bool | np.bool_):
            raise ValueError(f"recentre must be True or False, got recentre={recentre!r}")
        roots_v = _roots("roots", roots)
        return _assemble(
            ws_in, obs_in, r, int(capacity), lam_v, xi_v, delta_v, K_v, mu_v, E_v, f, bool(recentre), roots_v
        )

    # ------------------------------------------------------------------ queries (Python side)

    @property
    def capacity(self) -> int:
        """Number of obstacle slots (static)."""
        return int(self.centers.shape[0])

    @property
    def n_obstacles(self) -> int:
        """Number of real (active) obstacles."""
        return int(np.sum(np.asarray(self.active)))

    @property
    def n_trees(self) -> int:
        """N: number of independent trees (stars after purging), walls excluded."""
        return int(np.sum(np.asarray(self.active) & (np.asarray(self.parent) == ROOT)))

    @property
    def max_depth(self) -> int:
        """Deepest level in the forest."""
        d = np.asarray(self.depth)[np.asarray(self.active)]
        return int(d.max()) if d.size else 0

    def workspace(self) -> Squircle:
        """The (deflated) workspace as a Squircle."""
        return Squircle(
            tuple(np.asarray(self.ws_center)),
            tuple(2 * np.asarray(self.ws_half)),
            float(self.ws_theta),
            float(self.ws_kappa),
        )

    def obstacles(self) -> list[Squircle]:
        """The (inflated) obstacles as Squircles, in slot order."""
        act = np.asarray(self.active)
        c, h, t, k = (np.asarray(x) for x in (self.centers, self.half, self.theta, self.kappa))
        return [Squircle(tuple(c[i]), tuple(2 * h[i]), float(t[i]), float(k[i])) for i in np.flatnonzero(act)]

    def raw_obstacles(self) -> list[Squircle]:
        """The obstacles before inflation by the robot radius."""
        r = float(self.robot_radius)
        return [o.ungrown(r) for o in self.obstacles()]

    def raw_workspace(self) -> Squircle:
        """The workspace before deflation."""
        return self.workspace().inflated(float(self.robot_radius))

    def add_obstacle(self, squircle: Squircle) -> "World":
        """A new world with one more (raw, un-inflated) obstacle; shapes are unchanged.

        The forest is rebuilt (the new obstacle becomes an independent star, a leaf of the tree it
        overlaps, or a wall), and δ, K and the sphere radii follow the automatic rules unless they
        were given explicitly. λ, ξ, μ and E are kept.

        Fast path (:func:`htjax.forest.attach`, ~1–3 ms, plus 0.9 ms median, 2.6 ms p90, to grow a new shape
        by the robot radius, :meth:`Squircle.grown`): the existing forest is kept and only the new
        slot, the purge order, the new root's sphere radius, δ and K change. When the new obstacle
        overlaps several obstacles (or one and the workspace boundary) the forest is rebuilt from
        scratch. Unlike :meth:`build`, a new obstacle larger than the tree it joins stays a leaf, and a new
        leaf's p_i is the centroid of the overlap from a quarter of :meth:`build`'s samples (0.26 against 1.9
        ms), so it lies ~1 mm from a rebuild's and φ differs from a rebuild's by up to ~1e-3 (found by a fuzz
        of random forests, 2026-12-25: 4 of 92 worlds, with the same forest).

        Raises:
            ValueError: the world is full (raise ``capacity``) or the obstacle is invalid.
        """
        sq = as_squircle(squircle)
        if self.n_obstacles >= self.capacity:
            raise ValueError(f"world is full: capacity={self.capacity}; build it with a larger capacity")
        r = float(self.robot_radius)
        fast = _add_fast(self, sq.grown(r))
        if fast is not None:
            return fast
        obs = self.obstacles() + [sq.grown(r)]
        return _assemble(
            self.workspace(),
            obs,
            r,
            self.capacity,
            float(self.lam),
            np.asarray(self.xi),
            None if bool(self.auto_delta) else float(self.delta),
            None if bool(self.auto_K) else float(self.K),
            float(self.mu),
            float(np.asarray(self.E)[0]) if self.capacity else DEFAULT_E,
            float(self.rho0) / max_ray_np(self.workspace()),
            bool(self.recentre),
            np.flatnonzero(np.asarray(self.root_pref)).tolist(),
            strict_roots=False,
        )

    def is_free_np(self, q) -> np.ndarray:
        """Free-space test in NumPy, for validation outside jit: inside the workspace, outside obstacles."""
        q = np.asarray(q, np.float64)
        free = beta_np(q, self.workspace()) < 0
        for o in self.obstacles():
            free &= beta_np(q, o) > 0
        return free


def _add_fast(world: "World", new: Squircle) -> "World | None":
    """``world`` with the inflated obstacle ``new`` in slot n, keeping the forest (None: rebuild needed)."""
    n = world.n_obstacles
    depth = np.asarray(world.depth).copy()
    ws = world.workspace()
    old = world.obstacles()
    att = attach(new, old, depth[:n], ws)
    if att is None:
        return None
    if att.depth >= world.xi.shape[0]:
        raise ValueError(
            f"the forest would be {att.depth} levels deep; build with depth_capacity > {att.depth}"
        )
    parent, tree = np.asarray(world.parent).copy(), np.asarray(world.tree).copy()
    parent[n], depth[n] = att.parent, att.depth
    if att.parent == ROOT:
        tree[n] = tree[:n].max(initial=-1) + 1
    else:
        tree[n] = -1 if att.parent == WORKSPACE else tree[att.parent]
    active = np.arange(world.capacity) <= n
    roots = np.flatnonzero(active & (parent == ROOT))
    radius = np.asarray(world.sphere_radius).copy()
    radius[n] = 0.8 * inradius_np(new) if att.parent == ROOT else 1.0
    centers = np.asarray(world.centers).copy()
    centers[n] = new.center
    delta, K = world.delta, world.K
    if att.parent == ROOT:
        rho0, c0 = float(world.rho0), np.asarray(world.ws_center)
        c, rho = centers[roots], radius[roots]
        gaps = [rho0 - np.hypot(*(c - c0).T) - rho]
        d = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1)) - rho[:, None] - rho[None, :]
        gaps.append(d[np.triu_indices(len(roots), 1)])
        gap = float(np.concatenate(gaps).min())
        if gap <= 0:
            raise ValueError("sphere-world disks overlap: two obstacles' centres are too close")
        if bool(world.auto_delta):
            delta = np.float64(0.5 * gap)
        if bool(world.auto_K):
            K = np.float64(default_K(len(roots)))
        elif float(K) <= len(roots):
            raise ValueError(f"K must exceed the number of trees N={len(roots)}, got K={float(K)}")
    order_n = purge_order(parent[: n + 1], depth[: n + 1])
    order = np.zeros(world.capacity, np.int64)
    order[: len(order_n)] = order_n
    rank = np.full(world.capacity, world.capacity, np.int64)
    rank[order_n] = np.arange(len(order_n))

    def row(a, v):
        a = np.array(a)
        a[n] = v
        return a

    p = row(world.p, att.center_common)
    changes = dict(
        centers=centers, half=row(world.half, new.half), theta=row(world.theta, new.theta),
        rot=row(world.rot, (math.cos(new.theta), math.sin(new.theta))),
        kappa=row(world.kappa, new.s), active=active, parent=parent, depth=depth, tree=tree, p=p,
        order=order, order_mask=np.arange(world.capacity) < len(order_n), rank=rank, sphere_radius=radius,
    )
    changes["support"] = _supports_after_add(world, ws, old + [new], parent, rank, p)
    changes = jax.device_put(dict(changes, delta=np.float64(delta), K=np.float64(K)))  # one batched transfer
    return dataclasses.replace(world, **changes)


def _nonneg(name, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {name}={v!r}") from None
    if not math.isfinite(f) or f < 0:
        raise ValueError(f"{name} must be finite and ≥ 0, got {name}={v!r}")
    return f


def _roots(name, v) -> list[int]:
    if v is None:
        return []
    try:
        ok = all(isinstance(i, int | np.integer) and not isinstance(i, bool | np.bool_) for i in v)
    except TypeError:
        ok = False
    if not ok or isinstance(v, str):
        raise ValueError(f"{name} must be a sequence of obstacle indices, got {name}={v!r}")
    out = [int(i) for i in v]
    if len(set(out)) != len(out):
        raise ValueError(f"{name} must not repeat an index, got {name}={v!r}")
    return out


def _pos(name, v) -> float:
    f = _nonneg(name, v)
    if f <= 0:
        raise ValueError(f"{name} must be > 0, got {name}={v!r}")
    return f


def sphere_geometry(ws: Squircle, roots: list[Squircle], rho0_factor: float = DEFAULT_RHO0_FACTOR):
    """Sphere-world radii ρ_i = 0.8 × inradius, ρ₀ = ``rho0_factor`` × the workspace's largest ray, and
    the automatic δ = ½ × the smallest gap between disks and to the workspace disk (SPEC §3–§4)."""
    rho = np.array([0.8 * inradius_np(o) for o in roots])
    rho0 = rho0_factor * max_ray_np(ws)
    c0 = np.asarray(ws.center)
    gaps = [rho0 - np.hypot(*(np.asarray(o.center) - c0)) - rho[i] for i, o in enumerate(roots)]
    for i in range(len(roots)):
        for j in range(i + 1, len(roots)):
            d = np.hypot(*(np.asarray(roots[i].center) - np.asarray(roots[j].center)))
            gaps.append(d - rho[i] - rho[j])
    gap = min(gaps) if gaps else rho0
    if gap <= 0:
        raise ValueError("sphere-world disks overlap: two obstacles' centres are too close")
    return rho, rho0, 0.5 * gap


def purge_supports(ws: Squircle, obs: list[Squircle], parent, rank, p, capacity: int) -> np.ndarray:
    """D_i per slot [m]: the purge of leaf i moves only points outside O_i but inside O_i grown by D_i on
    every side (SPEC §2, compact switch; :func:`htjax.transforms.forest_to_star.purge_switch`).

    D_i = min(SUPPORT_MAX, SUPPORT_FRACTION × the largest growth that leaves outside every boundary the purge
    must keep in place): every obstacle not yet purged when i is (its parent excepted) and the workspace
    boundary, of which a wall's support may reach only the part that rays from p_i enter through (see
    :func:`_wall_keep`) (512 samples per obstacle, 2,048 on the workspace). A leaf into which no child was
    purged keeps only the *free part* of the obstacles' boundaries, the samples outside every obstacle not yet
    purged when it is (see :func:`_kept_boundaries`). Roots and padded slots get 1 (unused). Measured
    2026-12-21 (plain descents, 3,000 steps of 2 cm, 500 starts): ``cluttered`` 91.6% with the previous
    support {β_i < δ_i}, δ_i = min(2E, ½ min β_i over the kept boundaries), 93.4 / 95.6 / 95.8% with the
    fractions 0.5 / 0.8 / 0.9; 20 random forests (800 steps) 91.5% → 94.8% at 0.8; ``office`` unchanged. The
    free part (2026-12-24, same starts): ``cluttered`` d1 / d2 / d3 / d4 95.8 / 96.4 / 81.8 / 60.2% → 95.8 /
    96.4 / 81.6 / 85.2%, the rest unchanged.
    """
    out = np.ones(capacity)
    bnd = [boundary_points_np(o, N_SUPPORT_SAMPLES) for o in obs]
    cover = _cover_masks(obs, bnd)
    ws_b = boundary_points_np(ws, 4 * N_SUPPORT_SAMPLES)
    for i in range(len(obs)):
        if parent[i] != ROOT:
            out[i] = _leaf_support(i, obs, bnd, cover, ws_b, parent, np.asarray(rank), p[i])
    return out


N_SUPPORT_SAMPLES = 512  # boundary samples per obstacle for the supports (4x on the workspace)
SUPPORT_FRACTION = 0.8  # of the growth at which a leaf's support would touch a boundary to keep
SUPPORT_MAX = 1.0  # [m]
SUPPORT_MIN = 1e-6  # [m]


def touch_growth(sq: Squircle, pts: np.ndarray) -> float:
    """The largest d ≥ 0 such that every point of pts (k, 2) lies outside sq grown by d on every side (inf for
    no points, 0 when a point lies inside sq), by bisection to 1e-14 relative.

    Bracket: grown by d, sq lies inside the rectangle of half-widths a + d and contains the disc of radius
    min(a) + d about its centre, so a point at rectangle distance r (in sq's frame) and centre distance ρ is
    touched at some d in [r, ρ − min(a)]; only points whose r is below the smallest upper bound take part.
    """
    pts = np.asarray(pts, np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return np.inf
    if beta_np(pts, sq).min() <= 0:
        return 0.0
    z = np.abs(np.stack(local_np(pts, sq), axis=-1))
    half = np.asarray(sq.half)
    lower = np.max(z - half, axis=-1)
    upper = np.hypot(*z.T) - half.min()
    hi = float(upper.min())
    pts = pts[lower <= hi]
    lo = max(float(lower.min()), 0.0)
    while hi - lo > 1e-14 * max(hi, 1.0):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if beta_np(pts, sq.inflated(mid)).min() > 0 else (lo, mid)
    return lo


def _support_from_touch(d_touch: float) -> float:
    return float(np.clip(SUPPORT_FRACTION * d_touch, SUPPORT_MIN, SUPPORT_MAX))


def _wall_keep(ws_b: np.ndarray, wall: Squircle, p_i) -> np.ndarray:
    """The workspace boundary samples (counter-clockwise) outside the wall that its purge must leave alone:
    those the ray from p_i (outside the workspace) does not enter the workspace through,
    cos(ray, inward normal) < 0.05. A wall purges into the boundary along rays from p_i, mapping each onto its
    entry point; a boundary point the ray reaches after crossing the workspace (an exit) would be moved inside
    (measured in ``office`` before this rule: by 65 nm, 0.5 m below the wall at (6.77, 1.1))."""
    tangent = np.roll(ws_b, -1, axis=0) - np.roll(ws_b, 1, axis=0)
    inward = np.stack([-tangent[:, 1], tangent[:, 0]], axis=-1)
    ray = ws_b - np.asarray(p_i, np.float64)
    cos = np.sum(ray * inward, axis=-1) / np.maximum(np.hypot(*ray.T) * np.hypot(*inward.T), 1e-300)
    return ws_b[(cos < 0.05) & (beta_np(ws_b, wall) > 0)]


def _cover_masks(obs: list[Squircle], bnd, rows=None) -> dict[int, dict[int, np.ndarray]]:
    """For each obstacle j of ``rows`` (default: all), {k: which samples bnd[j] lie inside or on obs[k]}, over
    the k ≠ j whose bounding disc meets j's (in a forest only parents and children overlap, so each dict holds
    a few entries)."""
    c = np.array([o.center for o in obs], np.float64).reshape(-1, 2)
    r = np.array([np.hypot(*o.half) for o in obs], np.float64)
    out = {}
    for j in range(len(obs)) if rows is None else rows:
        near = np.flatnonzero(np.hypot(*(c - c[j]).T) < r + r[j])
        masks = {int(k): beta_np(bnd[j], obs[k]) <= 0 for k in near if k != j}
        out[j] = {k: m for k, m in masks.items() if m.any()}
    return out


def _kept_boundaries(i, obs, bnd, cover, parent, rank) -> list[np.ndarray]:
    """The obstacles' boundary samples that leaf i's purge must leave in place: those of every obstacle j not
    yet purged when i is (rank_j ≥ rank_i), i and its parent excepted.

    If no child was purged into i, only their *free part*: the samples outside every obstacle not yet purged
    when i is. That is sound: the support is convex and contains p_i, so the segment from a free point in it
    to p_i leaves the union of obstacles through O_i or its parent, and the purge moves the point along that
    free segment only; a sample inside another obstacle is no free point. It enlarges the supports that the
    boundary of a grandparent inside the parent limited (``cluttered``: leaf 17 under its grandparent 5, 7 mm
    → 58 mm). A leaf with children keeps every sample: its children's purges already moved the points near it,
    and enlarging its support compounds theirs (measured 2026-12-24, ``cluttered``, plain descents to d1 from
    500 starts: leaf 16, into which 19 is purged, 9.5 mm → 131 mm took 95.8% → 93.6%; enlarging the other
    leaves with children, 2 and 3, changed no goal's rate)."""
    alive = np.asarray(rank)[: len(obs)] >= rank[i]
    free_only = i not in np.asarray(parent)[: len(obs)]
    out = []
    for j in range(len(obs)):
        if j == i or j == parent[i] or not alive[j]:
            continue
        hidden = np.zeros(len(bnd[j]), bool)
        if free_only:
            for k, m in cover[j].items():
                if alive[k]:
                    hidden |= m
        out.append(bnd[j][~hidden])
    return out


def _leaf_support(i, obs, bnd, cover, ws_b, parent, rank, p_i) -> float:
    """D_i of one leaf i (see :func:`purge_supports`); bnd[j]: boundary samples of obs[j], cover: their
    :func:`_cover_masks`."""
    keep = _kept_boundaries(i, obs, bnd, cover, parent, rank)
    keep.append(_wall_keep(ws_b, obs[i], p_i) if parent[i] == WORKSPACE else ws_b)
    return _support_from_touch(touch_growth(obs[i], np.concatenate(keep)))


def _supports_after_add(world: "World", ws: Squircle, obs: list[Squircle], parent, rank, p) -> np.ndarray:
    """:func:`purge_supports` after obstacle ``new`` = obs[-1] joined in slot n = len(obs) − 1 of ``world``,
    updated rather than recomputed.

    The purge order is stable in slot order, so the existing obstacles keep their relative order, and ``new``
    overlaps at most one obstacle, its parent a (the fast path's condition). An existing leaf i gains kept
    samples only when new is purged after it (rank_n > rank_i): D_i ← min(D_i, the support of new's kept
    samples alone). Its support is recomputed in full when it changes rule instead, i = a (a child was purged
    into it, so it now keeps every sample), or when i keeps only free parts and new hides part of ∂a from it
    (a not yet purged when i is, a ≠ i's parent): new's own free samples then bound D_i as closely as the
    hidden ones did, up to the samples' spacing, and the recomputation keeps the update equal to a rebuild.
    new's own support (if it is a leaf) is computed in full. Equal to the full recomputation (tested); O(n)
    boundary evaluations.
    """
    out = np.asarray(world.support).copy()
    n = len(obs) - 1
    a = int(parent[n])
    bnd_new = boundary_points_np(obs[n], N_SUPPORT_SAMPLES)
    cover_new = _cover_masks(obs, {n: bnd_new}, rows=[n])[n]
    full = None  # every obstacle's samples, ws_b and cover masks: built for the first full recomputation
    children = set(np.asarray(parent)[:n].tolist())
    for i in range(n + 1):
        if parent[i] == ROOT or (i < n and rank[n] < rank[i] and i != a):
            continue
        free_only = i not in children
        if i == n or i == a or (free_only and a >= 0 and rank[a] >= rank[i] and a != parent[i]):
            if full is None:
                bnd = [boundary_points_np(o, N_SUPPORT_SAMPLES) for o in obs[:n]] + [bnd_new]
                full = bnd, _cover_masks(obs, bnd), boundary_points_np(ws, 4 * N_SUPPORT_SAMPLES)
            bnd, cover, ws_b = full
            out[i] = _leaf_support(i, obs, bnd, cover, ws_b, parent, rank, p[i])
            continue
        hidden = np.zeros(len(bnd_new), bool)
        if free_only:
            for k, m in cover_new.items():
                if rank[k] >= rank[i]:
                    hidden |= m
        out[i] = min(out[i], _support_from_touch(touch_growth(obs[i], bnd_new[~hidden])))
    return out


def _assemble(
    ws, obs, r, capacity, lam, xi, delta, K, mu, E, rho0_factor, recentre=False, asked=(), strict_roots=True
) -> World:
    n = len(obs)
    if n > capacity:
        raise ValueError(f"{n} obstacles exceed capacity={capacity}")
    forest = build_forest(obs, ws, asked, strict=strict_roots)
    depth_capacity = len(xi)
    if n and forest.depth.max() >= depth_capacity:
        raise ValueError(
            f"the forest is {int(forest.depth.max())} levels deep; "
            f"build with depth_capacity > {int(forest.depth.max())}"
        )
    roots = [i for i in range(n) if forest.parent[i] == ROOT]
    if K is not None and K <= len(roots):
        raise ValueError(f"K must exceed the number of trees N={len(roots)}, got K={K}")
    rho_roots, rho0, delta_auto = sphere_geometry(ws, [obs[i] for i in roots], rho0_factor)
    pad = capacity - n
    c0 = np.asarray(ws.center, np.float64)

    def padded(vals, fill, shape=()):
        arr = np.asarray(vals, np.float64).reshape((n,) + shape)
        return np.concatenate([arr, np.broadcast_to(np.asarray(fill, np.float64), (pad,) + shape)])

    sphere_radius = np.ones(n)
    sphere_radius[roots] = rho_roots
    order = np.zeros(capacity, np.int64)
    order[: len(forest.purge_order)] = forest.purge_order
    order_mask = np.arange(capacity) < len(forest.purge_order)
    rank = np.full(capacity, capacity, np.int64)
    rank[forest.purge_order] = np.arange(len(forest.purge_order))
    n_trees = len(roots)
    kept_roots = [i for i in asked if 0 <= i < n and forest.parent[i] == ROOT]  # the asked-for roots it has
    f64 = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    i64 = lambda x: jnp.asarray(np.concatenate([np.asarray(x, np.int64), np.full(pad, -1)]))  # noqa: E731
    return World(
        ws_center=f64(c0),
        ws_half=f64(ws.half),
        ws_theta=f64(ws.theta),
        ws_kappa=f64(ws.s),
        ws_rot=f64((math.cos(ws.theta), math.sin(ws.theta))),
        centers=f64(padded([o.center for o in obs], c0, (2,))),
        half=f64(padded([o.half for o in obs], (1.0, 1.0), (2,))),
        theta=f64(padded([o.theta for o in obs], 0.0)),
        kappa=f64(padded([o.s for o in obs], 0.0)),
        rot=f64(padded([(math.cos(o.theta), math.sin(o.theta)) for o in obs], (1.0, 0.0), (2,))),
        active=jnp.asarray(np.arange(capacity) < n),
        parent=i64(forest.parent),
        depth=jnp.asarray(np.concatenate([forest.depth, np.zeros(pad, np.int64)])),
        tree=i64(forest.tree),
        p=f64(padded(forest.center_common, c0, (2,))),
        E=f64(np.full(capacity, E)),
        support=f64(purge_supports(ws, obs, forest.parent, rank, forest.center_common, capacity)),
        order=jnp.asarray(order),
        order_mask=jnp.asarray(order_mask),
        rank=jnp.asarray(rank),
        root_pref=jnp.asarray(np.isin(np.arange(capacity), kept_roots)),
        sphere_radius=f64(padded(sphere_radius, 1.0)),
        rho0=f64(rho0),
        lam=f64(lam),
        xi=f64(xi),
        delta=f64(delta_auto if delta is None else delta),
        K=f64(default_K(n_trees) if K is None else K),
        mu=f64(mu),
        robot_radius=f64(r),
        auto_delta=jnp.asarray(delta is None),
        auto_K=jnp.asarray(K is None),
        recentre=bool(recentre),
    )


__all__ = ["World", "ROOT", "WORKSPACE", "default_xi"]
