"""PX4's multicopter control cascade, as a pure class: the autopilot's own flight control and the baseline.

P position -> PID velocity -> acceleration/thrust vector -> attitude P -> rate PID -> normalised torque and
thrust -> the same quad-X mixer the companion uses. Structure, limits and default gains follow PX4 v1.13/1.14:

- ``src/modules/mc_pos_control/PositionControl/PositionControl.cpp`` (``_positionControl``,
  ``_velocityControl`` with the horizontal tracking anti-windup, ``_accelerationControl``),
  ``ControlMath.cpp`` (``limitTilt``, ``bodyzToAttitude``, ``constrainXY``);
- ``src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp`` (reduced attitude with yaw weight);
- ``src/lib/rate_control/rate_control.cpp`` (PID on body rates, I-term factor shrinking with large errors);
- parameter defaults from ``mc_pos_control_params.c``, ``mc_att_control_params.c``,
  ``mc_rate_control_params.c``.

Not emulated: the EKF2 estimator (the state is taken as measured), PX4's jerk-limited trajectory generator
(auto modes feed position setpoints with velocity limits instead), the hover-thrust estimator (its value is
set from the nominal vehicle), notch and low-pass filters other than the D-term and velocity-derivative
low-passes. Setpoint fields that are NaN are "not controlled", as in PX4's ``trajectory_setpoint``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from spgc_drone.geometry import ARRAY, SCALAR, quat_conj, quat_to_rot, rot_to_quat, rot_to_quat_batch
from spgc_drone.geometry import quat_mul as _quat_mul
from spgc_drone.geometry import yaw_of as _yaw_of

G = 9.80665  # PX4's CONSTANTS_ONE_G
NAN3 = (math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class PX4Gains:
    """PX4 default gains and limits (parameter names as PX4 spells them, SI units, angles in radians)."""

    MPC_XY_P: float = 0.95
    MPC_Z_P: float = 1.0
    MPC_XY_VEL_P_ACC: float = 1.8
    MPC_XY_VEL_I_ACC: float = 0.4
    MPC_XY_VEL_D_ACC: float = 0.2
    MPC_Z_VEL_P_ACC: float = 4.0
    MPC_Z_VEL_I_ACC: float = 2.0
    MPC_Z_VEL_D_ACC: float = 0.0
    MPC_XY_VEL_MAX: float = 12.0
    MPC_Z_VEL_MAX_UP: float = 3.0
    MPC_Z_VEL_MAX_DN: float = 1.5
    MPC_TILTMAX_AIR: float = math.radians(45.0)
    MPC_THR_MIN: float = 0.05
    MPC_THR_MAX: float = 1.0
    MPC_THR_XY_MARG: float = 0.3
    MPC_VELD_LP: float = 5.0
    MC_ROLL_P: float = 6.5
    MC_PITCH_P: float = 6.5
    MC_YAW_P: float = 2.8
    MC_YAW_WEIGHT: float = 0.4
    MC_ROLLRATE_MAX: float = math.radians(220.0)
    MC_PITCHRATE_MAX: float = math.radians(220.0)
    MC_YAWRATE_MAX: float = math.radians(200.0)
    MC_ROLLRATE_P: float = 0.15
    MC_ROLLRATE_I: float = 0.2
    MC_ROLLRATE_D: float = 0.003
    MC_ROLLRATE_FF: float = 0.0
    MC_ROLLRATE_K: float = 1.0
    MC_RR_INT_LIM: float = 0.30
    MC_PITCHRATE_P: float = 0.15
    MC_PITCHRATE_I: float = 0.2
    MC_PITCHRATE_D: float = 0.003
    MC_PITCHRATE_FF: float = 0.0
    MC_PITCHRATE_K: float = 1.0
    MC_PR_INT_LIM: float = 0.30
    MC_YAWRATE_P: float = 0.2
    MC_YAWRATE_I: float = 0.1
    MC_YAWRATE_D: float = 0.0
    MC_YAWRATE_FF: float = 0.0
    MC_YAWRATE_K: float = 1.0
    MC_YR_INT_LIM: float = 0.30
    IMU_DGYRO_CUTOFF: float = 30.0


@dataclass(frozen=True)
class TrajectorySetpoint:
    """PX4 ``trajectory_setpoint`` (NED, m, m/s, m/s^2, rad): NaN components are not controlled."""

    position: tuple[float, float, float] = NAN3
    velocity: tuple[float, float, float] = NAN3
    acceleration: tuple[float, float, float] = NAN3
    yaw: float = math.nan
    yaw_rate: float = math.nan


@dataclass(frozen=True)
class AttitudeSetpoint:
    """Attitude quaternion (w, x, y, z; body to NED) and normalised collective thrust in [0, 1]."""

    q: tuple[float, float, float, float]
    thrust: float
    yaw_rate: float = math.nan


@dataclass(frozen=True)
class RatesSetpoint:
    """Body rates (FRD, rad/s) and normalised collective thrust in [0, 1]."""

    rates: tuple[float, float, float]
    thrust: float


class ActuatorSetpoint(NamedTuple):
    """Normalised roll, pitch, yaw torque in [-1, 1] and collective thrust in [0, 1], straight to the mixer.

    A NamedTuple (immutable as the other setpoints' frozen dataclasses): one is made every lockstep step, and a
    frozen dataclass's __init__ costs three times as much."""

    torque: tuple[float, float, float]
    thrust: float


Setpoint = TrajectorySetpoint | AttitudeSetpoint | RatesSetpoint | ActuatorSetpoint


class VehicleState(Protocol):
    """What the cascade reads: position, velocity (NED), attitude (w, x, y, z) and body rates (FRD)."""

    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray


class NormalizedMixer(Protocol):
    def from_normalized(self, torque_norm: np.ndarray, thrust_norm: float) -> np.ndarray: ...


# -- geometry, written once for one vehicle or many ------------------------------------------------------------
# Vectors are component-first: (3,) for one vehicle, (3, N) for N vehicles (quaternions (4,) or (4, N)), so
# ``x, y, z = v`` and ``np.array([x, y, z])`` read the same in both cases, and branches are np.where.


def _cross(a: np.ndarray, b) -> np.ndarray:
    """3-vector cross product (np.cross costs ~30 us on 3-vectors; this runs every step)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm(v: np.ndarray):
    return np.sqrt(_dot(v, v))


def _norm4(q: np.ndarray):
    return np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


def _const(c, like: np.ndarray) -> np.ndarray:
    """A constant vector shaped to broadcast against ``like`` ((3,) or (3, N))."""
    c = np.asarray(c, dtype=float)
    return c if like.ndim == 1 else c[:, None]


def _safe(x):
    """x where it is non-zero, else 1 (a divisor whose quotient np.where discards)."""
    return np.where(x != 0.0, x, 1.0)


def _scalar(x):
    """A 0-d result as a float (one vehicle keeps its plain-float interface); arrays unchanged."""
    return float(x) if np.ndim(x) == 0 else x


def quat_to_dcm(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (body to world) of a unit quaternion (w, x, y, z); (3, 3) or (3, 3, N)."""
    return np.array(quat_to_rot(q))


def _body_z(q: np.ndarray) -> np.ndarray:
    """Third column of quat_to_dcm(q): the body z axis in the world."""
    w, x, y, z = q
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def _world_z_in_body(q: np.ndarray) -> np.ndarray:
    """Third row of quat_to_dcm(q): the world z axis in the body frame."""
    w, x, y, z = q
    return np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])


