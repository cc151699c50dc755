"""Obstacle estimation from lidar scans (SPEC §11, paper §4.1.2 and §4.2.1).

Two perception modes:

* ``oracle`` (the paper's Assumption 2): an obstacle becomes known exactly once any ray hits it
  (:func:`perceive` with ``mode="oracle"``, using the scan's obstacle indices and the true squircles).
* ``estimate``: squircles are fitted to the measured points only (:class:`Mapper`, or :func:`perceive`
  with ``mode="estimate"`` for one scan):

  1. **Clustering** (:func:`cluster_scan`): hits in ray order, split where consecutive points are more
     than ``gap`` apart or a ray misses; hits on the known workspace boundary are dropped.
  2. **Fitting** (:func:`fit_squircles`): nonlinear least squares for (centre, half-widths, ϑ, κ),
     batched over clusters × starting guesses in one jitted kernel with optimistix's
     Levenberg–Marquardt (at most ``N_ITER`` steps). optax has no least-squares solver, and its L-BFGS
     stalled at ~1 mm RMS on noise-free data (IoU 0.87 at 65% coverage) where LM reaches 1e-5 m
     (IoU 0.999). The residual of a point p is the radial distance to the boundary,
     ‖p − c‖ − ρ(n̂) (exact on the boundary, smooth everywhere), plus a penalty on *free-space samples*
     (sensor positions and points along each ray before its hit) that the squircle would cover: the fit
     must stay behind what the lidar saw. Half-widths are a_min + e^u: ``min_width`` for unseen sides.
  3. **Acceptance**: RMS residual ≤ ``fit_tol``. Among comparable fits (RMS within ``comparable`` of the
     best) the smallest is kept: sides the lidar did not see get the minimum width (SPEC §11), instead
     of the deepest box the seen faces allow (which closed the office's passages: one wall face became
     a box 0.6 × its length deep). Being conservative about what was *seen* is the 3 cm margin the
     mission adds.
  4. **Decomposition**: a rejected cluster is split at its largest change of curvature (turning angle
     of the ordered points) and the pieces are fitted again, recursively; so is a fit that would cover
     the robot or a region (``keep_free`` discs): estimates never cover them. A *hollow* fit, one that
     claims much more area than its seen boundary needs (an L-shaped wall corner seen from outside fits
     one box), is replaced by its pieces when they fit with less area (:func:`is_hollow`).
  5. **Refinement and merging** (:class:`Mapper`): points accumulate per tracked obstacle; a new
     cluster lying on or inside a tracked estimate (median signed distance below ``associate``) joins
     it and the estimate is re-fitted from all its points (only when the cluster brings ``min_points``
     new points, farther than ``novel`` from the track's: the same face seen again moves no fit; the
     refit starts from the current estimate); a cluster spanning several estimates (an L corner seen as
     one run of hits) is cut into its runs on each, and only its unexplained runs are new; a refit or
     merge that claims much unseen area with little of its perimeter seen is refused
     (:func:`claims_unseen`); two tracks whose estimates overlap or explain each other's points are merged
     when one squircle fits their union. Otherwise a cluster is a new obstacle (a new star or, when it
     overlaps a known one, a leaf of its tree when added to the world).
"""

import dataclasses
import functools
import itertools
import math
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx

import htjax._config  # noqa: F401
from htjax.forest import overlaps
from htjax.numerics import safe_norm_xy, safe_unit_xy
from htjax.shapes import Squircle, as_squircle, beta_np, interior_samples_np, ray_length_np
from htjax.squircles import ray_length_rot, rotation

# Levenberg–Marquardt steps per fit. Every lane runs to it: replayed on 60 recorded office kernel calls
# (2026-12-19), 67% of the lanes still move their centre > 1 mm between 60 and 200 steps, with or without
# the size term, and with a prior ε(u − u₀), ε = 1e-3–1e-2; 30 steps changes the estimates that
# fit_squircles keeps (IoU with the 60-step ones: median 0.95, 5th percentile 0.28, over 324 fits of an
# office run), so the missions would change: left at 60. Nor does a looser tolerance stop them earlier
# (2026-12-21, 120 recorded calls: 99.1% of the lanes take all 60 steps at rtol 1e-5, atol 1e-8), and
# the Jacobian of the residuals is most of the cost, ~7x the residuals themselves (jax.jacfwd, 6 tangents).
# Since the kernel works on coordinate rows the damped step's solver shows too: Cholesky on the normal
# equations instead of QR, 43 → 31 ms per chunk (2026-12-23; the same within noise on 2026-12-21, before).
N_ITER = 60


