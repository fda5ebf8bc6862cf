"""Offboard setpoints as PX4 takes them: decode, validate, keep the last valid one, watch for loss.

SET_POSITION_TARGET_LOCAL_NED (84), SET_ATTITUDE_TARGET (82) and, as PX4 up to 1.13, SET_ACTUATOR_CONTROL_TARGET
(139, group 0: normalised roll, pitch, yaw torque and thrust through the mixer). Every valid setpoint is
PX4's "proof of life" (offboard_control_mode) whatever the current mode; it is applied only in OFFBOARD.
A setpoint with NaN/inf in a used field, out-of-range values, an unknown frame or no content is rejected and
counted; the vehicle keeps flying the last valid one (or falls back when none arrives for COM_OF_LOSS_T).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.autopilot.px4_control import (
    ActuatorSetpoint,
    AttitudeSetpoint,
    RatesSetpoint,
    Setpoint,
    TrajectorySetpoint,
    quat_to_dcm,
)
from sim.autopilot.transport import mavlink

SETPOINT_IDS = frozenset(
    {
        mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
        mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
        mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
        mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT,
    }
)
GLOBAL_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL_INT: "amsl",
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "home",
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: "home",  # flat ground here: terrain is home's height
}

# POSITION_TARGET_TYPEMASK bits
_IGNORE_POS = 0b111
_IGNORE_VEL = 0b111 << 3
_IGNORE_ACC = 0b111 << 6
_FORCE_SET = 1 << 9
_IGNORE_YAW = 1 << 10
_IGNORE_YAW_RATE = 1 << 11
# ATTITUDE_TARGET_TYPEMASK bits
_IGNORE_ROLL_RATE, _IGNORE_PITCH_RATE, _IGNORE_YAW_RATE_ATT = 1, 2, 4
_IGNORE_THROTTLE = 64
_IGNORE_ATTITUDE = 128

MAX_POSITION = 10_000.0  # m from the local origin
MAX_VELOCITY = 50.0  # m/s
MAX_ACCELERATION = 50.0  # m/s^2
MAX_RATE = 20.0  # rad/s

# (lat deg, lon deg, alt m, "amsl" | "home") -> NED position
ToLocal = Callable[[float, float, float, str], np.ndarray]
Attitude = Callable[[], np.ndarray]  # the current attitude (w, x, y, z), asked only by a body-frame setpoint


class Rejected(ValueError):
    """A setpoint that must not be flown; the message says why (also sent as STATUSTEXT once in a while)."""


def _vec(values: tuple[float, float, float], ignore: bool, limit: float, what: str) -> tuple[float, ...]:
    if ignore:
        return (math.nan, math.nan, math.nan)
    if not all(math.isfinite(v) for v in values):
        raise Rejected(f"{what} not finite: {values}")
    if max(abs(v) for v in values) > limit:
        raise Rejected(f"{what} out of range (|.| <= {limit}): {values}")
    return tuple(float(v) for v in values)


def decode_local_ned(msg: mavlink.MAVLink_message, attitude: Attitude) -> TrajectorySetpoint:
    """SET_POSITION_TARGET_LOCAL_NED -> TrajectorySetpoint, with PX4's frame and type_mask rules; ``attitude``
    gives the current attitude for a body-frame setpoint."""
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    if frame not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED):
        raise Rejected(f"unsupported coordinate_frame {frame} (LOCAL_NED 1 or BODY_NED 8)")
    if mask & _FORCE_SET and not (mask & _IGNORE_ACC) == _IGNORE_ACC:
        raise Rejected("force setpoints are not supported")
    ignore_pos = (mask & _IGNORE_POS) == _IGNORE_POS
    ignore_vel = (mask & _IGNORE_VEL) == _IGNORE_VEL
    ignore_acc = (mask & _IGNORE_ACC) == _IGNORE_ACC
    pos = _vec((msg.x, msg.y, msg.z), ignore_pos, MAX_POSITION, "position")
    vel = _vec((msg.vx, msg.vy, msg.vz), ignore_vel, MAX_VELOCITY, "velocity")
    acc = _vec((msg.afx, msg.afy, msg.afz), ignore_acc, MAX_ACCELERATION, "acceleration")
    if ignore_pos and ignore_vel and ignore_acc:
        raise Rejected("setpoint has neither position, velocity nor acceleration")
    if frame == mavlink.MAV_FRAME_BODY_NED:
        # PX4 <= 1.13: velocity and acceleration rotated by the current heading-and-tilt, position ignored.
        R = quat_to_dcm(attitude())
        pos = (math.nan, math.nan, math.nan)
        if not ignore_vel:
            vel = tuple(R @ np.array(vel))
        if not ignore_acc:
            acc = tuple(R @ np.array(acc))
        if ignore_vel and ignore_acc:
            raise Rejected("BODY_NED setpoint without velocity or acceleration")
    yaw = math.nan if mask & _IGNORE_YAW else float(msg.yaw)
    yaw_rate = math.nan if mask & _IGNORE_YAW_RATE else float(msg.yaw_rate)
    if not (mask & _IGNORE_YAW) and not math.isfinite(yaw):
        raise Rejected("yaw not finite")
    if not (mask & _IGNORE_YAW_RATE) and not (math.isfinite(yaw_rate) and abs(yaw_rate) <= MAX_RATE):
        raise Rejected("yaw_rate not finite or out of range")
    return TrajectorySetpoint(position=pos, velocity=vel, acceleration=acc, yaw=yaw, yaw_rate=yaw_rate)


def decode_global_int(msg: mavlink.MAVLink_message, to_local: ToLocal) -> TrajectorySetpoint:
    """SET_POSITION_TARGET_GLOBAL_INT (MAVSDK's set_position_global) -> a NED TrajectorySetpoint."""
    frame = int(msg.coordinate_frame)
    if frame not in GLOBAL_FRAMES:
        raise Rejected(f"unsupported coordinate_frame {frame} (GLOBAL_INT 5, RELATIVE_ALT_INT 6, TERRAIN 11)")
    mask = int(msg.type_mask)
    pos: tuple[float, ...] = (math.nan,) * 3
    if (mask & _IGNORE_POS) != _IGNORE_POS:
        lat, lon, alt = msg.lat_int * 1e-7, msg.lon_int * 1e-7, float(msg.alt)
        if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
            raise Rejected(f"global position out of range: {lat}, {lon}, {alt}")
        pos = tuple(float(c) for c in to_local(lat, lon, alt, GLOBAL_FRAMES[frame]))
        if max(abs(c) for c in pos) > MAX_POSITION:
            raise Rejected("global position too far from the local origin")
    ignore_vel = (mask & _IGNORE_VEL) == _IGNORE_VEL
    ignore_acc = (mask & _IGNORE_ACC) == _IGNORE_ACC
    vel = _vec((msg.vx, msg.vy, msg.vz), ignore_vel, MAX_VELOCITY, "velocity")
    acc = _vec((msg.afx, msg.afy, msg.afz), ignore_acc, MAX_ACCELERATION, "acceleration")
    if all(math.isnan(c) for c in pos) and ignore_vel and ignore_acc:
        raise Rejected("setpoint has neither position, velocity nor acceleration")
    yaw = math.nan if mask & _IGNORE_YAW else float(msg.yaw)
    if not (mask & _IGNORE_YAW) and not math.isfinite(yaw):
        raise Rejected("yaw not finite")
    yaw_rate = math.nan if mask & _IGNORE_YAW_RATE else float(msg.yaw_rate)
    if not (mask & _IGNORE_YAW_RATE) and not (math.isfinite(yaw_rate) and abs(yaw_rate) <= MAX_RATE):
        raise Rejected("yaw_rate not finite or out of range")
    return TrajectorySetpoint(position=pos, velocity=vel, acceleration=acc, yaw=yaw, yaw_rate=yaw_rate)


def decode_attitude(msg: mavlink.MAVLink_message) -> AttitudeSetpoint | RatesSetpoint:
    """SET_ATTITUDE_TARGET -> attitude + thrust (bit 7 clear) or body rates + thrust."""
    mask = int(msg.type_mask)
    thrust = float(msg.thrust)
    if mask & _IGNORE_THROTTLE:
        raise Rejected("thrust-ignored attitude setpoints are not supported for a multicopter")
    if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
        raise Rejected(f"thrust must be in [0, 1], got {thrust}")
    rates = (float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate))
    if not mask & _IGNORE_ATTITUDE:
        q = tuple(float(c) for c in msg.q)
        if not all(math.isfinite(c) for c in q):
            raise Rejected("attitude quaternion not finite")
        norm = math.sqrt(sum(c * c for c in q))
        if not 0.9 <= norm <= 1.1:
            raise Rejected(f"attitude quaternion not unit (norm {norm:.3f})")
        q = tuple(c / norm for c in q)
        yaw_rate = math.nan
        if not mask & _IGNORE_YAW_RATE_ATT:
            if not (math.isfinite(rates[2]) and abs(rates[2]) <= MAX_RATE):
                raise Rejected("yaw rate feed-forward not finite or out of range")
            yaw_rate = rates[2]
        return AttitudeSetpoint(q=q, thrust=thrust, yaw_rate=yaw_rate)
    used = [
        r
        for r, bit in zip(rates, (_IGNORE_ROLL_RATE, _IGNORE_PITCH_RATE, _IGNORE_YAW_RATE_ATT), strict=True)
        if not mask & bit
    ]
    if not all(math.isfinite(r) and abs(r) <= MAX_RATE for r in used):
        raise Rejected(f"body rates not finite or out of range: {rates}")
    rates = tuple(
        0.0 if mask & bit else r
        for r, bit in zip(rates, (_IGNORE_ROLL_RATE, _IGNORE_PITCH_RATE, _IGNORE_YAW_RATE_ATT), strict=True)
    )
    return RatesSetpoint(rates=rates, thrust=thrust)


