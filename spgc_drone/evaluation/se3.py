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

import math
from dataclasses import dataclass, field

import numpy as np

from spgc_drone.control.attitude import QuadAllocation
from spgc_drone.control.config import NominalVehicle
from spgc_drone.control.quad import ActuatorCommand, Reference, VehicleMeasurement
from spgc_drone.control.rotation import quat_to_rot
from spgc_drone.evaluation.plugin import TrackStep, track_output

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


def hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def vee(S: np.ndarray) -> np.ndarray:
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def desired_attitude(A: np.ndarray, A_dot: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """R_d (3, 3) with b3d = -A/|A| and heading ``yaw``, and W_d (3,) with hat(W_d) = R_d' R_d_dot for the
    given A_dot (yaw held constant). Lee et al. 2010, Section III-A; derivatives by the chain rule."""
    nA = math.sqrt(float(A @ A))
    b3 = -A / nA
    b3_dot = -(A_dot / nA - A * float(A @ A_dot) / nA**3)
    b1d = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    c = _cross(b3, b1d)
    nc = math.sqrt(float(c @ c))
    if nc < 1e-9:  # thrust axis along the heading: pick the world y axis for b2
        b1d = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        c = _cross(b3, b1d)
        nc = math.sqrt(float(c @ c))
    b2 = c / nc
    c_dot = _cross(b3_dot, b1d)
    b2_dot = (c_dot - b2 * float(b2 @ c_dot)) / nc
    b1 = _cross(b2, b3)
    b1_dot = _cross(b2_dot, b3) + _cross(b2, b3_dot)
    R_d = np.column_stack((b1, b2, b3))
    W_d = np.array([float(b3 @ b2_dot), float(b1 @ b3_dot), float(b2 @ b1_dot)])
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
        self._kx, self._kv = np.asarray(g.kx, float), np.asarray(g.kv, float)
        self._kR, self._kW = np.asarray(g.kR, float), np.asarray(g.kW, float)
        self._f_max = 0.95 * self.allocation.thrust_scale
        self._f_prev = self.vehicle.mass * self.vehicle.gravity
        self.eps_lo = np.asarray(self.eps_lo, float)
        self.eps_hi = np.asarray(self.eps_hi, float)

    def update(self, meas: VehicleMeasurement, ref: Reference) -> TrackStep:
        m, g = self.vehicle.mass, self.vehicle.gravity
        R = np.array(quat_to_rot(meas.q))
        b3 = R[:, 2]
        e_x = np.asarray(meas.p, float) - np.asarray(ref.p, float)
        e_v = np.asarray(meas.v, float) - np.asarray(ref.v, float)
        a_d = np.asarray(ref.a, float)
        A = m * (-self._kx * e_x - self._kv * e_v + a_d) - m * g * E3
        saturated = False
        if A[2] > -MIN_UP_FRACTION * m * g:  # NED: an upward force has negative z
            A[2], saturated = -MIN_UP_FRACTION * m * g, True
        nA = math.sqrt(float(A @ A))
        if nA > self._f_max:
            A, saturated = A * (self._f_max / nA), True
        if self.gains.jerk_feedforward:
            e_a = g * E3 - (self._f_prev / m) * b3 - a_d
            A_dot = m * (-self._kx * e_v - self._kv * e_a + np.asarray(ref.j, float))
        else:
            A_dot = np.zeros(3)
        R_d, W_d = desired_attitude(A, A_dot, ref.yaw)
        f = max(0.0, -float(A @ b3))
        W = np.asarray(meas.gyro, float)
        RtRd = R.T @ R_d
        e_R = 0.5 * vee(RtRd.T - RtRd)
        W_d_body = RtRd @ W_d
        e_W = W - W_d_body
        JW = self.J @ W
        M = self.J @ (-self._kR * e_R - self._kW * e_W) + _cross(W, JW) - self.J @ (hat(W) @ W_d_body)
        torque_n, thrust_n = self.allocation.normalise((float(M[0]), float(M[1]), float(M[2])), f)
        self._f_prev = thrust_n * self.allocation.thrust_scale
        return TrackStep(ActuatorCommand(torque_n, thrust_n), track_output(meas.p, ref.p, self.eps_lo, self.eps_hi),
                         saturated)