@dataclasses.dataclass(frozen=True)
class EstimationConfig:
    """Parameters of the ``estimate`` mode (lengths in metres).

    Attributes:
        gap: consecutive hits farther apart than this start a new cluster.
        min_points: clusters (and split pieces) with fewer points are ignored.
        fit_tol: a fit is accepted when its RMS residual is at most this.
        comparable: fits with RMS ≤ best·(1 + comparable) + 1 mm are comparable; the largest is kept.
        min_width: the smallest full width assumed for a side (unseen sides get at least this).
        max_width: the largest full width of an estimate.
        free_weight: weight of the free-space penalty against the point residuals.
        size_weight: weight [1/m²] of a small area penalty, so that sides nothing constrains shrink to
            ``min_width`` (the paper's minimum width for unseen sides) instead of drifting.
        associate: a cluster joins a tracked estimate when its median distance to it is below this.
        max_splits: recursion depth of decomposition.
        ws_margin: hits within this of the known workspace boundary are the boundary, not obstacles.
        explained: a cluster whose every point lies within this of its track's estimate adds nothing
            (:class:`Mapper` skips the refit: scans of an already mapped obstacle are free).
        hollow: a fit whose area exceeds ``hollow`` × min_width × (length of the seen boundary) claims
            much unseen area (an L-shaped corner seen from outside fits one box): the cluster is split and
            the pieces replace it when they fit and cover less than ``split_area`` of its area.
        split_area: see ``hollow``.
        cover_min: one squircle fitted to the union of two tracks is kept (the tracks merge) when the
            points cover at least this fraction of its boundary, or when its area is at most
            ``merge_area`` × the tracks' areas together (collinear pieces of one wall).
        merge_area: see ``cover_min``.
        near: tracks whose estimates come closer than this are merge candidates (like overlapping ones).
        seen_tol: a boundary point of a track's estimate within this of one of its points was seen
            (:func:`claims_unseen`: refits and merges must not claim much more than the seen boundary).
        seen_min, max_depth: see :func:`claims_unseen`.
        novel: a cluster refits its track only when at least ``min_points`` of its points lie farther
            than this from the track's points, and a seen-through estimate only for free samples this
            far from those seen before (the same face seen again moves no fit).
    """

    gap: float = 0.08
    min_points: int = 5
    fit_tol: float = 0.02
    comparable: float = 0.3
    min_width: float = 0.1
    max_width: float = 3.0
    free_weight: float = 30.0
    size_weight: float = 1e-5
    associate: float = 0.05
    max_splits: int = 3
    ws_margin: float = 0.03
    explained: float = 0.01
    hollow: float = 2.0
    split_area: float = 0.6
    cover_min: float = 0.6
    merge_area: float = 1.5
    near: float = 0.0
    seen_tol: float = 0.03
    seen_min: float = 0.35
    max_depth: float = 0.6
    novel: float = 0.02


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A fitted squircle with its fit error and the points it explains."""

    squircle: Squircle
    rms: float
    points: np.ndarray
    accepted: bool


# ---------------------------------------------------------------------------------------- clustering


def free_samples(scan, n_per_ray: int = 4, margin: float = 0.02) -> np.ndarray:
    """Points the lidar saw to be free: the sensor position and samples along each ray before its end
    (before the hit minus ``margin`` + 3σ-free slack for hits, the whole range for misses)."""
    p = np.asarray(scan.pose[:2])
    r = np.asarray(scan.ranges)
    hit = np.asarray(scan.hit)
    a = np.asarray(scan.angles)
    d = np.stack([np.cos(a), np.sin(a)], -1)
    end = np.where(hit, np.maximum(r - margin, 0.0), r)
    f = (np.arange(1, n_per_ray + 1) / n_per_ray)[None, :]
    pts = p + (end[:, None] * f)[..., None] * d[:, None, :]
    return np.concatenate([p[None], pts.reshape(-1, 2)])


def cluster_scan(
    scan, workspace: Squircle | None = None, config: EstimationConfig = EstimationConfig()
) -> list[np.ndarray]:
    """Clusters of obstacle hits, each an (n, 2) array in ray order (SPEC §11, step 1).

    Rays that miss, and hits on the known ``workspace`` boundary, separate clusters; so does a jump of
    more than ``config.gap`` between consecutive hits. The scan's ring is cut at a miss, so a cluster
    crossing angle 0 stays whole.
    """
    pts = np.asarray(scan.points)
    use = np.asarray(scan.hit).copy()
    if workspace is not None:
        use &= _distance_np(pts, workspace, inside_positive=True) > config.ws_margin
    n = len(pts)
    if not use.any():
        return []
    start = int(np.flatnonzero(~use)[0]) + 1 if (~use).any() else 0
    order = (start + np.arange(n)) % n
    clusters, cur = [], []
    for k in order:
        if use[k] and (not cur or np.hypot(*(pts[k] - pts[cur[-1]])) <= config.gap):
            cur.append(k)
            continue
        if len(cur) >= config.min_points:
            clusters.append(pts[cur])
        cur = [k] if use[k] else []
    if len(cur) >= config.min_points:
        clusters.append(pts[cur])
    return clusters


def _distance_np(q, sq: Squircle, inside_positive: bool = False) -> np.ndarray:
    """Radial distance ‖q − c‖ − ρ(n̂) to a squircle's boundary (> 0 outside; sign flipped if asked)."""
    d = np.asarray(q, np.float64) - np.asarray(sq.center)
    r = np.hypot(d[..., 0], d[..., 1])
    n = d / np.maximum(r, 1e-12)[..., None]
    out = r - ray_length_np(n, sq)
    return -out if inside_positive else out


def turning_angles(points: np.ndarray, w: int = 2) -> np.ndarray:
    """Curvature proxy per ordered point: the turning angle between the chords to the w-th neighbours."""
    n = len(points)
    out = np.zeros(n)
    if n < 2 * w + 1:
        return out
    a = points[w:-w] - points[: -2 * w]
    b = points[2 * w :] - points[w:-w]
    ang = np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.sum(a * b, axis=-1))
    out[w:-w] = ang
    return out


def split_point(points: np.ndarray) -> int:
    """Where to cut an ordered cluster: the largest change of turning angle (else the middle)."""
    n = len(points)
    t = turning_angles(points)
    change = np.abs(np.diff(t))
    lo, hi = 3, n - 3
    if hi <= lo:
        return n // 2
    k = lo + int(np.argmax(change[lo:hi]))
    return k + 1 if change[k] > 0.2 else n // 2


# ---------------------------------------------------------------------------------------- fitting


def _unpack(u, a_min, a_max):
    a = jnp.minimum(a_min + jnp.exp(u[2:4]), a_max)
    return u[:2], a, u[4], 0.99 * jax.nn.sigmoid(u[5])


def _radial(q, c, a, th, k):
    """‖q − c‖ − ρ(n̂), the signed radial distance to the boundary, at points q as coordinate rows (2, P).

    The points come as rows x and y, not as (P, 2): XLA:CPU vectorises the contiguous rows, where a minor
    axis of 2 under vmap is strided (measured 2026-12-21 on an office run's fits: the LM kernel 1.5-1.7x
    faster)."""
    dx, dy = q[0] - c[0], q[1] - c[1]
    return safe_norm_xy(dx, dy) - ray_length_rot(safe_unit_xy(dx, dy), a, rotation(th), k)


def _residuals(u, data):
    """Residual vector of one fit: point residuals, free-space violations, the small area term.
    Points and free samples are coordinate rows (2, P) and (2, F) (:func:`_radial`)."""
    pts, pmask, free, fmask, a_max, a_min, w_free, w_size = data
    c, a, th, k = _unpack(u, a_min, a_max)
    scale = 1.0 / jnp.sqrt(jnp.maximum(jnp.sum(pmask), 1.0))
    res = _radial(pts, c, a, th, k)
    inside = jax.nn.relu(-_radial(free, c, a, th, k))
    return jnp.concatenate(
        [pmask * res * scale, jnp.sqrt(w_free) * fmask * inside * scale, jnp.sqrt(w_size * a[0] * a[1])[None]]
    )


