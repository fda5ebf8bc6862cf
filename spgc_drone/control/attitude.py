"""Attitude for the drone: thrust vector -> attitude target, and incremental dynamic inversion (INDI).

The position loop's u is the world-frame thrust vector (N). Its direction and the yaw give the attitude
target; its projection on the current body thrust axis gives the collective thrust. The attitude loop is the
same one-step-backward idea as eqs. (5)-(8) applied to (9b): the torque increment is J (alpha_des - alpha_f)
on top of the realised torque tau_0, with alpha_f the derivative of the filtered gyro and tau_0 filtered alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from spgc_drone.control.config import AttitudeGains, NominalVehicle
from spgc_drone.control.filters import Butterworth2
from spgc_drone.geometry import (
    SCALAR,
    Elementwise,
    lever,
    normalisation_scales,
    quadx_wrench,
    rot_to_quat,
    rot_to_quat_batch,
)
from spgc_drone.geometry.quaternion import quat_conj_mul


def _cross(a: Sequence, b: Sequence) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Sequence, b: Sequence):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def thrust_vector_to_attitude(
    u: Sequence[float], yaw: float, u_dot: Sequence[float] | None = None, ops: Elementwise = SCALAR
) -> tuple[tuple[float, float, float, float], tuple[float, float, float]]:
    """Attitude target (w, x, y, z) whose body -z axis points along u, with heading ``yaw``; and the body
    rates (p, q, 0) that turn that axis as u turns (feed-forward from u_dot, e.g. m * jerk of the reference).

    In NED the thrust acts along -z_body, so z_b = -u/|u|. x_b is the heading direction projected orthogonal to
    z_b. With z_b_dot = -(I - z_b z_b^T) u_dot / |u| and z_b_dot = q x_b - p y_b (body rates), p and q follow.
    With ops = ARRAY, u and u_dot are (3, N) and yaw (N,) or a float: q_des is then (4, N), the rates (3, N).
    """
    ux, uy, uz = u[0], u[1], u[2]
    n = ops.sqrt(ux * ux + uy * uy + uz * uz)
    tiny = n < 1e-6
    if tiny is not False and ops.any(tiny):  # on floats a condition is a bool: no call to ask it
        ux, uy, uz, n = ops.where(tiny, 0.0, ux), ops.where(tiny, 0.0, uy), ops.where(tiny, -1.0, uz), \
            ops.where(tiny, 1.0, n)
    # The axes by component (the cross and dot products written out: the 1 kHz loop's floats, no calls).
    zb0, zb1, zb2 = -ux / n, -uy / n, -uz / n
    zero = 0.0 * n
    c, s = ops.cos(yaw), ops.sin(yaw)
    yb0, yb1, yb2 = zb1 * zero - zb2 * s, zb2 * c - zb0 * zero, zb0 * s - zb1 * c  # z_b x (cos yaw, sin yaw, 0)
    yy = yb0 * yb0 + yb1 * yb1 + yb2 * yb2
    flat = yy < 1e-12
    if flat is not False and ops.any(flat):  # thrust axis horizontal along the heading: pick any orthogonal y
        alt = _cross((zb0, zb1, zb2), (zero, zero, zero + 1.0))
        yb0, yb1, yb2 = (ops.where(flat, a, b) for a, b in zip(alt, (yb0, yb1, yb2), strict=True))
        yy = yb0 * yb0 + yb1 * yb1 + yb2 * yb2
    ny = ops.sqrt(yy)
    yb0, yb1, yb2 = yb0 / ny, yb1 / ny, yb2 / ny
    xb0, xb1, xb2 = yb1 * zb2 - yb2 * zb1, yb2 * zb0 - yb0 * zb2, yb0 * zb1 - yb1 * zb0  # y_b x z_b
    R = ((xb0, yb0, zb0), (xb1, yb1, zb1), (xb2, yb2, zb2))
    q_des = rot_to_quat(R) if ops is SCALAR else rot_to_quat_batch(R)
    if u_dot is None:
        return q_des, (zero, zero, zero)
    xb, yb, zb = (xb0, xb1, xb2), (yb0, yb1, yb2), (zb0, zb1, zb2)
    k = _dot(zb, u_dot)
    # (I - zb zb^T) applied to -u_dot/|u|, written with zb = -u/|u|
    zdot = (-(u_dot[0] + k * zb[0]) / n, -(u_dot[1] + k * zb[1]) / n, -(u_dot[2] + k * zb[2]) / n)
    return q_des, (-_dot(zdot, yb), _dot(zdot, xb), zero)


class QuadAllocation:
    """The nominal quad-X allocation (PX4 motor order) and the normalisation of SET_ACTUATOR_CONTROL_TARGET.

    Motor 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW, at 45 degrees, lever
    a = arm/sqrt(2). Roll = sum(-y_i T_i), pitch = sum(x_i T_i), yaw = k (T1 + T2 - T3 - T4).
    Normalised: roll/pitch 1.0 = 2 a T_max, yaw 1.0 = 2 k T_max, thrust 1.0 = 4 T_max.
    """

    def __init__(self, vehicle: NominalVehicle) -> None:
        self.a = lever(vehicle.arm_length)
        self.k = vehicle.yaw_torque_per_thrust
        self.T_max = vehicle.rotor_thrust_max
        rp, yaw, self.thrust_scale = normalisation_scales(self.a, self.k, self.T_max)
        self.torque_scale = (rp, rp, yaw)

    def wrench(self, T: Sequence[float]) -> tuple[tuple[float, float, float], float]:
        """Body torques (N m) and collective thrust (N) of rotor thrusts T (N)."""
        roll, pitch, yaw, thrust = quadx_wrench(self.a, self.k, *T)
        return (roll, pitch, yaw), thrust

    def normalise(self, torque: Sequence[float], thrust: float) -> tuple[tuple[float, float, float], float]:
        s = self.torque_scale
        clip = SCALAR.clip
        return (
            (clip(torque[0] / s[0], -1.0, 1.0), clip(torque[1] / s[1], -1.0, 1.0), clip(torque[2] / s[2], -1.0, 1.0)),
            clip(thrust / self.thrust_scale, 0.0, 1.0),
        )


@dataclass(slots=True)
class AttitudeOutput:
    """One INDI step: the torque command and the signals the log keeps."""

    tau: tuple[float, float, float]
    alpha_des: tuple[float, float, float]
    alpha_f: tuple[float, float, float]
    att_error: tuple[float, float, float]


class INDIAttitude:
    """Incremental dynamic inversion on angular acceleration.

    alpha_des = Kp * 2 sign(q_e,w) q_e,vec + Kd * (omega_ff - omega)
    tau       = tau_0f + J (alpha_des - alpha_f)
    with q_e = q^-1 q_des, alpha_f the backward difference of the filtered gyro, and tau_0f the realised torque
    through the same filter (synchronised). Both use the sample's actual interval ``dt`` (None: 1 / rate_hz):
    an autopilot's stream at 250 Hz differenced as if it were 1 kHz overstates alpha_f fourfold, and the
    increment then fights the vehicle instead of inverting it.
    """

    def __init__(self, gains: AttitudeGains, vehicle: NominalVehicle, rate_hz: float) -> None:
        self.Kp = gains.Kp
        self.Kd = gains.Kd
        self.J = vehicle.inertia
        self.dt = 1.0 / rate_hz
        # The gyro and the realised torque through the same filter (synchronised): one of six channels.
        self._f = Butterworth2(gains.gyro_filter_hz, rate_hz, 6)
        self._w_prev: list[float] | None = None
        self._tilt_limit = gains.tilt_accel_limit
        lead = gains.motor_lead_tau
        self._lead = None if lead is None else (float(vehicle.motor_tau), float(lead))
        self._lead_x: list[float] = [0.0, 0.0]
        self._lead_y: list[float] = [0.0, 0.0]

    def update(
        self,
        q: Sequence[float],
        gyro: Sequence[float],
        tau_realised: Sequence[float],
        q_des: Sequence[float],
        omega_ff: Sequence[float],
        dt: float | None = None,
    ) -> AttitudeOutput:
        x = [*gyro, *tau_realised]
        first = self._w_prev is None
        if first:
            self._f.reset(x)
            self._w_prev = x[:3]
        dt = self.dt if dt is None else dt
        w0, w1, w2, tau0_0, tau0_1, tau0_2 = self._f.update(x, dt)
        inv_dt = 1.0 / dt
        w_prev = self._w_prev
        alpha_f = ((w0 - w_prev[0]) * inv_dt, (w1 - w_prev[1]) * inv_dt, (w2 - w_prev[2]) * inv_dt)
        self._w_prev = (w0, w1, w2)
        tau, alpha_des, err = indi_terms(quat_conj_mul(q, q_des), gyro, omega_ff, (tau0_0, tau0_1, tau0_2), alpha_f,
                                         self.Kp, self.Kd, self.J, self._tilt_limit)
        if self._lead is not None:
            tau = self._motor_lead(tau, first, dt)
        return AttitudeOutput(tau, alpha_des, alpha_f, err)

    def _motor_lead(self, tau: tuple[float, float, float], first: bool, dt: float) -> tuple[float, float, float]:
        """Roll and pitch torque through the motor-inverse lead (yaw is left to the slow yaw loop)."""
        tn, tf = self._lead
        if first:
            self._lead_x = [tau[0], tau[1]]
            self._lead_y = [tau[0], tau[1]]
            return tau
        out = [0.0, 0.0]
        for i in range(2):
            out[i] = lead_step(tn, tf, dt, tau[i], self._lead_x[i], self._lead_y[i])
            self._lead_x[i] = tau[i]
            self._lead_y[i] = out[i]
        return (out[0], out[1], tau[2])


def indi_terms(qe, gyro, omega_ff, tau0, alpha_f, Kp, Kd, J, tilt_limit, ops: Elementwise = SCALAR):
    """The INDI law per axis: (tau, alpha_des, att_error), each a 3-tuple of floats or of (N,) arrays.

    err = 2 sign(q_e,w) q_e,vec; alpha_des = Kp err + Kd (omega_ff - omega), roll and pitch limited by the
    square-root braking curve when ``tilt_limit`` is set; tau = tau_0f + J (alpha_des - alpha_f). ``qe`` is
    q^-1 q_des; gains Kp, Kd, J are per axis.

    The tilt priority treats roll and pitch as a rate cascade: alpha_des = Kd (omega_cmd + omega_ff - omega)
    with omega_cmd = (Kp / Kd) err is the PD exactly; the demand is limited to sqrt(2 a |err|) (a =
    tilt_limit), the rate from which the vehicle can still brake to the target at a, so a tilt demand beyond the
    torque the rotors have does not overshoot into a saturated limit cycle.
    """
    s = ops.where(qe[0] >= 0.0, 2.0, -2.0)
    err = (s * qe[1], s * qe[2], s * qe[3])
    # Written out per axis (roll, pitch, yaw): the 1 kHz loop's floats then need no loop.
    alpha_des = [Kp[0] * err[0] + Kd[0] * (omega_ff[0] - gyro[0]), Kp[1] * err[1] + Kd[1] * (omega_ff[1] - gyro[1]),
                 Kp[2] * err[2] + Kd[2] * (omega_ff[2] - gyro[2])]
    if tilt_limit is not None:
        for i in range(2):
            e = err[i]
            w_cmd = Kp[i] / Kd[i] * e
            w_max = ops.sqrt(2.0 * tilt_limit * ops.abs(e))
            over = ops.abs(w_cmd) > w_max
            if ops.any(over):
                limited = Kd[i] * (ops.where(e > 0, w_max, -w_max) + omega_ff[i] - gyro[i])
                alpha_des[i] = ops.where(over, limited, alpha_des[i])
    tau = (tau0[0] + J[0] * (alpha_des[0] - alpha_f[0]), tau0[1] + J[1] * (alpha_des[1] - alpha_f[1]),
           tau0[2] + J[2] * (alpha_des[2] - alpha_f[2]))
    return tau, tuple(alpha_des), err


def lead_step(tn: float, tf: float, dt: float, x: float, x_prev: float, y_prev: float) -> float:
    """One backward-Euler step of (1 + tn s) / (1 + tf s)."""
    return (tf * y_prev + tn * (x - x_prev) + dt * x) / (tf + dt)

