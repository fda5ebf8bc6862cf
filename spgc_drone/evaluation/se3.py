"""Geometric tracking control on SE(3) (Lee, Leok, McClamroch, CDC 2010), with jerk feed-forward: a baseline.

NED world and FRD body are the paper's own frames (its e3 points down, thrust acts along -b3), so the law is
written as printed, with the gains per unit mass (position) and per unit inertia (attitude) so that one set
suits any vehicle of this shape:

    A      = m (-kx e_x - kv e_v + a_d) - m g e3           b3d = -A / |A|        f = -A . R e3     (eqs. 11-13)
    A_dot  = m (-kx e_v - kv e_a + j_d)                     (the "usual" jerk feed-forward: b3d_dot, Omega_d)
    R_d    = [b2d x b3d, b2d, b3d],  b2d = b3d x b1d / |b3d x b1d|,  b1d = (cos yaw, sin yaw, 0)
    e_R    = vee(R_d' R - R' R_d) / 2,  e_W = W - R' R_d W_d
    M      = J (-kR e_R - kW e_W) + W x J W - J hat(W) R' R_d W_d                              (eq. 14)

The Omega_d_dot term of eq. 14 is left out (it needs snap and the second derivative of the state; common
practice, e.g. RotorPy's SE3Control, does the same). e_a uses the model's acceleration from the last thrust
command, g e3 - (f/m) b3, not the accelerometer, so the feed-forward carries no sensor noise. The controller
sees only the nominal vehicle (spgc_drone.control.config.NominalVehicle), like every controller here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spgc_drone.control.attitude import QuadAllocation
from spgc_drone.control.config import NominalVehicle
from spgc_drone.control.quad import ActuatorCommand, Reference, VehicleMeasurement
from spgc_drone.evaluation.plugin import BatchCommand, TrackStep, batch_violation, track_output
from spgc_drone.geometry import quat_to_rot

Vec3 = tuple[float, float, float]
E3 = np.array([0.0, 0.0, 1.0])
MIN_UP_FRACTION = 0.2
"""The commanded force keeps at least this fraction of the weight upward (no commanded free fall)."""


@dataclass(frozen=True)
class SE3Gains:
    """kx, kv in 1/s^2 and 1/s (per unit mass); kR, kW in 1/s^2 and 1/s (per unit inertia).

    Position gains are RotorPy's SE3Control defaults (kp_pos 6.5, kd_pos 4.0 per kg: natural frequency 2.5
    rad/s, damping 0.8); attitude gains equal the companion's INDI loop (spgc_drone.control.config.
    AttitudeGains), so SE(3) and SP-PGC share the inner bandwidth this vehicle's 30 ms motors allow.
    """

    kx: Vec3 = (6.5, 6.5, 6.5)
    kv: Vec3 = (4.0, 4.0, 4.0)
    kR: Vec3 = (220.0, 220.0, 40.0)
    kW: Vec3 = (26.0, 26.0, 10.0)
    jerk_feedforward: bool = True


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (np.cross costs ~30 us on 3-vectors; this runs several times a step)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


# Vectors are component-first, (3,) for one vehicle or (3, N) for N, matrices (3, 3) or (3, 3, N): the law
# below is written once for both; these three are the only operations that differ by shape.

def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


# Many matrices are multiplied entry by entry in a fixed order (not einsum, whose summation order depends on
# N): a case's figures must not depend on which other cases share its batch.

def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    if A.ndim == 2:
        return A @ B
    return np.array([[A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j] for j in range(3)]
                     for i in range(3)])


def _mv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    if A.ndim == 2:
        return A @ v
    return np.array([A[i, 0] * v[0] + A[i, 1] * v[1] + A[i, 2] * v[2] for i in range(3)])


def _t(A: np.ndarray) -> np.ndarray:
    return A.swapaxes(0, 1)


def hat(w: np.ndarray) -> np.ndarray:
    z = np.zeros_like(w[0])
    return np.array([[z, -w[2], w[1]], [w[2], z, -w[0]], [-w[1], w[0], z]])


def vee(S: np.ndarray) -> np.ndarray:
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def desired_attitude(A: np.ndarray, A_dot: np.ndarray, yaw) -> tuple[np.ndarray, np.ndarray]:
    """R_d (3, 3) with b3d = -A/|A| and heading ``yaw``, and W_d (3,) with hat(W_d) = R_d' R_d_dot for the
    given A_dot (yaw held constant). Lee et al. 2010, Section III-A; derivatives by the chain rule.
    (A, A_dot (3, N) and yaw (N,) give R_d (3, 3, N) and W_d (3, N).)"""
    nA = np.sqrt(_dot(A, A))
    b3 = -A / nA
    b3_dot = -(A_dot / nA - A * _dot(A, A_dot) / nA**3)
    c_yaw, s_yaw, zero = np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)
    b1d = np.array([c_yaw, s_yaw, zero])
    c = _cross(b3, b1d)
    # Thrust axis along the heading: pick the world y axis for b2.
    along = np.sqrt(_dot(c, c)) < 1e-9
    b1d = np.where(along, np.array([-s_yaw, c_yaw, zero]), b1d)
    c = np.where(along, _cross(b3, b1d), c)
    nc = np.sqrt(_dot(c, c))
    b2 = c / nc
    c_dot = _cross(b3_dot, b1d)
    b2_dot = (c_dot - b2 * _dot(b2, c_dot)) / nc
    b1 = _cross(b2, b3)
    b1_dot = _cross(b2_dot, b3) + _cross(b2, b3_dot)
    R_d = np.stack((b1, b2, b3), axis=1)
    W_d = np.array([_dot(b3, b2_dot), _dot(b1, b3_dot), _dot(b2, b1_dot)])
    return R_d, W_d


@dataclass
class SE3Controller:
    """Lee's geometric controller as a companion plug-in: ``update(measurement, reference) -> TrackStep``."""

    vehicle: NominalVehicle
    eps_lo: np.ndarray
    eps_hi: np.ndarray
    gains: SE3Gains = field(default_factory=SE3Gains)

    def __post_init__(self) -> None:
        g = self.gains
        for name in ("kx", "kv", "kR", "kW"):
            if min(getattr(g, name)) <= 0.0:
                raise ValueError(f"SE3Gains.{name} must be > 0 on every axis, got {getattr(g, name)}")
        self.allocation = QuadAllocation(self.vehicle)
        self.J = np.diag(self.vehicle.inertia)
        self._J = np.asarray(self.vehicle.inertia, float)  # diagonal: J @ x == _J * x
        self._kx, self._kv = np.asarray(g.kx, float), np.asarray(g.kv, float)
        self._kR, self._kW = np.asarray(g.kR, float), np.asarray(g.kW, float)
        self._f_max = 0.95 * self.allocation.thrust_scale
        self._f_prev = self.vehicle.mass * self.vehicle.gravity
        self.eps_lo = np.asarray(self.eps_lo, float)
        self.eps_hi = np.asarray(self.eps_hi, float)

    def _command(self, q, p, v, W, p_d, v_d, a_d, j_d, yaw):
        """Eqs. 11-14 on one sample: (torque_n, thrust_n, saturated), vectors (3,) or (3, N)."""
        m, g = self.vehicle.mass, self.vehicle.gravity
        col = (lambda a: a) if p.ndim == 1 else (lambda a: a[:, None])  # noqa: E731  per-axis constants
        e3, kx, kv, kR, kW, J = (col(a) for a in (E3, self._kx, self._kv, self._kR, self._kW, self._J))
        R = np.array(quat_to_rot(q))
        b3 = R[:, 2]
        e_x = p - p_d
        e_v = v - v_d
        A = m * (-kx * e_x - kv * e_v + a_d) - m * g * e3
        up = A[2] > -MIN_UP_FRACTION * m * g  # NED: an upward force has negative z
        A[2] = np.where(up, -MIN_UP_FRACTION * m * g, A[2])
        nA = np.sqrt(_dot(A, A))
        over = nA > self._f_max
        A = np.where(over, A * (self._f_max / nA), A)
        saturated = up | over
        if self.gains.jerk_feedforward:
            e_a = g * e3 - (self._f_prev / m) * b3 - a_d
            A_dot = m * (-kx * e_v - kv * e_a + j_d)
        else:
            A_dot = np.zeros_like(A)
        R_d, W_d = desired_attitude(A, A_dot, yaw)
        f = np.maximum(0.0, -_dot(A, b3))
        RtRd = _mm(_t(R), R_d)
        e_R = 0.5 * vee(_t(RtRd) - RtRd)
        W_d_body = _mv(RtRd, W_d)
        e_W = W - W_d_body
        M = J * (-kR * e_R - kW * e_W) + _cross(W, J * W) - J * _mv(hat(W), W_d_body)
        s = self.allocation.torque_scale
        torque_n = np.clip(np.array([M[0] / s[0], M[1] / s[1], M[2] / s[2]]), -1.0, 1.0)
        thrust_n = np.clip(f / self.allocation.thrust_scale, 0.0, 1.0)
        self._f_prev = thrust_n * self.allocation.thrust_scale
        return torque_n, thrust_n, saturated

    def update(self, meas: VehicleMeasurement, ref: Reference) -> TrackStep:
        arr = np.asarray
        torque_n, thrust_n, saturated = self._command(
            arr(meas.q, float), arr(meas.p, float), arr(meas.v, float), arr(meas.gyro, float), arr(ref.p, float),
            arr(ref.v, float), arr(ref.a, float), arr(ref.j, float), ref.yaw)
        torque = (float(torque_n[0]), float(torque_n[1]), float(torque_n[2]))
        return TrackStep(ActuatorCommand(torque, float(thrust_n)),
                         track_output(meas.p, ref.p, self.eps_lo, self.eps_hi), bool(saturated))

    def update_batch(self, meas, ref) -> BatchCommand:
        """N vehicles at once: measurement fields (N, k), reference fields (N, 3), the same law."""
        n = len(meas.p)
        if np.ndim(self._f_prev) == 0:
            self._f_prev = np.full(n, self._f_prev)
        yaw = np.broadcast_to(np.asarray(ref.yaw, float), (n,))
        torque_n, thrust_n, saturated = self._command(
            meas.q.T, meas.p.T, meas.v.T, meas.gyro.T, ref.p.T, ref.v.T, ref.a.T, ref.j.T, yaw)
        return BatchCommand(torque_n.T, thrust_n, batch_violation(meas.p, ref.p, self.eps_lo, self.eps_hi),
                            saturated)