@eqx.filter_jit
def _fit_batch(u0, pts, pmask, free, fmask, a_max, a_min, w_free, w_size):
    """Levenberg–Marquardt (optimistix) from every start u0 (B, 6) on its padded data (points (B, 2, P) and
    free samples (B, 2, F) as coordinate rows, masks (B, P) and (B, F)), half-widths in [a_min, a_max (B,)],
    at most ``N_ITER`` steps; returns (u, rms, largest free-space violation).

    Each damped step solves (JᵀJ + λI) δ = −Jᵀr by Cholesky (lx.Normal) instead of optimistix's default QR
    of the stacked (P + F + 1) × 6 system: the same iterates to ~1e-9 (a 6 × 6 system, damped, in float64),
    1.39x faster per chunk (office's wall scan from the start pose, 36 lanes, 2026-12-23: 43.6 → 31.4 ms)."""
    solver = optx.LevenbergMarquardt(rtol=1e-9, atol=1e-12, linear_solver=lx.Normal(lx.Cholesky()))

    def one(u0, pts, pmask, free, fmask, a_max):
        data = (pts, pmask, free, fmask, a_max, a_min, w_free, w_size)
        sol = optx.least_squares(_residuals, solver, u0, args=data, max_steps=N_ITER, throw=False)
        u = jnp.where(jnp.all(jnp.isfinite(sol.value)), sol.value, u0)
        c, a, th, k = _unpack(u, a_min, a_max)
        res = _radial(pts, c, a, th, k)
        rms = jnp.sqrt(jnp.sum(pmask * res**2) / jnp.maximum(jnp.sum(pmask), 1.0))
        ins = jax.nn.relu(-_radial(free, c, a, th, k))
        return u, rms, jnp.max(fmask * ins)

    return jax.vmap(one)(u0, pts, pmask, free, fmask, a_max)


MAX_POINTS = 128  # points per fit (larger clusters are thinned evenly)
MAX_FREE = 256  # free-space samples per fit (the nearest to the cluster)
MAX_CLUSTERS = 8  # recent clusters a track keeps for decomposition
#: LM starts per kernel call: batches run in chunks of this size, so the kernel compiles once (each
#: batch size compiled ~10 s on 2 cores; a chunk of 16 runs in ~0.07-0.15 s; cost grows with the lanes:
#: a chunk of 8 costs ~0.65x one of 16). The chunks run one after the other:
#: two concurrent executions of this LM kernel (htjax._config.map_chunks) deadlock XLA:CPU in
#: block_until_ready (reproduced 2026-12-18 with the kernel alone from two threads; the Eigen intra-op
#: pool's re-entry deadlock, avoided only by the process-wide --xla_cpu_multi_thread_eigen=false)
CHUNK = 16


def _thin(points: np.ndarray, m: int) -> np.ndarray:
    return points if len(points) <= m else points[np.linspace(0, len(points) - 1, m).round().astype(int)]


def _nearest(free: np.ndarray, points: np.ndarray, m: int) -> np.ndarray:
    if len(free) <= m:
        return free
    # distance to the nearest of every 4th point: min then sqrt (bit for bit the minimum of the norms,
    # sqrt being monotone and correctly rounded) without the (n, k, 2) intermediate
    p = points[::4]
    dx = free[:, 0, None] - p[None, :, 0]
    dy = free[:, 1, None] - p[None, :, 1]
    d = np.sqrt(np.min(dx * dx + dy * dy, axis=1))
    return free[np.argpartition(d, m)[:m]]


def _starts(points: np.ndarray, origin: np.ndarray, a_min: float) -> np.ndarray:
    """Starting guesses (S, 6) for one cluster: PCA axes, behind the points as seen from ``origin``.

    12 starts: the principal angle and the angle + π/4, each with a slab behind the points, a square and a
    face, at two curvatures. Of the 278 fits of new clusters in an office estimate run (seed 1, 2026-12-21),
    the kept fit came from a start at the principal angle in 230 and from one at + π/4 in 48: the six extra
    starts change a sixth of the estimates, so they stay (they are a fifth of a run's LM lanes)."""
    m = points.mean(axis=0)
    cov = np.cov((points - m).T) if len(points) > 2 else np.eye(2)
    w, v = np.linalg.eigh(cov + 1e-12 * np.eye(2))
    e1 = v[:, 1]
    ang = math.atan2(e1[1], e1[0])
    proj = (points - m) @ v
    L = max(np.ptp(proj[:, 1]) / 2, a_min)
    W = max(np.ptp(proj[:, 0]) / 2, a_min)
    n = m - origin
    n = n / max(np.linalg.norm(n), 1e-9)
    out = []
    for off in (0.0, math.pi / 4):
        for depth, (ax, ay) in ((W + a_min, (L, W + a_min)), (L, (L, L)), (0.0, (L, max(W, a_min)))):
            c = m + n * depth
            for kap in (0.6, 0.95):
                logit = math.log(kap / 0.99 / (1 - kap / 0.99))
                out.append(
                    [
                        c[0],
                        c[1],
                        math.log(max(ax - a_min, 1e-3)),
                        math.log(max(ay - a_min, 1e-3)),
                        ang + off,
                        logit,
                    ]
                )
    return np.asarray(out)


def _u_of(sq: Squircle, a_min: float, shrink: float = 1.0) -> np.ndarray:
    """The fit parameters u (6,) of a squircle (the inverse of :func:`_to_squircle`), its half-widths
    scaled by ``shrink`` (at least ``a_min`` + 1 mm)."""
    a = np.maximum(shrink * np.asarray(sq.half), a_min + 1e-3)
    k = min(max(sq.s, 0.01), 0.98) / 0.99
    return np.array([*sq.center, *np.log(a - a_min), sq.theta, math.log(k / (1 - k))])


def _refit_starts(points: np.ndarray, origin: np.ndarray, a_min: float, init: Squircle) -> np.ndarray:
    """Starting guesses for a refit (R, 6): the current estimate, the current estimate shrunk (the
    smallest fit the new points allow is sought), and the three PCA starts at the principal angle with
    the sharper corner (:func:`_starts`: a face, a slab behind it, a box) for a changed shape; 5 instead
    of 12 LM starts."""
    pca = _starts(points, origin, a_min)[[1, 3, 5]]
    return np.concatenate([_u_of(init, a_min)[None], _u_of(init, a_min, 0.7)[None], pca])


