"""The edge cost of a harmonic tree and its least-squares calibration (SPEC §8, paper eq. (26), §4.2.3).

An edge of an oriented harmonic tree takes the robot from the oriented vertex v_n = (q_n, θ_n) to
v_{n+1} = (q_{n+1}, θ_{n+1}) under the controller of eq. (24) tracking the oriented field Υ of the goal
pose v_{n+1}. Its estimated cost is

    γ(v_n, v_{n+1}) = d + wᵀQ,   d = ‖q_n − q_{n+1}‖,
    Q = ( |wrap(θ_Υ(q_n) − θ_n)|,  |wrap(θ(q_{n+1} − q_n) − θ_{n+1})| ),                       (26)

the straight-line distance plus the weighted rotation cost at the start (robot heading against the field)
and the steering cost at the end (the edge's direction against the goal heading). Q ∈ [0, π]², so with
w ≥ 0 the cost is never below d, which is what makes the Euclidean A* heuristic of
:mod:`htjax.planning.trees` admissible.

After H traversed edges with measured costs γ*, the paper updates w by least squares (§4.2.3):
w = (QᵀQ)⁻¹ Qᵀ(γ* − d). :func:`fit_weights_lstsq` solves that problem with ``numpy.linalg.lstsq`` (the
same minimiser, computed without forming QᵀQ). Array shapes, for every function here: Q (H, 2), d (H,),
γ (H,), w (2,).

NumPy only (no jax, no networkx).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: The paper's initial weights w = (w₁, w₂) (§5.1).
DEFAULT_WEIGHTS = (0.1, 0.1)


def wrap(a: npt.ArrayLike) -> np.ndarray:
    """wrap(a) into (−π, π] (NumPy)."""
    return np.angle(np.exp(1j * np.asarray(a, np.float64)))


def edge_features(
    theta_ups: npt.ArrayLike,
    theta_n: npt.ArrayLike,
    q_n: npt.ArrayLike,
    q_next: npt.ArrayLike,
    theta_next: npt.ArrayLike,
) -> tuple[np.ndarray, np.ndarray]:
    """The features (Q, d) of eq. (26) for H edges.

    Args:
        theta_ups: (H,) θ_Υ(q_n), the heading of the oriented field of the goal pose v_{n+1} at q_n [rad].
        theta_n: (H,) heading θ_n of the start vertex [rad].
        q_n: (H, 2) start positions [m].
        q_next: (H, 2) end positions [m].
        theta_next: (H,) heading θ_{n+1} of the end vertex [rad].

    Returns:
        Q (H, 2) [rad] and d (H,) [m].
    """
    q_n = np.asarray(q_n, np.float64).reshape(-1, 2)
    q_next = np.asarray(q_next, np.float64).reshape(-1, 2)
    step = q_next - q_n
    d = np.hypot(step[:, 0], step[:, 1])
    q1 = np.abs(wrap(np.asarray(theta_ups, np.float64) - np.asarray(theta_n, np.float64)))
    q2 = np.abs(wrap(np.arctan2(step[:, 1], step[:, 0]) - np.asarray(theta_next, np.float64)))
    return np.stack([q1.reshape(-1), q2.reshape(-1)], axis=1), d


def check_weights(w: npt.ArrayLike) -> np.ndarray:
    """w as float64 (2,); ValueError unless it is finite and ≥ 0 (negative weights would make the A*
    heuristic inadmissible and could give negative edge costs)."""
    try:
        arr = np.asarray(w, np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"w must be two non-negative numbers (w1, w2), got w={w!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"w must be two finite non-negative numbers (w1, w2), got w={w!r}")
    return arr


def edge_cost(Q: npt.ArrayLike, d: npt.ArrayLike, w: npt.ArrayLike = DEFAULT_WEIGHTS) -> np.ndarray:
    """γ = d + Q w (eq. (26)): Q (H, 2), d (H,), w (2,) → γ (H,) [m]."""
    Q = np.asarray(Q, np.float64).reshape(-1, 2)
    return np.asarray(d, np.float64).reshape(-1) + Q @ check_weights(w)


def _check_fit_arrays(Q, d, gamma):
    Q = np.asarray(Q, np.float64)
    d = np.asarray(d, np.float64)
    g = np.asarray(gamma, np.float64)
    if Q.ndim != 2 or Q.shape[1] != 2:
        raise ValueError(f"Q must have shape (H, 2), got shape {Q.shape}")
    h = Q.shape[0]
    if d.shape != (h,) or g.shape != (h,):
        raise ValueError(
            f"d and gamma_measured must have shape ({h},) like Q's rows, got {d.shape} and {g.shape}"
        )
    if h < 2:
        raise ValueError(f"need at least 2 measured edges to fit w (2 unknowns), got H={h}")
    for name, a in (("Q", Q), ("d", d), ("gamma_measured", g)):
        if not np.all(np.isfinite(a)):
            raise ValueError(
                f"{name} must be finite; first bad row {int(np.argwhere(~np.isfinite(a))[0][0])}"
            )
    return Q, d, g


def fit_weights_lstsq(Q: npt.ArrayLike, d: npt.ArrayLike, gamma_measured: npt.ArrayLike) -> np.ndarray:
    """The least-squares weights of §4.2.3: w = argmin ‖Q w − (γ* − d)‖² = (QᵀQ)⁻¹ Qᵀ(γ* − d).

    Args:
        Q: (H, 2) rotation features of the H measured edges (eq. (26)).
        d: (H,) their straight-line distances [m].
        gamma_measured: (H,) their measured costs γ* [m].

    Returns:
        w (2,), unconstrained (it may be negative when the data say so; :func:`check_weights` refuses
        such a w for A*). If Q has rank < 2 the minimum-norm solution is returned.

    Raises:
        ValueError: wrong shapes, fewer than 2 rows, or non-finite entries.
    """
    Q, d, g = _check_fit_arrays(Q, d, gamma_measured)
    w, *_ = np.linalg.lstsq(Q, g - d, rcond=None)
    return w


def r_squared(predicted: npt.ArrayLike, measured: npt.ArrayLike) -> float:
    """Coefficient of determination R² = 1 − Σ(γ* − γ̂)² / Σ(γ* − mean γ*)² of predictions γ̂ (H,)."""
    p = np.asarray(predicted, np.float64).reshape(-1)
    m = np.asarray(measured, np.float64).reshape(-1)
    if p.shape != m.shape or p.size < 2:
        raise ValueError(
            f"predicted and measured must be equal-length 1-D arrays of ≥ 2 values, got {p.shape}, {m.shape}"
        )
    ss_tot = float(np.sum((m - m.mean()) ** 2))
    ss_res = float(np.sum((m - p) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else (1.0 if ss_res == 0 else -np.inf)
