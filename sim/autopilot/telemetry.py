"""Telemetry streams: what PX4's onboard MAVLink instance sends, at its default rates, in sim time.

Rates change with SET_MESSAGE_INTERVAL (interval us; 0 = default, -1 = off). The fast trio HIGHRES_IMU, ODOMETRY
and ACTUATOR_OUTPUT_STATUS (rotor speeds, rad/s) is sent every physics step in lockstep and at SIM_FAST_RATE_HZ
in real time. Ground truth ODOMETRY goes out from compid 25 at SIM_GT_RATE_HZ (0 = off).

Frames (as PX4): ODOMETRY frame_id LOCAL_NED, child_frame_id BODY_FRD, so its *velocity is in body FRD*
(rotate by q for NED); angular rates body FRD; HIGHRES_IMU specific force and gyro in body FRD.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sim.autopilot import px4_streams
from sim.autopilot.heartbeat_modes import (
    MAV_AUTOPILOT_PX4,
    MAV_TYPE_QUADROTOR,
    base_mode,
    system_status,
)
from sim.autopilot.transport import FastSpec, mavlink

if TYPE_CHECKING:
    from sim.autopilot.core import Autopilot

M = mavlink
COMPID_SIM_TRUTH = 25
FLIGHT_SW_VERSION = (1 << 24) | (13 << 16) | (3 << 8) | 255  # reports as PX4 1.13.3, official
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | 1024  # SET_ACTUATOR_TARGET (RESERVED3 in pymavlink's common): PX4 <= 1.13 had it
    | M.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_PREARM_CHECK
)
FAST_IDS = (M.MAVLINK_MSG_ID_HIGHRES_IMU, M.MAVLINK_MSG_ID_ODOMETRY, M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS)
MAG_NED_T = (0.21, 0.0, 0.43)  # gauss, roughly Zurich's field
_NAN_COV = [math.nan] + [0.0] * 20

# PX4 onboard-mode default rates (Hz); fast ones are handled separately.
DEFAULT_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 100.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    **px4_streams.DEFAULT_RATES_HZ,
}


def _ms(t: float) -> int:
    return int(round(t * 1000.0)) & 0xFFFFFFFF


def _us(t: float) -> int:
    return int(round(t * 1e6))


def heartbeat(ap: Autopilot) -> M.MAVLink_message:
    return M.MAVLink_heartbeat_message(
        MAV_TYPE_QUADROTOR,
        MAV_AUTOPILOT_PX4,
        base_mode(ap.mode, ap.armed),
        ap.mode.custom_mode,
        int(system_status(ap.armed, ap.failsafe, ap.terminated)),
        3,
    )


def sys_status(ap: Autopilot) -> M.MAVLink_message:
    health = SENSORS if not ap.terminated else SENSORS & ~M.MAV_SYS_STATUS_PREARM_CHECK
    if ap.failures.gps_off:
        health &= ~M.MAV_SYS_STATUS_SENSOR_GPS
    voltage = int(1000 * battery_voltage(ap))
    return M.MAVLink_sys_status_message(
        SENSORS,
        SENSORS,
        health,
        200,
        voltage,
        500 if ap.armed else 50,
        int(round(100 * ap.battery_remaining)),
        0,
        0,
        0,
        0,
        0,
        0,
    )


def battery_voltage(ap: Autopilot) -> float:
    return 4 * (3.5 + 0.7 * ap.battery_remaining)  # 4S pack, 4.2 V full, 3.5 V empty per cell


def battery_status(ap: Autopilot) -> M.MAVLink_message:
    cell = int(1000 * battery_voltage(ap) / 4)
    voltages = [cell] * 4 + [65535] * 6
    return M.MAVLink_battery_status_message(
        0,
        M.MAV_BATTERY_FUNCTION_ALL,
        M.MAV_BATTERY_TYPE_LIPO,
        2500,
        voltages,
        1500 if ap.armed else 50,
        -1,
        -1,
        int(round(100 * ap.battery_remaining)),
    )


def extended_sys_state(ap: Autopilot) -> M.MAVLink_message:
    return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, int(ap.landed_state))


def home_position(ap: Autopilot) -> M.MAVLink_message:
    lat, lon, alt = ap.config.origin.to_global(ap.home)
    qz = (math.cos(ap.home_yaw / 2), 0.0, 0.0, math.sin(ap.home_yaw / 2))
    return M.MAVLink_home_position_message(
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        int(round(alt * 1000)),
        float(ap.home[0]),
        float(ap.home[1]),
        float(ap.home[2]),
        qz,
        0.0,
        0.0,
        0.0,
        _us(ap.t),
    )


def global_position_int(ap: Autopilot) -> M.MAVLink_message:
    # The streams at 30-100 Hz work on plain floats: numpy scalars cost more than the arithmetic (same bits).
    m = ap.meas
    p, v = m.p.tolist(), m.v.tolist()
    lat, lon, alt = ap.config.origin.to_global(p)
    hdg = int(round(math.degrees(_yaw(m.q.tolist())) * 100)) % 36000
    return M.MAVLink_global_position_int_message(
        _ms(ap.t),
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        int(round(alt * 1000)),
        int(round((float(ap.home[2]) - p[2]) * 1000)),
        _clip16(v[0] * 100),
        _clip16(v[1] * 100),
        _clip16(v[2] * 100),
        hdg,
    )


def _clip16(x: float) -> int:
    return int(max(-32768, min(32767, round(x))))


def _yaw(q: np.ndarray | Sequence[float]) -> float:
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _euler(q: np.ndarray | Sequence[float]) -> tuple[float, float, float]:
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    return roll, pitch, _yaw(q)


def local_position_ned(ap: Autopilot) -> M.MAVLink_message:
    m = ap.meas
    return M.MAVLink_local_position_ned_message(_ms(ap.t), *m.p.tolist(), *m.v.tolist())


def attitude(ap: Autopilot) -> M.MAVLink_message:
    m = ap.meas
    return M.MAVLink_attitude_message(_ms(ap.t), *_euler(m.q.tolist()), *m.gyro.tolist())


def attitude_quaternion(ap: Autopilot) -> M.MAVLink_message:
    m = ap.meas
    return M.MAVLink_attitude_quaternion_message(_ms(ap.t), *m.q.tolist(), *m.gyro.tolist())


def system_time(ap: Autopilot, unix_epoch_us: int) -> M.MAVLink_message:
    return M.MAVLink_system_time_message(unix_epoch_us + _us(ap.t), _ms(ap.t))


def gps_raw_int(ap: Autopilot) -> M.MAVLink_message:
    m = ap.meas
    lat, lon, alt = ap.config.origin.to_global(m.p)
    vel = int(round(100 * math.hypot(m.v[0], m.v[1])))
    cog = int(round(math.degrees(math.atan2(m.v[1], m.v[0])) * 100)) % 36000 if vel > 0 else 65535
    if ap.failures.gps_off:  # injected GPS failure: no fix
        return M.MAVLink_gps_raw_int_message(_us(ap.t), 0, 0, 0, 0, 65535, 65535, 65535, 65535, 0)
    return M.MAVLink_gps_raw_int_message(
        _us(ap.t),
        3,
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        int(round(alt * 1000)),
        70,
        90,
        min(vel, 65534),
        cog,
        12,
    )


def mission_current(ap: Autopilot) -> M.MAVLink_message:
    ms = ap.mission
    n = len(ms.items)
    state = (
        M.MISSION_STATE_NO_MISSION
        if n == 0
        else M.MISSION_STATE_COMPLETE
        if ms.current >= n
        else M.MISSION_STATE_ACTIVE
        if ap.mode.name == "MISSION"
        else M.MISSION_STATE_NOT_STARTED
    )
    return M.MAVLink_mission_current_message(min(ms.current, max(n - 1, 0)), n, state, 0)


def _rotate_to_body(q: np.ndarray, v: np.ndarray | tuple) -> tuple[float, float, float]:
    """R(q)^T v on plain floats (numpy on 3-vectors costs more than the arithmetic at 1 kHz)."""
    w, x, y, z = (float(c) for c in q)
    a, b, c = (float(e) for e in v)
    return (
        (1 - 2 * (y * y + z * z)) * a + 2 * (x * y + w * z) * b + 2 * (x * z - w * y) * c,
        2 * (x * y - w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z + w * x) * c,
        2 * (x * z + w * y) * a + 2 * (y * z - w * x) * b + (1 - 2 * (x * x + y * y)) * c,
    )


HIGHRES_IMU = FastSpec.of(M.MAVLink_highres_imu_message)
ODOMETRY = FastSpec.of(M.MAVLink_odometry_message)
ACTUATOR_OUTPUT_STATUS = FastSpec.of(M.MAVLink_actuator_output_status_message)
_ZEROS28 = (0.0,) * 28


def highres_imu_fields(ap: Autopilot) -> tuple:
    """HIGHRES_IMU in wire order: specific force and gyro (body FRD), a magnetometer and a barometer."""
    m = ap.meas
    mag = _rotate_to_body(m.q, MAG_NED_T)
    alt = ap.config.origin.alt_m - float(m.p[2])
    pressure = 1013.25 * (1 - 2.25577e-5 * alt) ** 5.25588
    a, g = m.accel, m.gyro
    return (
        _us(ap.t),
        float(a[0]),
        float(a[1]),
        float(a[2]),
        float(g[0]),
        float(g[1]),
        float(g[2]),
        *mag,
        pressure,
        0.0,
        alt,
        25.0,
        0x1FFF,
        0,
    )


def odometry_fields(ap: Autopilot, truth: bool = False) -> tuple:
    """ODOMETRY in wire order: position NED, q, velocity and rates in body FRD (as PX4)."""
    if truth:
        s = ap.quad.state
        p, v, q, w = s.p, s.v, s.q, s.w
        est = M.MAV_ESTIMATOR_TYPE_MOCAP
    else:
        m = ap.meas
        p, v, q, w = m.p, m.v, m.q, m.gyro
        est = M.MAV_ESTIMATOR_TYPE_AUTOPILOT
    vb = _rotate_to_body(q, v)
    return (
        _us(ap.t),
        float(p[0]),
        float(p[1]),
        float(p[2]),
        float(q[0]),
        float(q[1]),
        float(q[2]),
        float(q[3]),
        *vb,
        float(w[0]),
        float(w[1]),
        float(w[2]),
        *_NAN_COV,
        *_NAN_COV,
        M.MAV_FRAME_LOCAL_NED,
        M.MAV_FRAME_BODY_FRD,
        0,
        est,
        100,
    )


def actuator_output_status_fields(ap: Autopilot) -> tuple:
    """ACTUATOR_OUTPUT_STATUS in wire order: the four rotor speeds (rad/s, PX4 motor order)."""
    r = ap.meas.rotor_speed
    return (_us(ap.t), 0b1111, float(r[0]), float(r[1]), float(r[2]), float(r[3]), *_ZEROS28)


def highres_imu(ap: Autopilot) -> M.MAVLink_message:
    f = highres_imu_fields(ap)
    return M.MAVLink_highres_imu_message(*f)


def odometry(ap: Autopilot, truth: bool = False) -> M.MAVLink_message:
    f = odometry_fields(ap, truth)
    return M.MAVLink_odometry_message(
        f[0],
        f[-5],
        f[-4],
        f[1],
        f[2],
        f[3],
        list(f[4:8]),
        f[8],
        f[9],
        f[10],
        f[11],
        f[12],
        f[13],
        list(f[14:35]),
        list(f[35:56]),
        f[-3],
        f[-2],
        f[-1],
    )


def actuator_output_status(ap: Autopilot) -> M.MAVLink_message:
    f = actuator_output_status_fields(ap)
    return M.MAVLink_actuator_output_status_message(f[0], f[1], list(f[2:]))


def autopilot_version(ap: Autopilot) -> M.MAVLink_message:
    return M.MAVLink_autopilot_version_message(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5350474300000000 | ap.config.sysid
    )


def _global_position_int_fields(ap: Autopilot, f: list[float]) -> tuple:
    """global_position_int's fields from the measurement's floats (the same arithmetic, so the same bits)."""
    p = f[0:3]
    lat, lon, alt = ap.config.origin.to_global(p)
    return (_ms(ap.t), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
            int(round((float(ap.home[2]) - p[2]) * 1000)), _clip16(f[3] * 100), _clip16(f[4] * 100),
            _clip16(f[5] * 100), int(round(math.degrees(_yaw(f[6:10])) * 100)) % 36000)


def _local_position_ned_fields(ap: Autopilot, f: list[float]) -> tuple:
    return (_ms(ap.t), *f[0:6])


def _attitude_fields(ap: Autopilot, f: list[float]) -> tuple:
    return (_ms(ap.t), *_euler(f[6:10]), *f[10:13])


def _attitude_quaternion_fields(ap: Autopilot, f: list[float]) -> tuple:
    return (_ms(ap.t), *f[6:13], 0.0, 0.0, 0.0, 0.0)


FIELDS: dict[int, tuple[FastSpec, Callable[[Autopilot, list[float]], tuple]]] = {
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: (FastSpec.of(M.MAVLink_global_position_int_message),
                                           _global_position_int_fields),
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: (FastSpec.of(M.MAVLink_local_position_ned_message),
                                          _local_position_ned_fields),
    M.MAVLINK_MSG_ID_ATTITUDE: (FastSpec.of(M.MAVLink_attitude_message), _attitude_fields),
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: (FastSpec.of(M.MAVLink_attitude_quaternion_message),
                                           _attitude_quaternion_fields),
}
"""The streams at 30-100 Hz as field values in wire order from the measurement's 20 floats (``Measurement.floats``),
packed by ``Transport.pack_fields``: the bytes of their builders' messages, without building a message or the
measurement's arrays (a test compares them)."""