def fit_squircles(
    clusters: Sequence[np.ndarray],
    free: Sequence[np.ndarray],
    origins: Sequence[np.ndarray],
    config: EstimationConfig = EstimationConfig(),
    init: Sequence[Squircle | None] | None = None,
) -> list[Estimate]:
    """Fit one squircle per cluster (SPEC §11, steps 2–3), batched over clusters × starts in JAX.

    Args:
        clusters: (n_i, 2) measured points per cluster.
        free: (m_i, 2) free-space samples per cluster (sensor positions, samples along rays).
        origins: (2,) a sensor position per cluster (for the starting guesses).
        init: per cluster, a current estimate to refine (fewer LM starts, :func:`_refit_starts`), or None
            (the 12 starts of :func:`_starts`).

    Returns:
        One :class:`Estimate` per cluster: the smallest among the comparable fits.
    """
    if not clusters:
        return []
    a_min = config.min_width / 2
    init = [None] * len(clusters) if init is None else list(init)
    starts = [
        _starts(p, np.asarray(o), a_min) if q is None else _refit_starts(p, np.asarray(o), a_min, q)
        for p, o, q in zip(clusters, origins, init, strict=True)
    ]
    counts = np.array([len(st) for st in starts])
    first = np.concatenate([[0], np.cumsum(counts)])
    # fixed padded sizes (one compiled kernel per batch bucket): thin out large point sets evenly and
    # keep the free samples nearest to each cluster
    clusters = [_thin(p, MAX_POINTS) for p in clusters]
    free = [_nearest(f, p, MAX_FREE) for f, p in zip(free, clusters, strict=True)]
    P, F = MAX_POINTS, MAX_FREE
    B = int(first[-1])
    Bp = -(-B // CHUNK) * CHUNK  # whole chunks: one compiled kernel for every batch

    def pad(arrs, size):
        out = np.zeros((len(arrs), size, 2))
        mask = np.zeros((len(arrs), size))
        for i, a in enumerate(arrs):
            out[i, : len(a)] = a
            out[i, len(a) :] = a[0] if len(a) else 0.0
            mask[i, : len(a)] = 1.0
        return np.swapaxes(out, 1, 2), mask  # coordinate rows (n, 2, size): see _radial

    pts, pmask = pad(clusters, P)
    fr, fmask = pad([f if len(f) else np.zeros((1, 2)) for f in free], F)
    rep = lambda x: np.repeat(x, counts, axis=0)  # noqa: E731
    u0 = np.concatenate(starts)
    a_max = np.array([_max_half(p, config) for p in clusters])
    args = [u0, rep(pts), rep(pmask), rep(fr), rep(fmask), rep(a_max)]
    args = [np.concatenate([a, np.repeat(a[:1], Bp - B, axis=0)]) for a in args]
    w = (config.free_weight, config.size_weight)
    res = [_fit_batch(*(jnp.asarray(a[k : k + CHUNK]) for a in args), a_min, *w) for k in range(0, Bp, CHUNK)]
    u, rms, pen = (np.concatenate([np.asarray(r[i]) for r in res])[:B] for i in range(3))
    out = []
    for i, p in enumerate(clusters):
        sl = slice(first[i], first[i + 1])
        # violations of free space count as error; then the largest of the comparable fits
        err = np.sqrt(rms[sl] ** 2 + pen[sl] ** 2)
        best = err.min()
        cand = np.flatnonzero(err <= best * (1 + config.comparable) + 1e-3)
        sqs = [_to_squircle(u[sl][j], config, a_max[i]) for j in cand]
        j = int(np.argmin([s.size[0] * s.size[1] for s in sqs]))
        out.append(Estimate(sqs[j], float(err[cand[j]]), p, bool(err[cand[j]] <= config.fit_tol)))
    return out


def _max_half(points: np.ndarray, config: EstimationConfig) -> float:
    """The largest half-width of a fit: 0.6 × the cluster's diameter + the minimum half-width, at most
    ``max_width``/2 (a side is never much longer than what was seen of the obstacle)."""
    diam = float(np.hypot(*np.ptp(points, axis=0)))
    return min(0.6 * diam + config.min_width / 2, config.max_width / 2)


def _to_squircle(u, config, a_max) -> Squircle:
    with np.errstate(over="ignore"):  # exp overflows to inf for far-off u: a = a_max, k = 0 (the limits)
        a = np.minimum(config.min_width / 2 + np.exp(u[2:4]), a_max)
        k = 0.99 / (1 + np.exp(-u[5]))
    return Squircle(
        (float(u[0]), float(u[1])),
        (2 * float(a[0]), 2 * float(a[1])),
        float(math.remainder(u[4], math.pi)),
        float(min(k, 0.99)),
    )


# ---------------------------------------------------------------------------------------- decomposition


def covers(sq: Squircle, keep_free: Sequence[tuple[float, float, float]]) -> bool:
    """True when ``sq`` reaches into any disc (x, y, r) of ``keep_free`` (the robot, regions)."""
    return any(_distance_np(np.array([x, y]), sq) < r for x, y, r in keep_free)


def estimate_clusters(
    clusters, free_pts, origin, keep_free=(), config: EstimationConfig = EstimationConfig(), depth: int = 0
) -> list[Estimate]:
    """Fit, accept, and split rejected, hollow or robot/region-covering fits recursively (SPEC §11,
    steps 2–4)."""
    groups = _estimate_groups(clusters, free_pts, origin, keep_free, config, depth)
    return [e for group in groups for e in group]


def seen_length(points: np.ndarray) -> float:
    """Length of the polyline through ordered cluster points (the boundary the lidar saw)."""
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T))) if len(points) > 1 else 0.0


def is_hollow(e: Estimate, points: np.ndarray, config: EstimationConfig) -> bool:
    """True when the fit claims much more area than the seen boundary needs: area >
    ``hollow`` × min_width × seen length (a face is a slab min_width deep; an L seen from outside
    fits a box as deep as its arms are long)."""
    s = e.squircle
    return s.size[0] * s.size[1] > config.hollow * config.min_width * seen_length(points)


def seen_boundary(sq: Squircle, points: np.ndarray, tol: float = 0.03, n: int = 256) -> float:
    """Length [m] of ``sq``'s boundary the points explain: the boundary polygon's (n vertices, equally
    spaced in angle) edges whose both ends lie within ``tol`` of a point (order-free, unlike
    :func:`seen_length`: for the accumulated points of a track)."""
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return 0.0
    b = sq.boundary(n)
    near = cKDTree(np.asarray(points, np.float64)).query(b, distance_upper_bound=tol)[0] <= tol
    seg = np.hypot(*(np.roll(b, -1, axis=0) - b).T)
    return float(np.sum(seg[near & np.roll(near, -1)]))