def decode_actuator(msg: mavlink.MAVLink_message) -> ActuatorSetpoint | None:
    """SET_ACTUATOR_CONTROL_TARGET group 0 -> torque + thrust; other groups carry nothing for a quad (None)."""
    if int(msg.group_mlx) != 0:
        return None
    c = msg.controls
    r, p, y, thrust = float(c[0]), float(c[1]), float(c[2]), float(c[3])
    sp = actuator_in_range(r, p, y, thrust)
    if sp is not None:
        return sp
    if not all(math.isfinite(x) for x in (r, p, y, thrust)):
        raise Rejected("actuator controls not finite")
    raise Rejected(f"actuator controls out of range (torque in [-1, 1], thrust in [0, 1]): {[r, p, y, thrust]}")


def actuator_in_range(r: float, p: float, y: float, thrust: float) -> ActuatorSetpoint | None:
    """The setpoint of group 0's controls when all are in range (torque in [-1, 1], thrust in [0, 1]); None
    otherwise (decode_actuator says why)."""
    # Every lockstep step: plain comparisons, no generators (a NaN fails every one of them).
    if -1.0 <= r <= 1.0 and -1.0 <= p <= 1.0 and -1.0 <= y <= 1.0 and 0.0 <= thrust <= 1.0:
        return ActuatorSetpoint(torque=(r, p, y), thrust=thrust)
    return None