def dcm_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, Shepperd's method with its own sign (as PX4's
    matrix::Quaternion(Dcm)), normalised; (3, 3, N) matrices give (4, N)."""
    q = np.array(rot_to_quat(R, canonical=False)) if R.ndim == 2 else rot_to_quat_batch(R, canonical=False)
    return q / _norm4(q)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b."""
    return np.array(_quat_mul(a, b))


def quat_inv(q: np.ndarray) -> np.ndarray:
    return np.array(quat_conj(q))


def quat_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest rotation taking unit vector u onto unit vector v (matrix::Quaternion(src, dst))."""
    cr = _cross(u, v)
    dt = _dot(u, v)
    # Opposite vectors: rotate pi about any axis orthogonal to u, as PX4 does.
    opposite = (_norm(cr) < 1e-6) & (dt < 0)
    axis = np.where(np.abs(u[0]) < 0.9, _cross(u, (1.0, 0.0, 0.0)), _cross(u, (0.0, 1.0, 0.0)))
    axis = axis / _safe(_norm(axis))
    q = np.array([dt + np.sqrt(_dot(u, u) * _dot(v, v)), cr[0], cr[1], cr[2]])
    q = q / _safe(_norm4(q))
    return np.where(opposite, np.array([np.zeros_like(dt), axis[0], axis[1], axis[2]]), q)


def yaw_of(q: np.ndarray):
    return _yaw_of(q, SCALAR if np.ndim(q) == 1 else ARRAY)


def limit_tilt(body_z: np.ndarray, world_z: np.ndarray, tilt_max: float) -> np.ndarray:
    """ControlMath::limitTilt: rotate body_z towards world_z until the angle between them is <= tilt_max."""
    world_z = np.asarray(world_z, dtype=float)
    dot = np.clip(_dot(body_z, world_z), -1.0, 1.0)
    angle = np.arccos(dot)
    rejection = np.array([body_z[i] - dot * world_z[i] for i in range(3)])
    norm = _norm(rejection)
    tiny = norm < 1e-9
    rejection = np.where(tiny, _const((1.0, 0.0, 0.0), body_z), rejection / np.where(tiny, 1.0, norm))
    limited = np.array([math.cos(tilt_max) * world_z[i] + math.sin(tilt_max) * rejection[i] for i in range(3)])
    return np.where(angle <= tilt_max, body_z, limited)


def bodyz_to_attitude(body_z: np.ndarray, yaw_sp) -> np.ndarray:
    """ControlMath::bodyzToAttitude: attitude whose body z axis is body_z and whose heading is yaw_sp."""
    body_z = np.asarray(body_z, dtype=float)
    e_z = _const((0.0, 0.0, 1.0), body_z)
    body_z = np.where(_dot(body_z, body_z) < 1e-12, e_z, body_z)
    body_z = body_z / _norm(body_z)
    y_c = np.array([-np.sin(yaw_sp), np.cos(yaw_sp), np.zeros_like(yaw_sp)])
    body_x = _cross(y_c, body_z)
    body_x = np.where(body_z[2] < 0.0, -body_x, body_x)  # keep the nose forward while inverted
    body_x = np.where(np.abs(body_z[2]) < 1e-6, e_z, body_x)
    body_x = body_x / _norm(body_x)
    body_y = _cross(body_z, body_x)
    return dcm_to_quat(np.stack((body_x, body_y, body_z), axis=1))


def constrain_xy(v0: np.ndarray, v1: np.ndarray, vmax: float) -> np.ndarray:
    """ControlMath::constrainXY: v0 + v1 limited to vmax, keeping v0 (the position-error part) first."""
    v0 = np.asarray(v0, dtype=float)
    v1 = np.asarray(v1, dtype=float)
    total = v0 + v1
    n0 = np.sqrt(v0[0] * v0[0] + v0[1] * v0[1])
    n1 = np.sqrt(v1[0] * v1[0] + v1[1] * v1[1])
    # Largest s with |v0 + s v1| = vmax.
    u1 = v1 / _safe(n1)
    m = u1[0] * v0[0] + u1[1] * v0[1]
    c = (v0[0] * v0[0] + v0[1] * v0[1]) - vmax * vmax
    s = -m + np.sqrt(np.maximum(m * m - c, 0.0))
    out = np.where(n1 < 1e-3, v0, v0 + s * u1)
    out = np.where(n0 >= vmax, v0 / _safe(n0) * vmax, out)
    return np.where(np.sqrt(total[0] * total[0] + total[1] * total[1]) <= vmax, total, out)


def _nan_to_zero(x: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(x), x, 0.0)


def _clamp(x, lo, hi):
    """min(max(x, lo), hi) elementwise (NaN passes through, as in PX4's math::constrain)."""
    return np.minimum(np.maximum(x, lo), hi)


class PX4Cascade:
    """PX4's position, velocity, attitude and rate controllers feeding the quad-X mixer.

    ``update(state, setpoint, dt) -> rotor_cmd`` takes any of the four setpoint levels; lower levels skip
    the outer loops, as offboard attitude, rate or actuator setpoints do in PX4.

    With ``n`` set, the same cascade flies n vehicles at once: every state vector is (3, n), quaternions
    (4, n), per-vehicle scalars (n,), and setpoint fields are such arrays; the vehicles share gains, the
    hover thrust, ``landed`` and ``dt``. Without it (the autopilot), vectors are (3,) and scalars floats.
    """

    def __init__(self, gains: PX4Gains, mixer: NormalizedMixer | None, hover_thrust: float,
                 n: int | None = None) -> None:
        if not 0.0 < hover_thrust < 1.0:
            raise ValueError(f"hover_thrust must be in (0, 1), got {hover_thrust} (is the vehicle too heavy?)")
        self.mixer = mixer
        self.hover_thrust = hover_thrust
        self.landed = True
        self.n = n
        self._shape = (3,) if n is None else (3, n)
        self.set_gains(gains)
        self.vel_limit_xy = gains.MPC_XY_VEL_MAX
        self.vel_limit_up = gains.MPC_Z_VEL_MAX_UP
        self.vel_limit_down = gains.MPC_Z_VEL_MAX_DN
        self.reset()

    def _gain(self, values) -> np.ndarray:
        a = np.array(values, dtype=float)
        return a if self.n is None else a[:, None]

    def set_gains(self, gains: PX4Gains) -> None:
        """Take new gains at once (a PARAM_SET of an MPC_* / MC_* gain); integrators and filters are kept."""
        self.gains = gains
        g = gains
        self._pos_p = self._gain([g.MPC_XY_P, g.MPC_XY_P, g.MPC_Z_P])
        self._vel_p = self._gain([g.MPC_XY_VEL_P_ACC, g.MPC_XY_VEL_P_ACC, g.MPC_Z_VEL_P_ACC])
        self._vel_i = self._gain([g.MPC_XY_VEL_I_ACC, g.MPC_XY_VEL_I_ACC, g.MPC_Z_VEL_I_ACC])
        self._vel_d = self._gain([g.MPC_XY_VEL_D_ACC, g.MPC_XY_VEL_D_ACC, g.MPC_Z_VEL_D_ACC])
        self._arw_gain = 2.0 / g.MPC_XY_VEL_P_ACC
        yaw_w = min(max(g.MC_YAW_WEIGHT, 0.0), 1.0)
        self._yaw_w = yaw_w
        # AttitudeControl::setProportionalGain compensates the yaw weight's rescaling of the output.
        self._att_p = self._gain([g.MC_ROLL_P, g.MC_PITCH_P, g.MC_YAW_P / yaw_w if yaw_w > 1e-4 else g.MC_YAW_P])
        self._rate_max = self._gain([g.MC_ROLLRATE_MAX, g.MC_PITCHRATE_MAX, g.MC_YAWRATE_MAX])
        self._rate_p = self._gain(
            [g.MC_ROLLRATE_P * g.MC_ROLLRATE_K, g.MC_PITCHRATE_P * g.MC_PITCHRATE_K, g.MC_YAWRATE_P * g.MC_YAWRATE_K]
        )
        self._rate_i = self._gain(
            [g.MC_ROLLRATE_I * g.MC_ROLLRATE_K, g.MC_PITCHRATE_I * g.MC_PITCHRATE_K, g.MC_YAWRATE_I * g.MC_YAWRATE_K]
        )
        self._rate_d = self._gain(
            [g.MC_ROLLRATE_D * g.MC_ROLLRATE_K, g.MC_PITCHRATE_D * g.MC_PITCHRATE_K, g.MC_YAWRATE_D * g.MC_YAWRATE_K]
        )
        self._rate_ff = self._gain([g.MC_ROLLRATE_FF, g.MC_PITCHRATE_FF, g.MC_YAWRATE_FF])
        self._rate_int_lim = self._gain([g.MC_RR_INT_LIM, g.MC_PR_INT_LIM, g.MC_YR_INT_LIM])

    def reset(self) -> None:
        """Clear integrators and filters (PX4 does this on arming and when the controller is re-enabled)."""
        self._vel_int = np.zeros(self._shape)
        self._rate_int = np.zeros(self._shape)
        self._vel_prev: np.ndarray | None = None
        self._vel_dot = np.zeros(self._shape)
        self._w_prev: np.ndarray | None = None
        self._w_dot = np.zeros(self._shape)
        self.last_attitude_sp: AttitudeSetpoint | None = None
        self.last_torque = np.zeros(self._shape)
        self.last_thrust = 0.0 if self.n is None else np.zeros(self.n)

    def set_velocity_limits(self, xy: float, up: float, down: float) -> None:
        """What a flight task does each cycle (e.g. MPC_XY_CRUISE in auto modes); limits are magnitudes."""
        self.vel_limit_xy, self.vel_limit_up, self.vel_limit_down = xy, up, down

    # -- position and velocity (PositionControl.cpp) ---------------------------------------------------------

    def _lowpass_derivative(
        self, x: np.ndarray, prev: np.ndarray | None, filt: np.ndarray, cutoff_hz: float, dt: float
    ) -> np.ndarray:
        if prev is None or dt <= 0.0:
            return filt
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))
        return filt + alpha * ((x - prev) / dt - filt)

    def position_velocity(self, state: VehicleState, sp: TrajectorySetpoint, dt: float) -> AttitudeSetpoint:
        """Position P, velocity PID and acceleration-to-thrust: the PX4 PositionControl::update chain."""
        vel = np.asarray(state.v, dtype=float)
        self._vel_dot = self._lowpass_derivative(vel, self._vel_prev, self._vel_dot, self.gains.MPC_VELD_LP, dt)
        self._vel_prev = vel.copy()
        vel_sp = self._velocity_setpoint(np.asarray(state.p, dtype=float), sp)
        vel_error, acc_sp, thr_sp = self._velocity_control(vel_sp, vel, np.asarray(sp.acceleration, dtype=float))
        vel_error = self._anti_windup(vel_error, acc_sp, thr_sp)
        if not self.landed:
            self._vel_int = self._vel_int + vel_error * self._vel_i * dt
        yaw = np.asarray(sp.yaw, dtype=float)
        yaw_sp = np.where(np.isfinite(yaw), yaw, yaw_of(np.asarray(state.q, dtype=float)))
        q_sp = bodyz_to_attitude(-thr_sp, yaw_sp)
        q_out = tuple(q_sp) if q_sp.ndim == 1 else q_sp
        return AttitudeSetpoint(q=q_out, thrust=_scalar(_norm(thr_sp)), yaw_rate=sp.yaw_rate)

    def _velocity_setpoint(self, pos: np.ndarray, sp: TrajectorySetpoint) -> np.ndarray:
        """_positionControl: NaN position components add nothing; feed-forward velocity is kept; limits."""
        pos_sp = np.asarray(sp.position, dtype=float)
        vel_sp = np.asarray(sp.velocity, dtype=float).copy()
        vel_sp_position = (pos_sp - pos) * self._pos_p
        vel_sp = np.where(
            np.isfinite(vel_sp_position), np.where(np.isfinite(vel_sp), vel_sp, 0.0) + vel_sp_position, vel_sp
        )
        vel_sp_position = _nan_to_zero(vel_sp_position)
        xy_set = np.isfinite(vel_sp[0]) & np.isfinite(vel_sp[1])
        vel_sp[:2] = np.where(
            xy_set, constrain_xy(vel_sp_position[:2], (vel_sp - vel_sp_position)[:2], self.vel_limit_xy), vel_sp[:2]
        )
        vel_sp[2] = _clamp(vel_sp[2], -self.vel_limit_up, self.vel_limit_down)
        return vel_sp

    def _velocity_control(self, vel_sp: np.ndarray, vel: np.ndarray, acc_ff: np.ndarray):
        """_velocityControl: velocity PID plus the acceleration feed-forward -> the thrust vector."""
        self._vel_int[2] = _clamp(self._vel_int[2], -G, G)
        vel_error = vel_sp - vel
        acc_sp_velocity = vel_error * self._vel_p + self._vel_int - self._vel_dot * self._vel_d
        acc_sp = np.where(
            np.isfinite(acc_sp_velocity), np.where(np.isfinite(acc_ff), acc_ff, 0.0) + acc_sp_velocity, acc_ff
        )
        acc_sp = _nan_to_zero(acc_sp)
        return vel_error, acc_sp, self._acceleration_control(acc_sp)

    def _anti_windup(self, vel_error: np.ndarray, acc_sp: np.ndarray, thr_sp: np.ndarray) -> np.ndarray:
        """Vertical anti-windup, thrust prioritisation (edits thr_sp) and the horizontal tracking anti-windup."""
        g = self.gains
        stop = ((thr_sp[2] >= -g.MPC_THR_MIN) & (vel_error[2] >= 0.0)) | (
            (thr_sp[2] <= -g.MPC_THR_MAX) & (vel_error[2] <= 0.0)
        )
        vel_error[2] = np.where(stop, 0.0, vel_error[2])
        # Prioritise vertical thrust while keeping a horizontal margin.
        thr_xy_norm = np.hypot(thr_sp[0], thr_sp[1])
        thr_max_sq = g.MPC_THR_MAX**2
        allocated_xy = np.minimum(thr_xy_norm, g.MPC_THR_XY_MARG)
        thr_sp[2] = np.maximum(thr_sp[2], -np.sqrt(thr_max_sq - allocated_xy**2))
        thr_max_xy_sq = thr_max_sq - thr_sp[2] ** 2
        thr_max_xy = np.where(thr_max_xy_sq > 0, np.sqrt(np.maximum(thr_max_xy_sq, 0.0)), 0.0)
        thr_sp[:2] = np.where(thr_xy_norm > thr_max_xy, thr_sp[:2] / _safe(thr_xy_norm) * thr_max_xy, thr_sp[:2])
        # Tracking anti-windup in the horizontal plane (Rundqwist 1990), as PX4.
        acc_xy_produced = thr_sp[:2] * (G / self.hover_thrust)
        acc_xy = acc_sp[:2]
        produced_sq = acc_xy_produced[0] * acc_xy_produced[0] + acc_xy_produced[1] * acc_xy_produced[1]
        acc_limited = np.where(acc_xy[0] * acc_xy[0] + acc_xy[1] * acc_xy[1] > produced_sq, acc_xy_produced, acc_xy)
        vel_error[:2] = vel_error[:2] - self._arw_gain * (acc_xy - acc_limited)
        return _nan_to_zero(vel_error)

    def _acceleration_control(self, acc_sp: np.ndarray) -> np.ndarray:
        g = self.gains
        z_specific_force = -G + acc_sp[2]
        body_z = np.array([-acc_sp[0], -acc_sp[1], -z_specific_force])
        body_z = body_z / _norm(body_z)
        body_z = limit_tilt(body_z, (0.0, 0.0, 1.0), g.MPC_TILTMAX_AIR)
        thrust_ned_z = acc_sp[2] * (self.hover_thrust / G) - self.hover_thrust
        collective = np.minimum(thrust_ned_z / body_z[2], -g.MPC_THR_MIN)
        return body_z * collective

    # -- attitude (AttitudeControl.cpp) ----------------------------------------------------------------------

    def attitude(self, q: np.ndarray, sp: AttitudeSetpoint) -> np.ndarray:
        """Quaternion attitude P with reduced (tilt-first) attitude and yaw weight -> body rate setpoint."""
        qd = np.asarray(sp.q, dtype=float)
        qd = qd / _norm4(qd)
        qd_red = quat_between(_body_z(q), _body_z(qd))
        degenerate = (np.abs(qd_red[1]) > 1 - 1e-5) | (np.abs(qd_red[2]) > 1 - 1e-5)
        qd_red = np.where(degenerate, qd, quat_mul(qd_red, q))
        q_mix = quat_mul(quat_inv(qd_red), qd)
        q_mix = np.where(q_mix[0] < 0, -q_mix, q_mix)
        w_mix = _clamp(q_mix[0], -1.0, 1.0)
        z_mix = _clamp(q_mix[3], -1.0, 1.0)
        zero = 0.0 * w_mix  # w_mix >= 0: +0.0
        yaw_w = self._yaw_w
        qd = quat_mul(qd_red, np.array([np.cos(yaw_w * np.arccos(w_mix)), zero, zero,
                                        np.sin(yaw_w * np.arcsin(z_mix))]))
        qe = quat_mul(quat_inv(q), qd)
        qe = np.where(qe[0] < 0, -qe, qe)
        rate_sp = 2.0 * qe[1:] * self._att_p
        yaw_rate = np.asarray(sp.yaw_rate, dtype=float)
        if np.any(np.isfinite(yaw_rate)):
            rate_sp = np.where(np.isfinite(yaw_rate), rate_sp + _world_z_in_body(q) * yaw_rate, rate_sp)
        return np.clip(rate_sp, -self._rate_max, self._rate_max)

    # -- rates (rate_control.cpp) ----------------------------------------------------------------------------

    def rates(self, w: np.ndarray, rate_sp: np.ndarray, dt: float) -> np.ndarray:
        """Rate PID with D on the filtered gyro derivative -> normalised torque (before mixer saturation)."""
        self._w_dot = self._lowpass_derivative(w, self._w_prev, self._w_dot, self.gains.IMU_DGYRO_CUTOFF, dt)
        self._w_prev = w.copy()
        rate_error = rate_sp - w
        torque = self._rate_p * rate_error + self._rate_int - self._rate_d * self._w_dot + self._rate_ff * rate_sp
        if not self.landed:
            i_factor = rate_error / math.radians(400.0)
            i_factor = np.maximum(0.0, 1.0 - i_factor * i_factor)
            rate_i = self._rate_int + i_factor * self._rate_i * rate_error * dt
            self._rate_int = np.where(
                np.isfinite(rate_i), np.clip(rate_i, -self._rate_int_lim, self._rate_int_lim), self._rate_int
            )
        return torque

    def control(self, state: VehicleState, setpoint: Setpoint, dt: float):
        """One control cycle: the setpoint at its level down to the normalised torque and collective thrust."""
        w = np.asarray(state.w, dtype=float)
        if isinstance(setpoint, ActuatorSetpoint):
            torque = np.clip(np.asarray(setpoint.torque, dtype=float), -1.0, 1.0)
            thrust = _scalar(_clamp(setpoint.thrust, 0.0, 1.0))
        else:
            if isinstance(setpoint, TrajectorySetpoint):
                att_sp = self.position_velocity(state, setpoint, dt)
                setpoint = att_sp
            if isinstance(setpoint, AttitudeSetpoint):
                self.last_attitude_sp = setpoint
                rate_sp = self.attitude(np.asarray(state.q, dtype=float), setpoint)
            else:
                rate_sp = np.asarray(setpoint.rates, dtype=float)
            thrust = _scalar(_clamp(setpoint.thrust, 0.0, 1.0))
            torque = np.clip(self.rates(w, rate_sp, dt), -1.0, 1.0)
        self.last_torque = torque
        self.last_thrust = thrust
        return torque, thrust

    def update(self, state: VehicleState, setpoint: Setpoint, dt: float) -> np.ndarray:
        """One control cycle: the setpoint at its level down to the rotor thrust command (N, PX4 order)."""
        torque, thrust = self.control(state, setpoint, dt)
        return self.mixer.from_normalized(torque, thrust)