def claims_unseen(sq: Squircle, points: np.ndarray, config: EstimationConfig) -> bool:
    """True when ``sq`` claims much more area than its seen boundary needs, area > ``hollow`` ×
    min_width × :func:`seen_boundary` (a seen face stands for a slab min_width deep), and the points
    explain less than ``seen_min`` of its perimeter. The order-free twin of :func:`is_hollow`, for
    refits and merges: points of a neighbour's corner that join a track would otherwise grow its
    estimate into a box over unseen space (in ``cluttered``: one face and a neighbour's tip, 26% of the
    box's perimeter, closed the passage to d4). A true box seen on two adjacent faces explains about
    half of its perimeter and is kept (measured: ≥ 38% for every other estimate of ``cluttered`` and
    ``office``) unless some of its inside lies farther than ``max_depth`` from every point: two walls
    of an L seen from outside look like a box's corner, and in ``office`` (seed 1) the box over such an
    L (1.68 × 0.79, 0.81 m deep) closed the way into d2's room; correct estimates measured ≤ 0.54 m."""
    from scipy.spatial import cKDTree

    area = sq.size[0] * sq.size[1]
    seen = seen_boundary(sq, points, config.seen_tol)
    if area <= config.hollow * config.min_width * seen:
        return False
    b = sq.boundary(256)
    if seen < config.seen_min * float(np.sum(np.hypot(*(np.roll(b, -1, axis=0) - b).T))):
        return True
    # seen on two adjacent faces, like a box corner: a box deeper than max_depth behind them is an L
    depth = cKDTree(np.asarray(points, np.float64)).query(interior_samples_np(sq, 64, 12))[0].max()
    return bool(depth > config.max_depth)


def _estimate_groups(clusters, free_pts, origin, keep_free, config, depth) -> list[list[Estimate]]:
    """One list of estimates per cluster: its fit, or the fits of its pieces (split at the largest change
    of curvature, recursively) when the fit is rejected, covers a ``keep_free`` disc, or is hollow and
    the pieces fit with less than ``split_area`` of its area."""
    if not clusters:
        return []
    free_each = [_near(free_pts, c) for c in clusters]
    fits = fit_squircles(clusters, free_each, [origin] * len(clusters), config)
    out: list[list[Estimate]] = []
    todo, pieces = [], []
    for i, (c, e) in enumerate(zip(clusters, fits, strict=True)):
        bad = (not e.accepted) or covers(e.squircle, keep_free)
        splittable = depth < config.max_splits and len(c) >= 2 * config.min_points
        if not bad and not (splittable and is_hollow(e, c, config)):
            out.append([e])
            continue
        if splittable:
            k = split_point(c)
            parts = [p for p in (c[:k], c[k:]) if len(p) >= config.min_points]
            todo.append((i, len(pieces), len(parts)))
            pieces += parts
            out.append([])
        elif not covers(e.squircle, keep_free):
            out.append([e])  # kept but flagged: accepted=False
        else:
            out.append([])
    if pieces:
        sub = _estimate_groups(pieces, free_pts, origin, keep_free, config, depth + 1)
        for i, j, n in todo:
            parts = [e for g in sub[j : j + n] for e in g]
            e = fits[i]
            if e.accepted and not covers(e.squircle, keep_free):  # hollow: the pieces if they fit tighter
                area = sum(p.squircle.size[0] * p.squircle.size[1] for p in parts)
                ok = parts and all(p.accepted for p in parts)
                tighter = area < config.split_area * e.squircle.size[0] * e.squircle.size[1]
                out[i] = parts if ok and tighter else [e]
            else:
                out[i] = parts
    return out


def _dedup(pts: np.ndarray, cell: float = 0.02) -> np.ndarray:
    """One point per ``cell``-sized grid cell (free samples accumulate over scans: bounded by area)."""
    if len(pts) < 2:
        return pts
    ij = np.floor(pts / cell).astype(np.int64)
    ij -= ij.min(axis=0)
    # one int64 key per cell (a bijection of the cell pairs present): np.unique of a 1-D array sorts
    # ~10x faster than of rows (axis=0); the first point of each cell is kept either way (stable sort)
    _, idx = np.unique(ij[:, 0] * (ij[:, 1].max() + 1) + ij[:, 1], return_index=True)
    return pts[np.sort(idx)]


def _novel(q: np.ndarray, known: np.ndarray, d: float) -> np.ndarray:
    """(len(q),) True where a point of q lies farther than d from every point of ``known``."""
    from scipy.spatial import cKDTree

    if len(known) == 0:
        return np.ones(len(q), bool)
    return cKDTree(known).query(q, distance_upper_bound=d)[0] > d


def _near(free_pts: np.ndarray, cluster: np.ndarray, pad: float = 1.0) -> np.ndarray:
    m = cluster.mean(axis=0)
    r = np.max(np.hypot(*(cluster - m).T)) + pad
    return free_pts[np.hypot(*(free_pts - m).T) < r]


# ---------------------------------------------------------------------------------------- perception


@dataclasses.dataclass
class Track:
    """An estimated obstacle followed over scans: its points, free samples, current fit and version."""

    id: int
    estimate: Estimate
    points: np.ndarray
    free: np.ndarray
    origin: np.ndarray
    version: int = 0
    clusters: list = dataclasses.field(default_factory=list)  # recent ordered clusters (decomposition)
    free_dedup: bool = False  # free is one sample per 2-cm cell already (:func:`_dedup`)

    @property
    def squircle(self) -> Squircle:
        return self.estimate.squircle


