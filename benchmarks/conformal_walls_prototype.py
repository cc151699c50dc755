"""A prototype for issue #2's open wall question (not the engine): the walled room mapped conformally.

The engine purges every wall (a tree rooted at the workspace) radially into the workspace's boundary, which
squeezes the wall's perimeter into its base arc and leaves valleys narrower than the descents' step along its
faces (tests/test_descent.py's notes). Here the walls are not purged. The room D = the workspace minus the
walls is mapped onto the unit disk by a conformal map f (the Riemann map, f(z₀) = 0), fitted numerically:

    f(z) = (z − z₀) exp(F(z)),   Re F = −ln|z − z₀| on ∂D,
    F(z) = Σ_j c_j d_j/(z − s_j) + Σ_k b_k Q_k(z)

with poles s_j clustered at the walls' corners inside the walls (the "lightning" representation of Gopal
and Trefethen, 2019) and a polynomial in the Arnoldi basis Q_k (Brubeck, Nakatsukasa and Trefethen, 2021),
the coefficients by linear least squares on boundary samples. The interior stars are mapped first, by the
engine's maps with the walls' β in their switches (so that they are the identity at the walls): the purge of
the non-wall leaves, star→sphere without the workspace term, the collapse of the disks to points. Then f,
then the disk's Möbius map u = M_a(w) that takes the goal's image a to 0, and one of four potentials (a
descent needs only their direction, so none is squashed):

* ``paper``: Ψ(u) = u/(1 − |u|) and φ_P = ln|x|² − (1/K) Σ ln|x − P_i|² (SPEC §5);
* ``green``: V = ln|u|² − (1/K) Σ ln ρ(u, p_i)² − ε ln(1 − |u|²) with ρ the pseudo-hyperbolic distance
  (harmonic in the room but for the ε term);
* ``ratio``: ln(1 + ε B) − ln A with A = −ln|u|², B = −(1/K) Σ ln ρ(u, p_i)² (both harmonic, 0 on ∂D);
* ``relative``: ln(1 + B/A) − ε ln A. −∞ at the goal, +∞ at the stars' points and on ∂D, and no minimum
  but the goal for any ε > 0 and K > 0: with R = B/A and a = ∇A/A, at a critical point ∇R = ε(1 + R) a, and
  there the Hessian is (H_B − R H_A)/(A(1 + R)) − ε H_A/A − (ε + ε²) a aᵀ (H_A, H_B traceless: A and B are
  harmonic), whose trace is negative, so every critical point is a saddle. ``ratio`` has the same property
  (its rank-one terms cancel). Both terms vary on the room's own scale where the map crowds it against the
  circle (B/A and ∇A/A do not shrink with A), unlike ``green``'s ε term.

Then the tests' plain descents (normalised, 2 cm, 3,000 steps, the step halved only to stay free).

    python benchmarks/conformal_walls_prototype.py office --kind green --eps 1 0.2
    python benchmarks/conformal_walls_prototype.py office --walls-only
    python benchmarks/conformal_walls_prototype.py office --kind relative --eps 0.03 --reweight 2
    python benchmarks/conformal_walls_prototype.py office --purged --kind relative --eps 1 --region p1 d3
    python benchmarks/conformal_walls_prototype.py benchmarks/scenarios/one_wall.yaml --walls-only --inner 0.7

Measured 2026-12-25 in office (z₀ = the workspace's centre, 16 poles per corner and junction from 0.5 mm to
15 cm, poles on each wall's boundary shrunk to gauge 0.5 every 3 cm, degree 60: 10,222 samples x 3,701
columns, 23-30 s; |ln|f|| ≤ 5.1e-6 on the samples, 7.0e-6 on three times finer ones; the rates below were
measured with the outlines sampled by angle in each squircle's unit frame, 5.3e-6 / 7.6e-6, and d3's 97% at
ε = 0.03 again with htjax.shapes.boundary_points_np's):

* office's 15 walls alone (its stars removed), ln|M_a(f(q))|²: every goal p1 / p2 / d1 / d2 / d3 / u1 from
  100% of 200 starts, where the engine's purged walls give p1 6.5% (69% recentred).
* with its stars (N = 6, K = 7), seed 5: ``green``, ε = 1 (100 starts): 95 / 97 / 96 / 39 / 65 / 96%; ε = 0.2
  (200 starts): 99.5 / 54 / 61 / 99.5 / 99.5 / 60%; ε = 0.05: p1 / p2 56 / 54.5%. The engine: 6.5 / 7.5 /
  10.5 / 4 / 56 / 13.5%. p2's failures at ε = 0.2 end together at (3.84, 1.42), 12 cm over walls 13 and 14,
  where |u| = 0.99998: a minimum that the ε term makes (it is subharmonic, and where the map crowds the room
  against the circle its gradient, ~ε/(1 − |u|), outweighs the harmonic part's).
* ``ratio`` (100 starts): 90 / 86 / 81 / 39 / 55 / 81%. It has no minimum but the goal (at a critical point
  the rank-one terms of its Hessian cancel, leaving a difference of two harmonic Hessians, which is
  traceless: a saddle), and its failures stall at the faces of the tree 7 ← 6 and of star 5: the engine's
  radial purge of leaf 6 into 7, the forests' squeeze.
* ``paper`` (Ψ after the conformal map; 100 starts): 10 / 13 / 26 / 9 / 30 / 15%: Ψ's radial stretch is
  anisotropic by 1/(1 − |u|) where the room is crowded.
* ``relative`` (100 starts), ε = 1 / 0.3 / 0.1 / 0.03: p1 94 / 95 / 59 / 60%, p2 89 / 96 / 92 / 99%, d1 81 /
  86 / 96 / 99%, d2 40 / 74 / 91 / 93%, d3 55 / 66 / 70 / 97%, u1 82 / 83 / 94 / 99% (K = 7; at ε = 0.03 K =
  2 and 1 give the same rates, at ε = 0.1 K = 2 takes d3 70 → 95%). At ε = 0.03 p1's failures end at
  (2.91-2.93, 1.18), in the 2.1 cm gap between stars 5 and 3 (inflated), which the model's two points do not
  close: the shortest way to p1, too narrow for 2 cm steps.
* cluttered (no walls: f maps its square workspace, |ln|f|| ≤ 3.6e-8; 100 starts), d1 / d2 / d3 / d4:
  ``relative`` ε = 0.03 / 0.3 / 1: 79 / 90 / 92 / 81%, 90 / 84 / 92 / 93%, 59 / 84 / 75 / 89%; ``green`` ε =
  0.03 / 0.3: 42 / 76 / 53 / 94%, 59 / 91 / 55 / 89%. The engine: 95.8 (500 starts) / 95 / 77 / 82%. In a
  star world the disk potential moves the failures between goals (the purges' squeeze stays) rather than
  removing them.

Caveats. The fit's accuracy depends on its settings (the inner curve at gauge 0.7 / 0.5 gives one_wall
1.5e-4 / 2.1e-3 and two_walls 1.6e-4 / 2.2e-3) and office's coincident wall edges (walls 13 and 14 share
their top edge) leave sub-mm notches where the error peaks. The Riemann map crowds the far rooms against the
circle: the room's Green function G = −ln|f| (a 1 cm grid solve, benchmarks/harmonic_oracle.py) falls to
1e-6 (1st percentile of the free cells) and 1e-8 (the least, next to the boundary) with z₀ at the centre,
1e-10 / 1e-12 with z₀ at p1; an error e moves the boundary by e/|∇G|, and 0.04% of office's free cells (1 cm
grid) map outside the disk with the fit above. So this is not yet a diffeomorphism onto the disk, and
``green`` is not provably free of spurious minima (``ratio`` and ``relative`` are, given exact maps).

``--reweight N`` (measured 2026-12-25): N refits with each boundary sample weighted by 1/|∇ln|f|| there (the
previous fit's; ``ConformalMap.slope_np``), so that the fit minimises the boundary's displacement
|ln|f||/|∇ln|f|| (metres) rather than |ln|f||: the crowded rooms, where |∇ln|f|| falls to ~5e-8 per metre, get
the absolute accuracy they need. In office (N = 2, 48-54 s): the displacement on the 3x finer samples 4.9 cm
→ 2.9 mm (|ln|f|| 7.0e-6 → 1.4e-5), office's 1 cm room cells that map outside the disk 37 → 6 of 209,123, and
the reversals of arg f along the boundary (1 mm samples; none for a diffeomorphism onto the disk) 429 → 13,
most at the junctions; ``relative`` at ε = 0.03: p1 / p2 / d1 / d2 / d3 / u1 61 / 100 / 100 / 94 / 98 /
100% (100 starts; 60 / 99 / 99 / 93 / 97 / 99% without). one_wall: 5.3 cm → 0.11 mm.

Why this is not in the engine (measured 2026-12-25):

* Cost. office's f (1,790 poles, degree 60) runs at 29k points/s, 24k with its gradient (vmap of jax.grad,
  two cores): the engine's whole chain gives φ+∇φ at ~870k, and issue #2 asks ≥ 2e5. It would need ~10x
  fewer terms.
* Exactness. A fit is exact only to its displacement. Dividing f by r_b(arg f), the radius of the fitted
  boundary's image at that angle (a root-find along ∂D), would make |f| = 1 on ∂D exactly and keep a
  diffeomorphism wherever the image is a radial graph (the division has Jacobian 1/r_b² in polar
  coordinates), but not in float64 at 1e-9 m: in the crowded rooms 1 − |f| is then ~5e-17, under the
  ~1e-16 to which ln|z − z₀| + Re F is computed, so the issue's monotone rise would also need F(z) − F(ζ)
  in divided differences (ζ the boundary point on z's radial line). Worse, ζ itself: along those parts of
  ∂D arg f changes by |∇ln|f|| ~ 5e-8 rad per metre (Cauchy–Riemann), so an angle known to ~1e-16 places ζ
  only to ~1e-8 m, and the fitted ln|f| varies along ∂D by ~1e-2 per metre there (its error, ~1e-5 over a
  millimetre), an error of ~1e-10 in ln|f| against the 5e-17 to resolve. A correction by a geometric
  projection instead (ln|f(z)| − ln|f(P z)|, P onto the nearest piece of ∂D) is exact and precise in
  divided differences, but is a diffeomorphism only where the fitted level sets of ln|f| run parallel to ∂D
  to within |∇ln|f|| / (the error's tangential slope), ~5e-6 rad in those rooms.
* ``relative`` on the engine's own bounded point world instead (``--purged``: every wall and leaf purged
  radially, no f; 100 starts): office p1 / d3 6 / 51% at ε = 0.03, 19 / 36% at 0.3, 40 / 61% at 1. The
  disk potential does not undo the purge's squeeze; f does.
"""

