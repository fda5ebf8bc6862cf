"""Planar n-link arm: M(q) qdd + C(q, qd) qd + G(q) + F_v(qd) = tau + tau_d (eq. 14) and the tool tip (12).

Everything is a pure function of the parameters and the state. Angles are absolute per link,
theta_i = q_1 + ... + q_i; u_j = (cos theta_j, sin theta_j) and n_j = (-sin theta_j, cos theta_j).
With A[i, j] the lever of link j in the position of body i (l_j for j < i, the centre-of-mass distance for
j = i), the translational inertia is M = T (W o cos(theta_j - theta_k)) T^T with W = sum_i m_i A_i A_i^T and
T the upper-triangular ones matrix (Kane's method); the velocity-product term is
C qd = -T (W o sin(theta_k - theta_j)) thetadot^2, and gravity G = g T (w o cos theta) with w = sum_i m_i A_i.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import cos, sin, sqrt

import numpy as np

from sim.arm.params import ArmParams, ToolParams


@dataclass(frozen=True)
class ArmModel:
    """Constant matrices of an arm, precomputed once from ArmParams (W, w, T, rotational inertia)."""

    params: ArmParams
    T: np.ndarray
    W: np.ndarray
    w: np.ndarray
    M_rot: np.ndarray
    lengths: np.ndarray
    friction: np.ndarray
    W_l: list = field(default_factory=list, repr=False)
    w_l: list = field(default_factory=list, repr=False)
    M_rot_l: list = field(default_factory=list, repr=False)
    friction_l: list = field(default_factory=list, repr=False)

    @classmethod
    def build(cls, params: ArmParams) -> ArmModel:
        n = params.n
        lengths = np.asarray(params.lengths, float)
        A = np.zeros((n + 1, n))
        masses = np.zeros(n + 1)
        for i in range(n):
            A[i, :i] = lengths[:i]
            A[i, i] = params.com[i]
            masses[i] = params.masses[i]
        A[n] = lengths  # payload point mass at the flange
        masses[n] = params.payload_mass
        W = np.einsum("i,ij,ik->jk", masses, A, A)
        w = masses @ A
        T = np.triu(np.ones((n, n)))
        inertia = np.asarray(params.inertia, float)
        # sum over bodies i >= max(k, l) of I_i: Jw_i = [1 .. 1 (i times), 0 ..]
        tail = np.cumsum(inertia[::-1])[::-1]
        idx = np.maximum.outer(np.arange(n), np.arange(n))
        M_rot = tail[idx]
        friction = np.asarray(params.friction, float)
        return cls(params, T, W, w, M_rot, lengths, friction, W.tolist(), w.tolist(), M_rot.tolist(),
                   friction.tolist())

    @property
    def n(self) -> int:
        return self.params.n


# The 1 kHz loop evaluates eq. (14) eight times a sample on 2- and 3-vectors, where numpy's per-call overhead
# dominates; the core below is plain Python floats (about 4x faster here) and the public functions wrap it.


def _terms(model: ArmModel, q, qd) -> tuple[list[list[float]], list[float]]:
    """M(q) as nested lists and the bias C(q, qd) qd + G(q) + F_v(qd) as a list, from the sums above."""
    n = model.n
    W, w, Mr, fr, g = model.W_l, model.w_l, model.M_rot_l, model.friction_l, model.params.gravity
    c, s, td2 = [0.0] * n, [0.0] * n, [0.0] * n
    th = thd = 0.0
    for j in range(n):
        th += q[j]
        thd += qd[j]
        c[j], s[j], td2[j] = cos(th), sin(th), thd * thd
    # X = W o cos(theta_j - theta_k); M = T X T^T + M_rot as suffix sums over both indices.
    R = [[0.0] * n for _ in range(n)]
    y = [0.0] * n
    for j in range(n):
        Wj, cj, sj = W[j], c[j], s[j]
        acc = 0.0
        yj = 0.0
        for k in range(n - 1, -1, -1):
            acc += Wj[k] * (cj * c[k] + sj * s[k])
            R[j][k] = acc
            yj += Wj[k] * (s[k] * cj - c[k] * sj) * td2[k]
        y[j] = yj
    M = [[0.0] * n for _ in range(n)]
    col = [0.0] * n
    bias = [0.0] * n
    cor = grav = 0.0
    for k in range(n - 1, -1, -1):
        Rk = R[k]
        for m_ in range(n):
            col[m_] += Rk[m_]
        M[k] = [col[m_] + Mr[k][m_] for m_ in range(n)]
        cor += y[k]
        grav += w[k] * c[k]
        bias[k] = -cor + g * grav + fr[k] * qd[k]
    return M, bias


def _solve_spd(M: list[list[float]], b: list[float]) -> list[float]:
    """Solve M x = b for a small symmetric positive definite M by Cholesky (plain floats)."""
    n = len(b)
    L = [[0.0] * n for _ in range(n)]
    z = [0.0] * n
    for i in range(n):
        Li = L[i]
        for j in range(i + 1):
            Lj = L[j]
            acc = M[i][j]
            for k in range(j):
                acc -= Li[k] * Lj[k]
            Li[j] = sqrt(acc) if i == j else acc / Lj[j]
        acc = b[i]
        for k in range(i):
            acc -= Li[k] * z[k]
        z[i] = acc / Li[i]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        acc = z[i]
        for k in range(i + 1, n):
            acc -= L[k][i] * x[k]
        x[i] = acc / L[i][i]
    return x


def mass_matrix(model: ArmModel, q: np.ndarray) -> np.ndarray:
    """M(q) of eq. (14), symmetric positive definite (n, n)."""
    return np.array(_terms(model, [float(v) for v in q], [0.0] * model.n)[0])


def bias_torque(model: ArmModel, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, qd) qd + G(q) + F_v(qd) of eq. (14)."""
    return np.array(_terms(model, [float(v) for v in q], [float(v) for v in qd])[1])