class Mapper:
    """Online estimation over many scans (SPEC §11; paper §4.2.1): cluster, associate, refine, split.

    Example::

        mapper = Mapper(workspace=world.raw_workspace(), keep_free=[(x, y, r)])
        changed = mapper.update(scan)          # tracks that are new or re-fitted
        [t.squircle for t in mapper.tracks]
    """

    def __init__(
        self, workspace: Squircle | None = None, keep_free=(), config: EstimationConfig = EstimationConfig()
    ):
        self.workspace = workspace
        self.keep_free = list(keep_free)
        self.config = config
        self.tracks: list[Track] = []
        self._next = 0
        self._failed: set[frozenset] = set()  # track versions whose union no squircle fits
        self._unions: dict[frozenset, Estimate] = {}  # union fits batched ahead (:meth:`_prefit`)

    def update(self, scan, keep_free=None) -> list[Track]:
        """Add one scan; returns the tracks that are new or were re-fitted (``version`` incremented).

        A cluster joins the track it lies on and the track is re-fitted with it; when no squircle fits
        the track's points with the cluster, the cluster is estimated on its own instead (a new obstacle
        next to the track, e.g. the other arm of an L). A track the lidar saw through (free samples
        inside its estimate) that no longer fits its own points is decomposed: its recent clusters are
        estimated again, with all the free space seen so far, and the pieces replace it."""
        keep = self.keep_free if keep_free is None else list(keep_free)
        cfg = self.config
        origin = np.asarray(scan.pose[:2])
        free = free_samples(scan)
        changed: dict[int, Track] = {}
        seen_through: set[int] = set()
        for t in self.tracks:
            near = _near(free, t.points)
            if len(near):
                inside = near[_distance_np(near, t.squircle) < -cfg.explained]
                if len(inside) and _novel(inside, t.free, cfg.novel).any():
                    changed[t.id] = t  # the lidar saw through part of the estimate: refit it smaller
                    seen_through.add(t.id)
            if len(near) or not t.free_dedup:  # _dedup is idempotent: nothing new, nothing to do
                t.free, t.free_dedup = _dedup(np.concatenate([t.free, near])), True
        fresh = []
        joined: dict[int, list[np.ndarray]] = {}
        for c, t in self._assign(cluster_scan(scan, self.workspace, cfg)):
            if t is None:
                fresh.append(c)
            elif (np.max(np.abs(_distance_np(c, t.squircle))) > cfg.explained
                  and _novel(c, t.points, cfg.novel).sum() >= cfg.min_points):  # news: refit with them
                joined.setdefault(t.id, []).append(c)
                changed[t.id] = t
            # else: every point lies on the current estimate already, or next to points the estimate was
            # fitted to (a view of the same face again): a refit would not move it
        # refit the tracks that received points or were seen through, all at once
        broken: list[Track] = []
        if changed:
            ts = list(changed.values())
            pts = [np.concatenate([t.points, *joined.get(t.id, [])]) for t in ts]
            fits = fit_squircles(pts, [t.free for t in ts], [t.origin for t in ts], cfg,
                                 init=[t.squircle for t in ts])
            for t, p, e in zip(ts, pts, fits, strict=True):
                if e.accepted and not covers(e.squircle, keep) and not claims_unseen(e.squircle, p, cfg):
                    t.estimate, t.points, t.version = e, _dedup(p, 0.005), t.version + 1
                    t.clusters = (t.clusters + joined.get(t.id, []))[-MAX_CLUSTERS:]
                    continue
                fresh += joined.get(t.id, [])  # the new points are something else
                if t.id in seen_through:
                    broken.append(t)
                del changed[t.id]
        for t in broken:  # decompose: re-estimate its recent clusters against all the free space seen
            self.tracks.remove(t)
            for e in estimate_clusters(t.clusters, t.free, t.origin, keep, cfg):
                if e.accepted:
                    n = self._new_track(e, _near(t.free, e.points), t.origin)
                    changed[n.id] = n
        if fresh:
            for e in estimate_clusters(fresh, free, origin, keep, cfg):
                if e.accepted:
                    n = self._new_track(e, _near(free, e.points), origin)
                    changed[n.id] = n
        for t in self._merge(list(changed.values()), keep):
            changed[t.id] = t
        return [t for t in changed.values() if t in self.tracks]

    def _new_track(self, e: Estimate, free: np.ndarray, origin: np.ndarray) -> Track:
        t = Track(self._next, e, e.points, free, origin, clusters=[e.points])
        self._next += 1
        self.tracks.append(t)
        return t

    def _merge(self, changed: list[Track], keep) -> list[Track]:
        """Merge a changed track with the tracks near it (overlapping, closer than ``near``, or explaining
        its points: the same obstacle seen in pieces) when one squircle fits their union tightly
        (:meth:`_fits_union`): first pairwise, then all of them at once (the faces of one box seen one by
        one). Returns the merged tracks."""
        merged = []
        cands_of = {t.id: [o for o in self.tracks if o is not t and self._related(t, o)]
                    for t in changed if t in self.tracks}
        self._prefit([[o, t] for t in changed if t.id in cands_of for o in cands_of[t.id]])
        for t in changed:
            if t not in self.tracks:
                continue
            cands = [o for o in self.tracks if o is not t and self._related(t, o)]
            for o in cands:
                e = self._fits_union([o, t], keep)
                if e is not None:
                    self._absorb(o, [t], e)
                    merged.append(o)
                    break
            else:
                if len(cands) >= 2:
                    e = self._fits_union([*cands, t], keep)
                    if e is not None:
                        self._absorb(cands[0], [*cands[1:], t], e)
                        merged.append(cands[0])
        self._unions.clear()
        return merged

    def _prefit(self, groups: list[list[Track]]) -> None:
        """Fit the unions of the given track groups in one batch (for :meth:`_fits_union`)."""
        todo = {}
        for g in groups:
            key = frozenset((t.id, t.version) for t in g)
            if key not in self._failed and key not in self._unions:
                todo[key] = g
        if len(todo) < 2:
            return
        gs = list(todo.values())
        fits = fit_squircles([np.concatenate([t.points for t in g]) for g in gs],
                             [np.concatenate([t.free for t in g]) for g in gs], [g[0].origin for g in gs],
                             self.config, init=[_largest(g) for g in gs])
        self._unions.update(zip(todo, fits, strict=True))

    def _related(self, t: Track, o: Track) -> bool:
        cfg = self.config
        d_to = np.median(_distance_np(t.points, o.squircle))
        d_from = np.median(_distance_np(o.points, t.squircle))
        if min(d_to, d_from) < cfg.associate:
            return True
        if cfg.near > 0:
            return overlaps(o.squircle.inflated(cfg.near / 2), t.squircle.inflated(cfg.near / 2))
        return overlaps(o.squircle, t.squircle)

    def _fits_union(self, tracks: list[Track], keep) -> Estimate | None:
        """One squircle for the tracks' points together, or None: it must fit (RMS, free space), cover no
        ``keep_free`` disc, and either have ``cover_min`` of its boundary seen or an area at most
        ``merge_area`` × the tracks' areas together (else it claims unseen area: an L is no box)."""
        cfg = self.config
        key = frozenset((t.id, t.version) for t in tracks)
        if key in self._failed:  # tried with these very estimates: no need to fit again
            return None
        pts = np.concatenate([t.points for t in tracks])
        e = self._unions.get(key)
        if e is None:
            fr = np.concatenate([t.free for t in tracks])
            e = fit_squircles([pts], [fr], [tracks[0].origin], cfg, init=[_largest(tracks)])[0]
        if e.accepted and not covers(e.squircle, keep) and not claims_unseen(e.squircle, pts, cfg):
            area = e.squircle.size[0] * e.squircle.size[1]
            parts = sum(t.squircle.size[0] * t.squircle.size[1] for t in tracks)
            seen = boundary_coverage(e.squircle, pts, tol=0.03)
            if area <= cfg.merge_area * parts or seen >= cfg.cover_min:
                return e
        self._failed.add(key)
        return None

    def _absorb(self, o: Track, others: list[Track], e: Estimate) -> None:
        o.points = np.concatenate([o.points, *[t.points for t in others]])
        o.free, o.free_dedup = _dedup(np.concatenate([o.free, *[t.free for t in others]])), True
        o.estimate, o.version = e, o.version + 1
        o.clusters = (o.clusters + [c for t in others for c in t.clusters])[-MAX_CLUSTERS:]
        for t in others:
            self.tracks.remove(t)

    def _assign(self, clusters: list[np.ndarray]) -> list[tuple[np.ndarray, Track | None]]:
        """(points, track or None) for the clusters of a scan. A cluster joins the track it lies on
        (smallest median signed distance, if below ``associate``), except its runs of consecutive points
        that lie on another track, which join that one; a cluster on no track keeps its runs on tracks
        apart from the rest, which is new (runs shorter than ``min_points`` join the longer neighbour).
        One cluster often spans two obstacles (the two arms of an L corner, a wall and a box against it): as
        a whole it matched only one of them or neither, the refit with the other's points failed, and the
        cluster was fitted afresh at every scan (office, seed 1: 194 of 239 new clusters repeated an
        earlier one, each fitted and split again into the same pieces)."""
        if not self.tracks:
            return [(c, None) for c in clusters]
        out = []
        for c in clusters:
            d = np.stack([_distance_np(c, o.squircle) for o in self.tracks])  # (tracks, n): inside < 0
            med = np.median(d, axis=1)
            i = int(np.argmin(med))
            t = self.tracks[i] if med[i] < self.config.associate else None
            best = np.argmin(d, axis=0)
            label = np.where(d[best, np.arange(len(c))] < self.config.associate, best, -1)
            if t is not None:
                label[label < 0] = i  # its news: points beyond its estimate
            runs = _runs(label, self.config.min_points)
            if len(runs) == 1:
                out.append((c, t))
                continue
            out += [(c[a:b], None if lab < 0 else self.tracks[lab]) for a, b, lab in runs
                    if b - a >= self.config.min_points]
        return out


