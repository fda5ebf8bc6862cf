"""Minimum-snap piecewise Bezier inside a box corridor, and exact time scaling to v, a, j limits.

Degree n = 7 per segment, C^3 at every junction (p, v, a and jerk continuous), rest-to-rest ends.
Control points are bounded by the segment's corridor box, so by the convex hull property the whole curve
stays in the box. The corridor is a product of intervals, so the three axes decouple; they are still put in
one sparse QP (block diagonal) to pay the solver overhead once. First the equality-constrained optimum is
solved in closed form (KKT); only if it leaves a box is the bounded QP handed to Clarabel.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from spgc_drone.planning.bezier import PiecewiseBezier, diff_matrix_r, gram

if TYPE_CHECKING:  # scipy is imported where a plan is solved: a simulator loading a mission never needs it
    import scipy.sparse as sp

DEGREE = 7
CONTINUITY = 3  # C^3: position, velocity, acceleration, jerk
SLACK = 1e-3  # control points kept this far inside each box (absorbs solver tolerance)


class TrajectoryError(RuntimeError):
    """The QP found no curve inside the corridor (should not happen for a valid corridor)."""


@dataclass(frozen=True)
class Limits:
    """Euclidean-norm bounds on the reference's velocity, acceleration and jerk (m/s, m/s^2, m/s^3)."""

    v_max: float = 2.0
    a_max: float = 2.0
    j_max: float = 5.0


def allocate_times(points: np.ndarray, limits: Limits) -> np.ndarray:
    """Initial segment durations from a trapezoid-ish rule; the final scale comes from time_scale()."""
    L = np.linalg.norm(np.diff(points, axis=0), axis=1)
    T = np.maximum(L / limits.v_max, np.sqrt(2.0 * L / limits.a_max)) + 0.05
    T[0] += limits.v_max / limits.a_max
    T[-1] += limits.v_max / limits.a_max
    return T