BUILDERS = {
    M.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    M.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    M.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    M.MAVLINK_MSG_ID_ATTITUDE: attitude,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    M.MAVLINK_MSG_ID_ODOMETRY: odometry,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: actuator_output_status,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    **px4_streams.BUILDERS,
}
REQUESTABLE = set(BUILDERS) | {M.MAVLINK_MSG_ID_SYSTEM_TIME}


@dataclass
class Streams:
    """Per-message intervals (sim-time us) and next-due times; ``due(t)`` lists what to send now."""

    lockstep: bool
    fast_rate_hz: float
    intervals_us: dict[int, int] = field(default_factory=dict)
    next_due: dict[int, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._earliest = 0.0
        for mid, hz in DEFAULT_RATES_HZ.items():
            self.intervals_us[mid] = int(1e6 / hz)
        self.set_fast_rate(self.fast_rate_hz)

    def set_fast_rate(self, hz: float) -> None:
        self.fast_rate_hz = hz
        for mid in FAST_IDS:
            self.intervals_us[mid] = 0 if self.lockstep else (int(1e6 / hz) if hz > 0 else -1)
        self._earliest = 0.0
        self._every_step = self._fast_every_step()

    def default_interval(self, mid: int) -> int:
        if mid in FAST_IDS:
            return 0 if self.lockstep else (int(1e6 / self.fast_rate_hz) if self.fast_rate_hz > 0 else -1)
        return int(1e6 / DEFAULT_RATES_HZ[mid]) if mid in DEFAULT_RATES_HZ else -1

    def set_interval(self, mid: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics; False for a message this autopilot cannot stream."""
        if mid not in BUILDERS and mid != M.MAVLINK_MSG_ID_SYSTEM_TIME or mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return False
        if not math.isfinite(interval_us):
            return False
        if interval_us == 0:
            self.intervals_us[mid] = self.default_interval(mid)
        elif interval_us < 0:
            self.intervals_us[mid] = -1
        else:
            self.intervals_us[mid] = max(int(interval_us), 1000 if not self.lockstep else 0)
        self.next_due.pop(mid, None)
        if mid in FAST_IDS:
            # The trio is one sample: a fast message re-timed alone starts where its siblings are next due, so
            # all three keep meeting on one time_usec (each asked in turn, as a companion does).
            sibling = next((self.next_due[m] for m in FAST_IDS if m != mid and m in self.next_due), None)
            if sibling is not None and self.intervals_us[mid] > 0:
                self.next_due[mid] = sibling
        self._earliest = 0.0
        self._every_step = self._fast_every_step()
        return True

    def _fast_every_step(self) -> tuple[int, ...]:
        return tuple(mid for mid in FAST_IDS if self.intervals_us.get(mid, -1) == 0)

    def due(self, t: float) -> list[int]:
        """Message ids due at sim time t; fast ones with interval 0 (lockstep) are due every step."""
        out = list(self._every_step)
        if t + 1e-9 < self._earliest:
            return out
        next_due = self.next_due
        earliest = math.inf  # the soonest next due time of any stream, found in the same pass
        for mid, iv in self.intervals_us.items():
            if iv <= 0:
                continue
            nxt = next_due.get(mid, 0.0)
            if t + 1e-9 >= nxt:
                out.append(mid)
                step = iv * 1e-6
                # Keep a fixed grid, but never queue a burst after a stall.
                nxt = next_due[mid] = nxt + step if nxt + step > t else t + step
            if nxt < earliest:
                earliest = nxt
        self._earliest = earliest
        return out