def _runs(label: np.ndarray, min_len: int) -> list[tuple[int, int, int]]:
    """Maximal runs (start, stop, label) of equal consecutive labels; a run shorter than ``min_len`` takes
    the label of its longer neighbour (so a few points at a junction do not cut a run in two)."""
    label = np.asarray(label).copy()
    while True:
        cut = np.flatnonzero(np.diff(label)) + 1
        bounds = np.concatenate([[0], cut, [len(label)]])
        runs = [(int(a), int(b), int(label[a])) for a, b in itertools.pairwise(bounds)]
        short = [k for k, (a, b, _) in enumerate(runs) if b - a < min_len]
        if len(runs) == 1 or not short:
            return runs
        k = min(short, key=lambda k: runs[k][1] - runs[k][0])
        nbrs = [j for j in (k - 1, k + 1) if 0 <= j < len(runs)]
        j = max(nbrs, key=lambda j: runs[j][1] - runs[j][0])
        a, b, _ = runs[k]
        label[a:b] = runs[j][2]


def _largest(tracks: Sequence[Track]) -> Squircle:
    """The largest estimate of the tracks (the start of a union fit, :func:`_refit_starts`)."""
    return max((t.squircle for t in tracks), key=lambda q: q.size[0] * q.size[1])


# ---------------------------------------------------------------------------------------- the known forest


def _shrink_side(sq: Squircle, axis: int, sign: int, d: float) -> Squircle:
    """``sq`` with its side at ``sign`` along its local ``axis`` pulled back by ``d`` (the opposite side
    stays)."""
    t = sq.theta
    u = np.array([math.cos(t), math.sin(t)]) if axis == 0 else np.array([-math.sin(t), math.cos(t)])
    size = list(sq.size)
    size[axis] -= d
    c = np.asarray(sq.center) - sign * 0.5 * d * u
    return Squircle((float(c[0]), float(c[1])), (float(size[0]), float(size[1])), sq.theta, sq.s)


def cut_back(sq: Squircle, conflict, min_size: float = 0.05, iters: int = 14) -> Squircle | None:
    """The largest squircle left of ``sq`` when one of its four sides is pulled back until
    ``conflict(squircle)`` is False (bisection per side), or None when no side can be pulled back far
    enough (every side would leave less than ``min_size``)."""
    best, best_area = None, -1.0
    for axis in (0, 1):
        span = sq.size[axis] - min_size
        if span <= 0:
            continue
        for sign in (1, -1):
            if conflict(_shrink_side(sq, axis, sign, span)):
                continue
            lo, hi = 0.0, span
            for _ in range(iters):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if conflict(_shrink_side(sq, axis, sign, mid)) else (lo, mid)
            cand = _shrink_side(sq, axis, sign, hi)
            area = cand.size[0] * cand.size[1]
            if area > best_area:
                best, best_area = cand, area
    return best


@functools.lru_cache(maxsize=65536)
def _overlap_cached(a: Squircle, b: Squircle) -> bool:
    return overlaps(a, b)


@functools.lru_cache(maxsize=8192)
def _crosses_cached(a: Squircle, ws: Squircle) -> bool:
    from htjax.forest import crosses_workspace

    return crosses_workspace(a, ws)


def _components(grown: Sequence[Squircle], ws: Squircle) -> list[int]:
    """Connected component per obstacle of the overlap graph (node -1 is the workspace boundary: walls
    join it), by union–find over cached pairwise tests."""
    n = len(grown)
    parent = list(range(n + 1))  # n: the workspace

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(n):
        if _crosses_cached(grown[i], ws):
            parent[find(i)] = find(n)
        for j in range(i + 1, n):
            if _overlap_cached(grown[i], grown[j]):
                parent[find(i)] = find(j)
    return [find(i) for i in range(n + 1)]