def joint_acceleration_list(model: ArmModel, q, qd, tau) -> list[float]:
    """qdd = M^-1 (tau - C qd - G - F_v) on plain float sequences (the integrator's fast path)."""
    M, bias = _terms(model, q, qd)
    return _solve_spd(M, [tau[i] - bias[i] for i in range(model.n)])


def joint_acceleration(model: ArmModel, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """qdd = M^-1 (tau - C qd - G - F_v); tau already includes any external torque tau_d."""
    f = float
    return np.array(joint_acceleration_list(model, [f(v) for v in q], [f(v) for v in qd], [f(v) for v in tau]))


def joint_positions(model: ArmModel, q: np.ndarray) -> np.ndarray:
    """Base, every joint and the flange in the arm plane, (n + 1, 2)."""
    theta = np.cumsum(q)
    seg = model.lengths[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    return np.vstack([np.zeros(2), np.cumsum(seg, axis=0)])


@dataclass(frozen=True)
class TipKinematics:
    """Tool-tip position, velocity and acceleration in the arm plane (eqs. 12-13 with the drifting tool)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray


def tool_tip(model: ArmModel, tool: ToolParams, t: float, q: np.ndarray, qd: np.ndarray,
             qdd: np.ndarray | None = None) -> TipKinematics:
    """p = h(q, t) of the tool tip and its first two time derivatives (the tool drifts with t)."""
    theta = np.cumsum(q)
    thetad = np.cumsum(qd)
    u = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
    lt, ltd = tool.length(t), tool.length_dot(t)
    phi = theta[-1] + tool.angle(t)
    phid = thetad[-1] + tool.angle_rate
    ut = np.array([np.cos(phi), np.sin(phi)])
    nt = np.array([-ut[1], ut[0]])
    L = model.lengths
    p = L @ u + lt * ut
    v = (L * thetad) @ nrm + ltd * ut + lt * phid * nt
    if qdd is None:
        a = np.full(2, np.nan)
    else:
        thetadd = np.cumsum(qdd)
        a = ((L * thetadd) @ nrm - (L * thetad**2) @ u
             + 2.0 * ltd * phid * nt + lt * (thetadd[-1] * nt - phid**2 * ut))
    return TipKinematics(p, v, a)


def tip_jacobian(model: ArmModel, tool: ToolParams, t: float, q: np.ndarray) -> np.ndarray:
    """J = dh/dq of the tool tip, (2, n). For the plant analysis and the comparison case, never SP-PGC."""
    theta = np.cumsum(q)
    nrm = np.stack([-np.sin(theta), np.cos(theta)], axis=1)
    phi = theta[-1] + tool.angle(t)
    nt = np.array([-np.sin(phi), np.cos(phi)])
    cols = (model.lengths[:, None] * nrm)[::-1].cumsum(axis=0)[::-1] + tool.length(t) * nt
    return cols.T


def input_matrix(model: ArmModel, tool: ToolParams, t: float, q: np.ndarray) -> np.ndarray:
    """The true torque-to-tip-acceleration map g = J M^-1 (m, n) that Lemma 1 compares gbar with."""
    return tip_jacobian(model, tool, t, q) @ np.linalg.inv(mass_matrix(model, q))