import argparse
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from htjax.descent import _first_accepted
from htjax.forest import ROOT, WORKSPACE
from htjax.scenario import load_scenario
from htjax.shapes import Squircle, beta_np, boundary_points_np

jax.config.update("jax_enable_x64", True)

RESULTS = os.path.join(os.path.dirname(__file__), "results")


# --- geometry (numpy) ---------------------------------------------------------------------------------------
def _outline(sq, n):
    """n points on a squircle's boundary (htjax.shapes.boundary_points_np) and its outward unit normals."""
    q = boundary_points_np(sq, n)
    eps = 1e-7
    g = np.stack([beta_np(q + d, sq) - beta_np(q - d, sq) for d in ([eps, 0], [0, eps])], 1)
    return q, g / np.linalg.norm(g, axis=1, keepdims=True)


def _resample(q, spacing):
    """Points along a closed polyline q (in order) every ``spacing`` metres of arc length."""
    seg = np.linalg.norm(np.roll(q, -1, 0) - q, axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    u = np.arange(0, s[-1], spacing)
    k = np.clip(np.searchsorted(s, u, side="right") - 1, 0, len(q) - 1)
    t = (u - s[k]) / np.maximum(seg[k], 1e-300)
    return q[k] + t[:, None] * (np.roll(q, -1, 0)[k] - q[k]), k


class Room:
    """The walls (members of trees rooted at the workspace) and the workspace of an engine world, as numpy."""

    def __init__(self, world):
        par, act = np.asarray(world.parent), np.asarray(world.active)

        def root_of(i):
            while par[i] >= 0:
                i = par[i]
            return par[i]

        self.walls = [int(i) for i in np.flatnonzero(act) if root_of(i) == WORKSPACE]
        self.stars = [int(i) for i in np.flatnonzero(act & (par == ROOT))]
        self.leaves = [int(i) for i in np.flatnonzero(act) if par[i] >= 0 and root_of(i) == ROOT]
        sq = lambda i: Squircle(tuple(np.asarray(world.centers[i])), tuple(2 * np.asarray(world.half[i])),  # noqa: E731
                                float(world.theta[i]), float(world.kappa[i]))
        self.shapes = [sq(i) for i in self.walls]  # inflated, as the world holds them
        self.ws = world.workspace()  # deflated

    def margin(self, q, skip=None):
        """min(β₀, β of every wall but ``skip``) at q (n, 2): > 0 in the room."""
        m = -beta_np(q, self.ws)
        for k, sh in enumerate(self.shapes):
            if k != skip:
                m = np.minimum(m, beta_np(q, sh))
        return m

    def boundary(self, spacing=0.005, n=20000, junctions=False, refine=None, h_min=2.5e-4):
        """Samples of ∂D every ``spacing`` m: the workspace's and each wall's boundary where it bounds the
        room; with ``junctions``, also the kinks where two of those pieces meet, as (point, D-outward normal);
        with ``refine`` (points), the local spacing clip(d/4, h_min, spacing), d the distance to them."""
        out, ends = [], []
        for k, sh in [(None, self.ws)] + list(enumerate(self.shapes)):
            q, nrm = _outline(sh, n)
            if k is None:
                keep = np.ones(len(q), bool)
                for s2 in self.shapes:
                    keep &= beta_np(q, s2) > 0
                out_n = nrm  # the workspace's outward normal leaves D
            else:
                keep = self.margin(q, skip=k) > 0
                out_n = -nrm  # into the wall
            idx = np.flatnonzero(keep)
            if len(idx) == 0:
                continue
            breaks = np.flatnonzero(np.diff(idx) > 1)
            runs = np.split(idx, breaks + 1)
            if len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == n - 1:
                runs = [np.concatenate([runs[-1], runs[0]])] + runs[1:-1]
            for r in runs:
                pts = q[r]
                if not (len(runs) == 1 and len(r) == n):
                    ends += [(pts[0], out_n[r[0]]), (pts[-1], out_n[r[-1]])]
                seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
                s = np.concatenate([[0], np.cumsum(seg)])
                if refine is not None and len(refine):
                    d = np.min(np.linalg.norm(pts[:, None] - refine[None], axis=2), axis=1)
                    h = np.clip(0.25 * d, h_min, spacing)
                    cum = np.concatenate([[0], np.cumsum(seg / (0.5 * (h[1:] + h[:-1])))])
                    u = np.interp(np.linspace(0, cum[-1], max(2, int(np.ceil(cum[-1])) + 1)), cum, s)
                else:
                    u = np.linspace(0, s[-1], max(2, int(np.ceil(s[-1] / spacing)) + 1))
                out.append(np.stack([np.interp(u, s, pts[:, 0]), np.interp(u, s, pts[:, 1])], 1))
        zb = np.concatenate(out)
        if not junctions:
            return zb
        # pair the run ends that meet (within 2 sample steps): one junction per pair
        pts = np.array([e[0] for e in ends])
        used, junc = np.zeros(len(ends), bool), []
        for a in range(len(ends)):
            if used[a]:
                continue
            d = np.linalg.norm(pts - pts[a], axis=1)
            d[a], d[used] = np.inf, np.inf
            b = int(np.argmin(d))
            used[a] = used[b] = True
            m = ends[a][1] + ends[b][1]
            junc.append((0.5 * (pts[a] + pts[b]), m / np.linalg.norm(m)))
        return zb, junc

    def centre(self, res=0.05):
        """The default z₀: the workspace's centre if it lies in the room, else the room's point furthest from
        its boundary (a grid search). z₀ must lie in the room: f has its only zero there."""
        c, half = np.asarray(self.ws.center), np.asarray(self.ws.half)
        if self.margin(c[None])[0] > 0:
            return c
        xs, ys = (np.arange(c[k] - half[k], c[k] + half[k], res) for k in (0, 1))
        pts = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
        pts = pts[self.margin(pts) > 0]
        zb = self.boundary(res / 2)
        d = np.array([np.min(np.linalg.norm(zb - q, axis=1)) for q in pts])
        return pts[int(np.argmax(d))]

    def corners(self):
        """(apex, direction into the wall) of every wall corner that bounds the room."""
        out = []
        for sq in self.shapes:
            c, half, theta, kappa = np.asarray(sq.center), np.asarray(sq.half), sq.theta, sq.s
            t = 1.0 / np.sqrt(1.0 + np.sqrt(1.0 - kappa**2))
            ct, st = np.cos(theta), np.sin(theta)
            R = np.array([[ct, -st], [st, ct]])
            for sx in (-1, 1):
                for sy in (-1, 1):
                    apex = R @ (np.array([sx * t * half[0], sy * t * half[1]])) + c
                    nrm = R @ np.array([sx / half[0], sy / half[1]])
                    nrm /= np.linalg.norm(nrm)
                    probe = apex[None] + 1e-4 * nrm[None]
                    if self.margin(probe)[0] > 0:
                        out.append((apex, -nrm))
        return out


# --- the fit ------------------------------------------------------------------------------------------------
class ConformalMap:
    """f: room → unit disk, f(z0) = 0, as (jax) arrays: poles, scales, Arnoldi recurrence, coefficients."""

    def __init__(self, room, z0, n_poles=16, degree=120, spacing=0.005, d_min=2e-3, d_max=0.15, inner=0.5,
                 inner_spacing=0.03, reweight=0):
        t0 = time.perf_counter()
        _, junc = room.boundary(spacing, junctions=True)
        corners = room.corners() + junc
        zb_xy = room.boundary(spacing, n=200000, refine=np.array([c for c, _ in corners]).reshape(-1, 2),
                              h_min=d_min / 3)
        self.n_corners, self.n_junctions = len(corners), len(junc)
        # extra samples near each corner (geometric in the distance along the boundary)

        zb = zb_xy[:, 0] + 1j * zb_xy[:, 1]
        poles, scales = [], []
        for apex, into in corners:
            ds = d_min * (d_max / d_min) ** (np.arange(n_poles) / (n_poles - 1))
            for d in ds:
                s = apex + d * into
                poles.append(s[0] + 1j * s[1])
                scales.append(d)
        # a curve of poles inside each wall (its boundary shrunk about its centre to the gauge ``inner``): the
        # continuation of F from either face into a thin wall differs, so F has a cut along the wall's axis
        for sq in room.shapes:
            c = np.asarray(sq.center)
            q, _ = _resample(boundary_points_np(sq, 4000), inner_spacing / inner)
            for s in c + inner * (q - c):
                s = np.asarray(s)
                if room.margin(s[None])[0] < 0:
                    poles.append(s[0] + 1j * s[1])
                    scales.append(inner * float(np.min(sq.half)))
        self.poles, self.scales = np.asarray(poles), np.asarray(scales)
        self.z0 = z0[0] + 1j * z0[1]
        c = room.ws.center
        self.zc, self.R = c[0] + 1j * c[1], float(np.linalg.norm(room.ws.half))
        Q, H = self._arnoldi(zb, degree)
        self.H = H
        P = self.scales / (zb[:, None] - self.poles[None])
        Phi = np.concatenate([Q, P], axis=1)
        A = np.concatenate([Phi.real, -Phi.imag[:, 1:]], axis=1)  # Im of the constant is free
        rhs = -np.log(np.abs(zb - self.z0))
        self.n_q = Q.shape[1]
        self.n_rows, self.n_cols = A.shape
        self.zb = zb
        weights = np.ones(len(zb))
        for _ in range(1 + reweight):
            sol, *_ = np.linalg.lstsq(A * weights[:, None], rhs * weights, rcond=None)
            nc = Phi.shape[1]
            coef = sol[:nc] + 0j
            coef[1:] += 1j * sol[nc:]
            self.coef = coef
            # the next round weighs each sample by 1/|∇ln|f|| there, so that the fit minimises the boundary's
            # displacement |ln|f||/|∇ln|f|| (in metres) rather than |ln|f||: the crowded far rooms get the
            # absolute accuracy their tiny |f'| needs (the range of weights capped at 1e6)
            weights = 1.0 / self.slope_np(zb)
            weights = np.maximum(weights / weights.max(), 1e-6)
        self.fit_s = time.perf_counter() - t0
        self.fit_error = float(np.max(np.abs(A @ sol - rhs)))
        # independent check on a finer boundary sample
        zc_xy = room.boundary(spacing / 3.1)
        zc = zc_xy[:, 0] + 1j * zc_xy[:, 1]
        err = np.abs(np.log(np.abs(self.f_np(zc))))
        self.check_error = float(np.max(err))
        self.displacement = float(np.max(err / self.slope_np(zc)))  # metres

    def _arnoldi(self, z, n):
        zeta = (z - self.zc) / self.R
        M = len(z)
        Q = np.zeros((M, n + 1), complex)
        H = np.zeros((n + 1, n), complex)
        Q[:, 0] = 1
        for k in range(n):
            q = zeta * Q[:, k]
            for j in range(k + 1):
                H[j, k] = np.vdot(Q[:, j], q) / M
                q = q - H[j, k] * Q[:, j]
            H[k + 1, k] = np.linalg.norm(q) / np.sqrt(M)
            Q[:, k + 1] = q / H[k + 1, k]
        return Q, H

    def _basis_np(self, z, derivative=False):
        """The basis (Arnoldi polynomials, then the poles' terms) at z, or its derivative d/dz."""
        zeta = (z - self.zc) / self.R
        n = self.H.shape[1]
        Q = np.zeros(z.shape + (n + 1,), complex)
        D = np.zeros(z.shape + (n + 1,), complex)
        Q[..., 0] = 1
        for k in range(n):
            q, d = zeta * Q[..., k], Q[..., k] / self.R + zeta * D[..., k]
            for j in range(k + 1):
                q, d = q - self.H[j, k] * Q[..., j], d - self.H[j, k] * D[..., j]
            Q[..., k + 1], D[..., k + 1] = q / self.H[k + 1, k], d / self.H[k + 1, k]
        if derivative:
            return np.concatenate([D, -self.scales / (z[..., None] - self.poles) ** 2], axis=-1)
        return np.concatenate([Q, self.scales / (z[..., None] - self.poles)], axis=-1)

    def slope_np(self, z, chunk=4000):
        """|∇ln|f|| = |f'/f| = |1/(z − z₀) + F'(z)| at z (1-D complex): on ∂D, the rate at which ln|f| rises
        off the boundary, so |ln|f||/slope is how far the fitted boundary lies from the true one."""
        out = [np.abs(1.0 / (z[i:i + chunk] - self.z0) + self._basis_np(z[i:i + chunk], True) @ self.coef)
               for i in range(0, len(z), chunk)]
        return np.concatenate(out)

    def F_np(self, z, chunk=4000):
        z = np.asarray(z)
        flat = z.reshape(-1)
        out = [self._basis_np(flat[i:i + chunk]) @ self.coef for i in range(0, len(flat), chunk)]
        return np.concatenate(out).reshape(z.shape) if len(out) else np.zeros(z.shape, complex)

    def f_np(self, z):
        return (z - self.z0) * np.exp(self.F_np(z))

    def jax_params(self):
        return dict(H=jnp.asarray(self.H), poles=jnp.asarray(self.poles), scales=jnp.asarray(self.scales),
                    coef=jnp.asarray(self.coef), z0=jnp.asarray(self.z0), zc=jnp.asarray(self.zc),
                    R=jnp.asarray(self.R))


def F_jax(p, z):
    """F at one complex z (jax; complex arithmetic), the Arnoldi recurrence unrolled in a scan."""
    H = p["H"]
    n = H.shape[1]
    zeta = (z - p["zc"]) / p["R"]
    Q0 = jnp.zeros(n + 1, complex).at[0].set(1.0)

    def body(Q, k):
        q = zeta * Q[k] - jnp.sum(jnp.where(jnp.arange(n + 1) <= k, H[:, k] * Q, 0.0))
        return Q.at[k + 1].set(q / H[k + 1, k]), None

    Q, _ = jax.lax.scan(body, Q0, jnp.arange(n))
    basis = jnp.concatenate([Q, p["scales"] / (z - p["poles"])])
    return jnp.sum(basis * p["coef"])




# --- potentials and descents (jax) -------------------------------------------------------------------------
def f_jax(p, q):
    """w = f(q) as a complex scalar, q (2,) real."""
    z = q[0] + 1j * q[1]
    return (z - p["z0"]) * jnp.exp(F_jax(p, z))


def mobius(w, a):
    """(w − a)/(1 − ā w): the disk's automorphism that takes a to 0."""
    return (w - a) / (1.0 - jnp.conj(a) * w)


def green_walls(p, q, a):
    """ln|M_a(f(q))|²: the room's Green function with its pole at the goal (−2 G), the walls alone."""
    return jnp.log(jnp.abs(mobius(f_jax(p, q), a)) ** 2)


def plain_descents(potential, free, goal, starts, n_steps=3000, h=0.02):
    """The tests' plain normalised descents on ``potential`` (q ↦ scalar), halved only to stay free."""
    grad = jax.grad(potential)
    goal = jnp.asarray(goal)

    def step(q):  # htjax.descent's plain step on another potential
        g = grad(q)
        d = -g / jnp.maximum(jnp.linalg.norm(g), 1e-300)
        return _first_accepted(free, q, jnp.minimum(h, jnp.linalg.norm(q - goal)) * d, 30)

    run = jax.jit(jax.vmap(lambda q: jax.lax.fori_loop(0, n_steps, lambda _, q: step(q), q)))
    return np.asarray(run(jnp.asarray(starts)))


def star_chain(world, room, q, g_star, delta):
    """The interior stars' maps with the walls left in place: the purge of the non-wall leaves (the engine's
    steps), star→sphere over the stars with every wall member's and the workspace's β̂ in the switches and no
    workspace term, and the collapse of the disks to their centres (identity beyond ``delta``)."""
    from htjax.numerics import log_rescaled, sigmoid, smooth_switch
    from htjax.squircles import beta_rot
    from htjax.transforms._betas import workspace_beta
    from htjax.transforms.forest_to_star import purge_step

    order = np.asarray(world.order)[np.asarray(world.order_mask)]
    for t, i in enumerate(order):
        if int(i) in room.leaves:
            q = purge_step(world, q, t)
    b = {j: beta_rot(q, world.centers[j], world.half[j], world.rot[j], world.kappa[j])
         for j in room.stars + room.walls}
    log_b = {j: log_rescaled(v) for j, v in b.items()}
    total = sum(log_b.values()) + log_rescaled(workspace_beta(world, q))
    base = jnp.log(jnp.sum((q - g_star) ** 2) + 1e-300) - jnp.log(world.lam)
    disp = 0.0 * q
    for i in room.stars:
        g2 = 1.0 + b[i]
        r = jnp.linalg.norm(q - world.centers[i])
        s = (world.sphere_radius[i] * jnp.sqrt(g2) / r - 1.0) / (g2 * g2)
        disp = disp + sigmoid(base + total - 2.0 * log_b[i]) * s * (q - world.centers[i])
    x = q + disp
    out = x
    for i in room.stars:
        d = world.centers[i] - x
        out = out + (1.0 - smooth_switch(jnp.linalg.norm(d) - world.sphere_radius[i], delta)) * d
    return out


def collapse_delta(world, room):
    """min(the engine's δ, ½ the least gap between a star's sphere-world disk and the walls' boundary)."""
    zb = room.boundary(0.01)
    gaps = [np.min(np.linalg.norm(zb - np.asarray(world.centers[i]), axis=1)) - float(world.sphere_radius[i])
            for i in room.stars]
    return min([float(world.delta)] + [0.5 * g for g in gaps])


def potential_with_stars(world, room, p, q, goal, delta, kind="green", K=None, eps=1.0):
    """The prototype's potential at q: star_chain, f, M_a (a: the goal's image), then ``kind``."""
    g_star = goal  # star→sphere fixes the goal; the purge moves it when it lies in a leaf's support
    gs = star_chain(world, room, goal, goal, delta)
    a = f_jax(p, gs)
    u = mobius(f_jax(p, star_chain(world, room, q, g_star, delta)), a)
    pts = [mobius(f_jax(p, world.centers[i]), a) for i in room.stars]
    K = len(room.stars) + 1.0 if K is None else K
    return disk_potential(u, pts, kind, K, eps)


def purged_potential(world, room, q, goal, kind="relative", K=None, eps=1.0):
    """``kind`` on the engine's own bounded point world (every wall and leaf purged radially, star→sphere,
    the collapse to points), normalised to the unit disk, the goal's image taken to 0: no conformal map.

    NaN nearer than ~0.1 mm to a purged wall's face: the purge squeezes that layer against the disk's circle
    below float64's resolution of |u| here (the engine's own φ keeps it through the β's), so A = −ln|u|²
    rounds to ≤ 0. The descents it is compared by do not get there: at ε = 1 (60 starts) office p1's failures
    end 5-18 cm and one_wall "low"'s 30 cm from the nearest boundary, none at a NaN."""
    from htjax.fields import goal_star
    from htjax.transforms import forest_to_star
    from htjax.transforms.sphere_to_point import sphere_to_point_stars_only
    from htjax.transforms.star_to_sphere import star_to_sphere_stars_only

    g_star = goal_star(world, goal)
    c0 = world.ws_center[0] + 1j * world.ws_center[1]

    def disk(x):
        xs = star_to_sphere_stars_only(world, forest_to_star(world, x), g_star)
        xb = sphere_to_point_stars_only(world, xs)
        return (xb[0] + 1j * xb[1] - c0) / world.rho0

    a = disk(jnp.asarray(goal))
    pts = [mobius((world.centers[i][0] + 1j * world.centers[i][1] - c0) / world.rho0, a) for i in room.stars]
    return disk_potential(mobius(disk(q), a), pts, kind, len(room.stars) + 1.0 if K is None else K, eps)


def disk_potential(u, pts, kind="green", K=7.0, eps=1.0):
    """The module's potentials at u in the unit disk (the goal at 0) with the stars' points ``pts``."""
    if kind == "paper":
        psi = lambda w: w / (1.0 - jnp.abs(w))  # noqa: E731
        x = psi(u)
        return jnp.log(jnp.abs(x) ** 2) - sum(jnp.log(jnp.abs(x - psi(pi)) ** 2) for pi in pts) / K
    A = -jnp.log(jnp.abs(u) ** 2)  # 2 g(u, 0): the disk's Green function of the goal
    B = sum(-jnp.log(jnp.abs(mobius(u, pi)) ** 2) for pi in pts) / K  # (2/K) Σ g(u, p_i)
    if kind == "relative":
        return jnp.log1p(B / A) - eps * jnp.log(A)
    if kind == "ratio":
        return jnp.log1p(eps * B) - jnp.log(A)
    return -A + B - eps * jnp.log1p(-jnp.abs(u) ** 2)  # green


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="office", help="a built-in scenario's name or a file")
    ap.add_argument("--region", nargs="+", default=None, help="goal regions (default: all)")
    ap.add_argument("--kind", nargs="+", default=["green"], choices=["green", "ratio", "relative", "paper"])
    ap.add_argument("--eps", type=float, nargs="+", default=[1.0], help="green: ε; ratio: the gain on B")
    ap.add_argument("--K", type=float, default=None, help="the stars' divisor (default N + 1)")
    ap.add_argument("--walls-only", action="store_true", help="drop the stars: ln|M_a(f(q))|² alone")
    ap.add_argument("--n", type=int, default=200, help="random free starts (seed --seed)")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--h", type=float, default=0.02)
    ap.add_argument("--z0", type=float, nargs=2, default=None, help="f(z0) = 0 (default: Room.centre)")
    ap.add_argument("--poles", type=int, default=16, help="poles per corner and junction")
    ap.add_argument("--degree", type=int, default=60)
    ap.add_argument("--d-min", type=float, default=5e-4, help="the nearest pole to a corner [m]")
    ap.add_argument("--inner", type=float, default=0.5, help="the gauge of the poles' curve in each wall")
    ap.add_argument("--purged", action="store_true",
                    help="the potentials on the engine's own point world (walls purged radially), no fit")
    ap.add_argument("--reweight", type=int, default=0,
                    help="refits weighted by 1/|∇ln|f|| (minimising the boundary's displacement)")
    ap.add_argument("--out", default=os.path.join(RESULTS, "conformal_walls.json"))
    args = ap.parse_args(argv)
    if args.n < 1 or args.steps < 1 or args.h <= 0:
        ap.error(f"--n and --steps must be ≥ 1 and --h > 0, got {args.n}, {args.steps}, {args.h}")
    from htjax.descent import free_starts
    from htjax.fields import free_margin
    from htjax.world import World

    sc = load_scenario(args.scenario)
    w = sc.world
    room = Room(w)
    regions = args.region or list(sc.regions)
    unknown = sorted(set(regions) - set(sc.regions))
    if unknown:
        ap.error(f"--region: {unknown} not in {sorted(sc.regions)}")
    starts = free_starts(w, args.n, seed=args.seed)
    rows = []
    free = lambda q: free_margin(w, q) > 0  # noqa: E731
    variants = [(k, e) for k in args.kind for e in (args.eps if k != "paper" else [0.0])]
    fit = {}
    if args.purged:  # no fit: the disk potentials on the engine's own point world
        variants = [("purged-" + k, e) for k, e in variants]
    else:
        z0 = np.asarray(args.z0) if args.z0 else room.centre()
        cm = ConformalMap(room, z0, n_poles=args.poles, degree=args.degree, d_min=args.d_min,
                          inner=args.inner, reweight=args.reweight)
        print(f"{sc.name}: {len(room.walls)} walls, {len(room.stars)} stars; fit {cm.n_rows} x {cm.n_cols} in"
              f" {cm.fit_s:.1f} s, |ln|f|| on the boundary ≤ {cm.fit_error:.1e} (3x finer samples:"
              f" {cm.check_error:.1e}); the boundary's displacement ≤ {cm.displacement:.1e} m")
        p = cm.jax_params()
        fit = dict(fit_error=cm.fit_error, check_error=cm.check_error, displacement=cm.displacement,
                   reweight=args.reweight)
        if args.walls_only:
            ww = World.build(w.workspace(), room.shapes)
            free = lambda q: free_margin(ww, q) > 0  # noqa: E731
            variants = [("walls-only", None)]
    delta = collapse_delta(w, room)
    print(f"{'potential':<16}{'eps':>6}  " + "  ".join(f"{r:>6}" for r in regions))
    for kind, eps in variants:
        rates = []
        for r in regions:
            g = jnp.asarray(sc.regions[r].center)
            if kind == "walls-only":
                a = f_jax(p, g)
                pot = lambda q, a=a: green_walls(p, q, a)  # noqa: E731
            elif kind.startswith("purged-"):
                pot = lambda q, g=g, kind=kind[7:], eps=eps: purged_potential(  # noqa: E731
                    w, room, q, g, kind, args.K, eps)
            else:
                pot = lambda q, g=g, kind=kind, eps=eps: potential_with_stars(  # noqa: E731
                    w, room, p, q, g, delta, kind, args.K, eps)
            t0 = time.perf_counter()
            ends = plain_descents(pot, free, g, starts, args.steps, args.h)
            rate = float(np.mean(np.linalg.norm(ends - np.asarray(g), axis=1) < 0.02))
            rates.append(rate)
            rows.append(dict(scenario=sc.name, region=r, potential=kind, eps=eps, K=args.K, n=args.n,
                             steps=args.steps, h=args.h, rate=rate, seconds=time.perf_counter() - t0, **fit))
        print(f"{kind:<16}{eps if eps is not None else '':>6}  " + "  ".join(f"{x:>6.1%}" for x in rates))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(rows, fh, indent=1)
    return rows


if __name__ == "__main__":
    main()