def fit_into_forest(
    sq: Squircle,
    others: Sequence[Squircle],
    workspace: Squircle,
    robot_radius: float,
    depth_capacity: int | None = None,
    max_tries: int = 4,
) -> Squircle | None:
    """``sq``, or ``sq`` cut back (:func:`cut_back`) so that it and ``others`` (a forest) still form a
    forest of stars in the robot's configuration space (obstacles grown and the workspace shrunk by
    ``robot_radius``, as :meth:`htjax.world.World.build` checks them, SPEC §2), or None.

    An estimate that overlaps two obstacles of one tree (or one and the workspace boundary, both walls)
    closes a cycle, which no star forest can hold; dropped, the obstacle it stands for stays unknown.
    Instead it keeps its overlap with one of them per tree (the choices tried in turn, the largest first:
    at most ``max_tries`` combinations) and is pulled back from the others until it only touches them in
    the configuration space: the robot cannot pass between them (zero clearance), and the world stays a
    forest. Its overlaps with other trees close no cycle and stay (until 2026-12-25 every overlap but one
    was cut: the pieces left touching made notches, and in a random world two estimates of one ellipse left
    one 5 cm deep in front of its lidar hits, where the field led the robot and the step guard held it
    until the mission gave up every region). Of these cuts the largest that builds a forest within
    ``depth_capacity`` is returned (until 2026-12-25 only the largest was tried, and dropped when it hung too
    deep: a beam closing a pocket stayed unknown, and the robot stood at its hits until it gave up a region).
    """
    from htjax.forest import build_forest

    r = float(robot_radius)
    ws = workspace.inflated(-r)
    grown = [o.grown(r) for o in others]
    comp = _components(grown, ws)
    n = len(grown)

    def links(s: Squircle) -> list[int]:
        g = s.grown(r)
        out = [i for i in range(n) if _overlap_cached(grown[i], g)]
        return out + [n] if _crosses_cached(g, ws) else out

    def acyclic(s: Squircle) -> bool:
        c = [comp[i] for i in links(s)]
        return len(c) == len(set(c))

    def valid(s: Squircle) -> bool:
        try:
            f = build_forest([*grown, s.grown(r)], ws)
        except ValueError:
            return False
        return depth_capacity is None or int(f.depth.max()) < depth_capacity

    if acyclic(sq):
        return sq if valid(sq) else None
    hits = links(sq)
    area = [grown[i].size[0] * grown[i].size[1] if i < n else math.inf for i in hits]
    hits = [hits[k] for k in np.argsort(-np.asarray(area), kind="stable")]  # the boundary first, then large
    # a cycle needs two links into one component: keep one link per component, cut the others
    groups: dict[int, list[int]] = {}
    for i in hits:
        groups.setdefault(comp[i], []).append(i)
    choices = [g for g in groups.values() if len(g) > 1]
    best, best_area = None, -1.0
    for keeps in itertools.islice(itertools.product(*choices), max_tries):
        drop = [i for g, keep in zip(choices, keeps, strict=True) for i in g if i != keep]
        # one side at a time, against each obstacle (and the boundary) it must only touch
        tests = [lambda s, i=i: _overlap_cached(grown[i], s.grown(r)) for i in drop if i < n]
        if n in drop:
            tests.append(lambda s: _crosses_cached(s.grown(r), ws))
        cand = sq
        for test in tests:
            if cand is not None and test(cand):
                cand = cut_back(cand, test)
        if cand is not None and acyclic(cand):
            a = cand.size[0] * cand.size[1]
            if a > best_area and valid(cand):  # the largest valid cut (a larger one may be too deep)
                best, best_area = cand, a
    return best


@dataclasses.dataclass(frozen=True)
class Perception:
    """What one scan revealed: ``new`` squircles to add to the world; ``estimates`` with fit errors
    (``estimate`` mode); ``clusters`` of points; ``indices`` of the true obstacles hit (``oracle``)."""

    new: list[Squircle]
    estimates: list[Estimate]
    clusters: list[np.ndarray]
    indices: list[int]


def perceive(
    scan,
    known: Sequence[Squircle] = (),
    *,
    mode: str = "oracle",
    truth: Sequence[Squircle] | None = None,
    workspace: Squircle | None = None,
    keep_free=(),
    config: EstimationConfig = EstimationConfig(),
) -> Perception:
    """Turn one scan into new obstacles (SPEC §11).

    Args:
        scan: a :class:`htjax.lidar.Scan`.
        known: obstacles already known (raw); oracle: hits on them add nothing; estimate: clusters whose
            points lie on a known obstacle (within ``config.associate``) are explained and dropped.
        mode: ``"oracle"`` (needs ``truth``, the list the scan was cast against) or ``"estimate"``.
        truth: the true obstacles (oracle mode).
        workspace: the known workspace (its boundary hits are ignored in estimate mode).
        keep_free: discs (x, y, r) estimates must not cover (robot, regions).

    Raises:
        ValueError: unknown mode, or oracle mode without ``truth``.
    """
    known = [as_squircle(k) for k in known]
    if mode == "oracle":
        if truth is None:
            raise ValueError("mode='oracle' needs truth=<the true obstacles the scan was cast against>")
        idx = sorted({int(i) for i in np.asarray(scan.obstacle) if i >= 0})
        new = [truth[i] for i in idx if truth[i] not in known]
        return Perception(new, [], [], idx)
    if mode != "estimate":
        raise ValueError(f"mode must be 'oracle' or 'estimate', got mode={mode!r}")
    clusters = []
    for c in cluster_scan(scan, workspace, config):
        on_known = any(np.median(np.abs(_distance_np(c, k))) < config.associate for k in known)
        if not on_known:
            clusters.append(c)
    est = estimate_clusters(clusters, free_samples(scan), np.asarray(scan.pose[:2]), keep_free, config)
    return Perception([e.squircle for e in est if e.accepted], est, clusters, [])


def iou(a: Squircle, b: Squircle, n: int = 300) -> float:
    """Intersection over union of two squircles, on an n × n grid over their joint bounding box."""
    ra, rb = math.hypot(*a.half), math.hypot(*b.half)
    lo = np.minimum(np.asarray(a.center) - ra, np.asarray(b.center) - rb)
    hi = np.maximum(np.asarray(a.center) + ra, np.asarray(b.center) + rb)
    X, Y = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n))
    q = np.stack([X, Y], -1)
    ia, ib = beta_np(q, a) < 0, beta_np(q, b) < 0
    union = np.sum(ia | ib)
    return float(np.sum(ia & ib) / union) if union else 0.0


def boundary_coverage(sq: Squircle, points: np.ndarray, tol: float = 0.02, n: int = 360) -> float:
    """Fraction of ``sq``'s boundary (n samples equally spaced in angle) within ``tol`` of a point."""
    if len(points) == 0:
        return 0.0
    b = sq.boundary(n)
    d = np.min(np.linalg.norm(b[:, None] - np.asarray(points)[None], axis=-1), axis=1)
    return float(np.mean(d <= tol))


__all__ = [
    "EstimationConfig",
    "Estimate",
    "Track",
    "Mapper",
    "Perception",
    "perceive",
    "cluster_scan",
    "fit_squircles",
    "estimate_clusters",
    "free_samples",
    "iou",
    "boundary_coverage",
    "seen_boundary",
    "claims_unseen",
    "covers",
    "cut_back",
    "fit_into_forest",
]
