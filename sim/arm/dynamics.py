"""Planar n-link arm: M(q) qdd + C(q, qd) qd + G(q) + F_v(qd) = tau + tau_d (eq. 14) and the tool tip (12).

Everything is a pure function of the parameters and the state. Angles are absolute per link,
theta_i = q_1 + ... + q_i; u_j = (cos theta_j, sin theta_j) and n_j = (-sin theta_j, cos theta_j).
With A[i, j] the lever of link j in the position of body i (l_j for j < i, the centre-of-mass distance for
j = i), the translational inertia is M = T (W o cos(theta_j - theta_k)) T^T with W = sum_i m_i A_i A_i^T and
T the upper-triangular ones matrix (Kane's method); the velocity-product term is
C qd = -T (W o sin(theta_k - theta_j)) thetadot^2, and gravity G = g T (w o cos theta) with w = sum_i m_i A_i.
"""

from __future__ import annotations

from dataclasses import dataclass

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
        return cls(params, T, W, w, M_rot, lengths, np.asarray(params.friction, float))

    @property
    def n(self) -> int:
        return self.params.n


def _trig(model: ArmModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """cos and sin of the absolute link angles theta = cumsum(q), and cos(theta_j - theta_k)."""
    theta = np.cumsum(q)
    c, s = np.cos(theta), np.sin(theta)
    return c, s, np.outer(c, c) + np.outer(s, s)


def mass_matrix(model: ArmModel, q: np.ndarray) -> np.ndarray:
    """M(q) of eq. (14), symmetric positive definite (n, n)."""
    _, _, C = _trig(model, q)
    return model.T @ (model.W * C) @ model.T.T + model.M_rot


def _bias(model: ArmModel, c: np.ndarray, s: np.ndarray, qd: np.ndarray) -> np.ndarray:
    thetad = np.cumsum(qd)
    S = np.outer(c, s) - np.outer(s, c)  # S[j, k] = sin(theta_k - theta_j)
    coriolis = -model.T @ ((model.W * S) @ (thetad * thetad))
    gravity = model.params.gravity * (model.T @ (model.w * c))
    return coriolis + gravity + model.friction * qd


def bias_torque(model: ArmModel, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, qd) qd + G(q) + F_v(qd) of eq. (14)."""
    c, s, _ = _trig(model, q)
    return _bias(model, c, s, qd)


def joint_acceleration(model: ArmModel, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """qdd = M^-1 (tau - C qd - G - F_v); tau already includes any external torque tau_d."""
    c, s, C = _trig(model, q)
    M = model.T @ (model.W * C) @ model.T.T + model.M_rot
    return np.linalg.solve(M, tau - _bias(model, c, s, qd))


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