@dataclass
class OffboardState:
    """Last valid setpoint, when it arrived (sim time), and how many were rejected."""

    setpoint: Setpoint | None = None
    last_valid_t: float = -math.inf
    received: int = 0
    rejected: int = 0
    last_reason: str = ""
    reasons: dict[str, int] = field(default_factory=dict)

    def accept(self, sp: Setpoint, t: float) -> None:
        self.setpoint = sp
        self.last_valid_t = t
        self.received += 1

    def reject(self, reason: str) -> None:
        self.rejected += 1
        self.last_reason = reason
        key = reason.split(":")[0][:40]
        self.reasons[key] = self.reasons.get(key, 0) + 1

    def fresh(self, t: float, timeout: float) -> bool:
        return self.setpoint is not None and t - self.last_valid_t <= timeout

    def handle(
        self, msg: mavlink.MAVLink_message, t: float, attitude: Attitude, to_local: ToLocal | None = None
    ) -> bool:
        """Decode one setpoint message; True if it was valid (and became the current setpoint)."""
        mid = msg.get_msgId()
        try:
            if mid == mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
                sp: Setpoint | None = decode_local_ned(msg, attitude)
            elif mid == mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT:
                if to_local is None:
                    raise Rejected("global setpoints need a geodetic origin")
                sp = decode_global_int(msg, to_local)
            elif mid == mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
                sp = decode_attitude(msg)
            else:
                sp = decode_actuator(msg)
                if sp is None:
                    return False
        except Rejected as exc:
            self.reject(str(exc))
            return False
        self.accept(sp, t)
        return True
