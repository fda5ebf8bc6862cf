"""Attitude for the drone: thrust vector -> attitude target, and incremental dynamic inversion (INDI).

The position loop's u is the world-frame thrust vector (N). Its direction and the yaw give the attitude
target; its projection on the current body thrust axis gives the collective thrust. The attitude loop is the
same one-step-backward idea as eqs. (5)-(8) applied to (9b): the torque increment is J (alpha_des - alpha_f)
on top of the realised torque tau_0, with alpha_f the derivative of the filtered gyro and tau_0 filtered alike.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from spgc_drone.control.config import AttitudeGains, NominalVehicle
from spgc_drone.control.filters import Butterworth2
from spgc_drone.control.rotation import quat_conj, quat_mul, rot_to_quat


def _unit(v: Sequence[float]) -> tuple[float, float, float]:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (v[0] / n, v[1] / n, v[2] / n)


def _cross(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def thrust_vector_to_attitude(
    u: Sequence[float], yaw: float, u_dot: Sequence[float] | None = None
) -> tuple[tuple[float, float, float, float], tuple[float, float, float]]:
    """Attitude target (w, x, y, z) whose body -z axis points along u, with heading ``yaw``; and the body
    rates (p, q, 0) that turn that axis as u turns (feed-forward from u_dot, e.g. m * jerk of the reference).

    In NED the thrust acts along -z_body, so z_b = -u/|u|. x_b is the heading direction projected orthogonal to
    z_b. With z_b_dot = -(I - z_b z_b^T) u_dot / |u| and z_b_dot = q x_b - p y_b (body rates), p and q follow.
    """
    n = math.sqrt(_dot(u, u))
    if n < 1e-6:
        u, n = (0.0, 0.0, -1.0), 1.0
    zb = (-u[0] / n, -u[1] / n, -u[2] / n)
    heading = (math.cos(yaw), math.sin(yaw), 0.0)
    yb = _cross(zb, heading)
    if _dot(yb, yb) < 1e-12:  # thrust axis horizontal along the heading: pick any orthogonal y
        yb = _cross(zb, (0.0, 0.0, 1.0))
    yb = _unit(yb)
    xb = _cross(yb, zb)
    R = ((xb[0], yb[0], zb[0]), (xb[1], yb[1], zb[1]), (xb[2], yb[2], zb[2]))
    q_des = rot_to_quat(R)
    if u_dot is None:
        return q_des, (0.0, 0.0, 0.0)
    k = _dot(zb, u_dot)
    # (I - zb zb^T) applied to -u_dot/|u|, written with zb = -u/|u|
    zdot = (-(u_dot[0] + k * zb[0]) / n, -(u_dot[1] + k * zb[1]) / n, -(u_dot[2] + k * zb[2]) / n)
    return q_des, (-_dot(zdot, yb), _dot(zdot, xb), 0.0)


class QuadAllocation:
    """The nominal quad-X allocation (PX4 motor order) and the normalisation of SET_ACTUATOR_CONTROL_TARGET.

    Motor 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW, at 45 degrees, lever
    a = arm/sqrt(2). Roll = sum(-y_i T_i), pitch = sum(x_i T_i), yaw = k (T1 + T2 - T3 - T4).
    Normalised: roll/pitch 1.0 = 2 a T_max, yaw 1.0 = 2 k T_max, thrust 1.0 = 4 T_max.
    """

    def __init__(self, vehicle: NominalVehicle) -> None:
        a = vehicle.arm_length / math.sqrt(2.0)
        self.a = a
        self.k = vehicle.yaw_torque_per_thrust
        self.T_max = vehicle.rotor_thrust_max
        self.torque_scale = (2 * a * self.T_max, 2 * a * self.T_max, 2 * self.k * self.T_max)
        self.thrust_scale = 4 * self.T_max

    def wrench(self, T: Sequence[float]) -> tuple[tuple[float, float, float], float]:
        """Body torques (N m) and collective thrust (N) of rotor thrusts T (N)."""
        a, k = self.a, self.k
        t1, t2, t3, t4 = T
        roll = a * (-t1 + t2 + t3 - t4)
        pitch = a * (t1 - t2 + t3 - t4)
        yaw = k * (t1 + t2 - t3 - t4)
        return (roll, pitch, yaw), t1 + t2 + t3 + t4

    def normalise(self, torque: Sequence[float], thrust: float) -> tuple[tuple[float, float, float], float]:
        s = self.torque_scale
        clip = lambda x, lo, hi: lo if x < lo else hi if x > hi else x  # noqa: E731
        return (
            (clip(torque[0] / s[0], -1, 1), clip(torque[1] / s[1], -1, 1), clip(torque[2] / s[2], -1, 1)),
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
        self._gyro_f = Butterworth2(gains.gyro_filter_hz, rate_hz, 3)
        self._tau_f = Butterworth2(gains.gyro_filter_hz, rate_hz, 3)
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
        first = self._w_prev is None
        if first:
            self._gyro_f.reset(gyro)
            self._tau_f.reset(tau_realised)
            self._w_prev = [float(g) for g in gyro]
        dt = self.dt if dt is None else dt
        wf = self._gyro_f.update(gyro, dt)
        tau0 = self._tau_f.update(tau_realised, dt)
        inv_dt = 1.0 / dt
        alpha_f = tuple((wf[i] - self._w_prev[i]) * inv_dt for i in range(3))
        self._w_prev = wf
        qe = quat_mul(quat_conj(q), q_des)
        s = 2.0 if qe[0] >= 0 else -2.0
        err = (s * qe[1], s * qe[2], s * qe[3])
        Kp, Kd, J = self.Kp, self.Kd, self.J
        alpha_des = tuple(Kp[i] * err[i] + Kd[i] * (omega_ff[i] - float(gyro[i])) for i in range(3))
        if self._tilt_limit is not None:
            alpha_des = self._tilt_priority(err, gyro, omega_ff, alpha_des)
        tau = tuple(tau0[i] + J[i] * (alpha_des[i] - alpha_f[i]) for i in range(3))
        if self._lead is not None:
            tau = self._motor_lead(tau, first, dt)
        return AttitudeOutput(tau=tau, alpha_des=alpha_des, alpha_f=alpha_f, att_error=err)

    def _tilt_priority(self, err, gyro, omega_ff, alpha_des) -> tuple[float, float, float]:
        """Roll and pitch as a rate cascade whose rate demand is the square-root braking curve for large errors.

        alpha_des = Kd (omega_cmd + omega_ff - omega) with omega_cmd = (Kp / Kd) err is the PD exactly; the
        demand is limited to sqrt(2 a |err|) (a = tilt_accel_limit), the rate from which the vehicle can still
        brake to the target at a, so a tilt demand beyond the torque the rotors have does not overshoot into a
        saturated limit cycle.
        """
        a = self._tilt_limit
        out = list(alpha_des)
        for i in range(2):
            e = err[i]
            w_cmd = self.Kp[i] / self.Kd[i] * e
            w_max = math.sqrt(2.0 * a * abs(e))
            if abs(w_cmd) > w_max:
                w_cmd = w_max if e > 0 else -w_max
                out[i] = self.Kd[i] * (w_cmd + omega_ff[i] - float(gyro[i]))
        return (out[0], out[1], out[2])

    def _motor_lead(self, tau: tuple[float, float, float], first: bool, dt: float) -> tuple[float, float, float]:
        """Roll and pitch torque through the motor-inverse lead (yaw is left to the slow yaw loop)."""
        tn, tf = self._lead
        if first:
            self._lead_x = [tau[0], tau[1]]
            self._lead_y = [tau[0], tau[1]]
            return tau
        out = [0.0, 0.0]
        for i in range(2):
            out[i] = _lead_step(tn, tf, dt, tau[i], self._lead_x[i], self._lead_y[i])
            self._lead_x[i] = tau[i]
            self._lead_y[i] = out[i]
        return (out[0], out[1], tau[2])


def _lead_step(tn: float, tf: float, dt: float, x: float, x_prev: float, y_prev: float) -> float:
    """One backward-Euler step of (1 + tn s) / (1 + tf s)."""
    return (tf * y_prev + tn * (x - x_prev) + dt * x) / (tf + dt)