def _constraints(points: np.ndarray, T: np.ndarray, fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Equality rows: rest at both ends, C^3 junctions, fixed junction positions (waypoints).

    The rows are the same for every axis; points (S+1,) gives one right-hand side, (S+1, m) one column per axis.
    """
    S, n = T.shape[0], DEGREE
    nv = S * (n + 1)
    D = [diff_matrix_r(n, r) for r in range(CONTINUITY + 1)]
    rows, rhs = [], []
    zero = np.zeros(np.shape(points)[1:])

    def row() -> np.ndarray:
        return np.zeros(nv)

    for r in range(CONTINUITY + 1):  # start: p = start, derivatives 0
        a = row()
        a[: n + 1] = D[r][0]
        rows.append(a)
        rhs.append(points[0] if r == 0 else zero)
        a = row()
        a[(S - 1) * (n + 1) :] = D[r][-1]
        rows.append(a)
        rhs.append(points[-1] if r == 0 else zero)
    for j in range(S - 1):
        for r in range(CONTINUITY + 1):
            a = row()
            a[j * (n + 1) : (j + 1) * (n + 1)] = D[r][-1] / T[j] ** r
            a[(j + 1) * (n + 1) : (j + 2) * (n + 1)] = -D[r][0] / T[j + 1] ** r
            rows.append(a)
            rhs.append(zero)
        if fixed[j + 1]:
            a = row()
            a[(j + 1) * (n + 1) - 1] = 1.0
            rows.append(a)
            rhs.append(points[j + 1])
    A = np.array(rows)
    b = np.array(rhs, float)
    scale = np.abs(A).max(axis=1)
    return A / scale[:, None], b / scale.reshape(-1, *([1] * (b.ndim - 1)))


def _cost(T: np.ndarray) -> sp.csc_matrix:
    """Block-diagonal Hessian of the snap integral sum_j T_j^-7 c_j' D4' G D4 c_j (one axis), max |entry| 1.

    Sparse: the blocks are 8 x 8, the dense matrix (8 S)^2.
    """
    import scipy.sparse as sp

    n = DEGREE
    D4 = diff_matrix_r(n, 4)
    Q = D4.T @ gram(n - 4) @ D4
    w = T ** -(2 * 4 - 1)
    w = w / (w.max() * np.abs(Q).max())
    return sp.block_diag([Q * wj for wj in w], format="csc")


def solve_min_snap(
    points: np.ndarray, T: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray, fixed: np.ndarray | None = None
) -> PiecewiseBezier:
    """Minimum-snap curve through the junction points' corridor.

    points (S+1, m): start, junctions, goal (junction positions are free unless ``fixed``); T (S,) durations;
    box_lo/box_hi (S, m): segment boxes. Returns the PiecewiseBezier with knots cumsum(T).
    """
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    S, m = box_lo.shape
    n = DEGREE
    fixed = np.zeros(S + 1, bool) if fixed is None else np.asarray(fixed, bool)
    # uniform time scaling leaves the optimal control points unchanged: solve with mean(T) = 1 (conditioning)
    Tn = T / T.mean()
    H = _cost(Tn)
    lo = np.repeat(box_lo + SLACK, n + 1, axis=0)  # (S*(n+1), m)
    hi = np.repeat(box_hi - SLACK, n + 1, axis=0)
    thin = lo > hi
    lo[thin] = hi[thin] = 0.5 * (lo[thin] + hi[thin])
    sols: list = []
    need_qp: list[int] = []
    nv = S * (n + 1)
    A, B = _constraints(points, Tn, fixed)
    eqs = [(A, B[:, i]) for i in range(m)]
    # The equality rows depend on T and the fixed junctions only, not on the axis: one sparse LU of the KKT
    # system serves every axis. Sparse (SuperLU) rather than dense LAPACK: no BLAS thread pool, whose
    # spinning threads made planning times swing by 10x on a busy machine.
    kkt = sp.bmat([[H, sp.csc_matrix(A.T)], [sp.csc_matrix(A), None]], format="csc")
    rhs = np.stack([np.concatenate([np.zeros(nv), b]) for _, b in eqs], axis=1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", spla.MatrixRankWarning)
            X = spla.splu(kkt).solve(rhs)[:nv]
        X = np.where(np.isfinite(X), X, np.nan)
    except (RuntimeError, spla.MatrixRankWarning):
        X = np.full((nv, m), np.nan)
    for i in range(m):
        x = X[:, i]
        ok = bool(np.all(x >= lo[:, i] - 1e-12) and np.all(x <= hi[:, i] + 1e-12))
        sols.append(x if ok else None)
        if not ok:
            need_qp.append(i)
    if need_qp:
        xs = _clarabel_qp(H, [eqs[i] for i in need_qp], lo[:, need_qp], hi[:, need_qp])
        for i, x in zip(need_qp, xs, strict=True):
            sols[i] = np.clip(x, lo[:, i], hi[:, i])  # clip the solver's last 1e-9 into the (shrunk) box
    ctrl = np.stack([x.reshape(S, n + 1) for x in sols], axis=-1)
    return PiecewiseBezier(np.concatenate([[0.0], np.cumsum(T)]), ctrl)


def _clarabel_qp(H: sp.csc_matrix, eqs: list, lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    import clarabel
    import scipy.sparse as sp

    k, nv = len(eqs), H.shape[0]
    P = sp.block_diag([sp.triu(H, format="csc")] * k, format="csc")
    Aeq = sp.block_diag([sp.csr_matrix(eqs[0][0])] * k, format="csc")  # the same rows on every axis
    beq = np.concatenate([b for _, b in eqs])
    eye = sp.identity(k * nv, format="csc")
    A = sp.vstack([Aeq, eye, -eye], format="csc")
    ub, lb = hi.T.reshape(-1), lo.T.reshape(-1)
    rhs = np.concatenate([beq, ub, -lb])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(
        P,
        np.zeros(k * nv),
        A,
        rhs,
        [clarabel.ZeroConeT(Aeq.shape[0]), clarabel.NonnegativeConeT(2 * k * nv)],
        settings,
    )
    sol = solver.solve()
    status = str(sol.status)
    if "Solved" not in status:
        raise TrajectoryError(f"corridor QP not solved: {status}")
    x = np.asarray(sol.x)
    return [x[i * nv : (i + 1) * nv] for i in range(k)]


def sampled_peaks(ref: PiecewiseBezier, per_segment: int = 48) -> list[float]:
    """Max of ||v||, ||a||, ||j|| over a dense sample (per_segment points per segment, ends included)."""
    s = np.linspace(0.0, 1.0, per_segment)
    t = (ref.knots[:-1, None] + ref.durations[:, None] * s[None]).reshape(-1)
    _, v, a, j = ref.evaluate(t)
    return [float(np.linalg.norm(x, axis=1).max()) for x in (v, a, j)]


def time_scale(ref: PiecewiseBezier, limits: Limits, headroom: float = 1.03) -> tuple[PiecewiseBezier, float]:
    """Stretch time uniformly so that the peak ||v||, ||a||, ||j|| meet the limits (the tightest one exactly).

    alpha = max_r (headroom * peak_r / lim_r)^(1/r); the r-th derivative scales by alpha^-r, the path, hence
    the corridor and the certificate, is unchanged. Peaks come from a dense sample (the hodograph hull bound
    is up to 3x too conservative for a lone rest-to-rest segment); ``headroom`` covers what lies between
    samples. Limits are dynamic feasibility targets, not part of the safety proof. Returns (scaled, alpha).
    """
    peaks = sampled_peaks(ref)
    lims = (limits.v_max, limits.a_max, limits.j_max)
    alpha = max(
        (headroom * p / lim) ** (1.0 / r) for r, (p, lim) in enumerate(zip(peaks, lims, strict=True), start=1)
    )
    return ref.scaled(alpha), alpha
