"""Parameter protocol: PARAM_REQUEST_LIST / READ / SET -> PARAM_VALUE, PARAM_ERROR for unknown names.

Values are stored as their raw 4 bytes plus MAV_PARAM_TYPE, and PARAM_VALUE is built from those bytes, so
INT32 params encoded bytewise (PX4 and MAVSDK's convention) survive intact: a round trip through a Python
float would quiet signalling-NaN bit patterns and change ints such as -5000000.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from enum import IntEnum

from sim.autopilot.transport import mavlink, payload_of

MAV_PARAM_ERROR_DOES_NOT_EXIST = 1


class ParamType(IntEnum):
    INT32 = mavlink.MAV_PARAM_TYPE_INT32
    REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


@dataclass(frozen=True)
class ParamSpec:
    name: str
    ptype: ParamType
    default: float
    lo: float = -math.inf
    hi: float = math.inf
    doc: str = ""


I, F = ParamType.INT32, ParamType.REAL32

# PX4's names and defaults for what this autopilot emulates, plus the simulator's own (SIM_*).
PX4_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("COM_OF_LOSS_T", F, 1.0, 0.0, 60.0, "offboard loss timeout (s)"),
    ParamSpec(
        "COM_OBL_RC_ACT",
        I,
        0,
        0,
        7,
        "offboard loss action (0-2: Hold without RC, 3 RTL, 4 Land, 5 Hold, 6 terminate, 7 disarm)",
    ),
    ParamSpec("COM_RCL_EXCEPT", I, 0, 0, 7, "RC loss exceptions bitmask"),
    ParamSpec("COM_RC_IN_MODE", I, 3, 0, 4, "stick input: MANUAL_CONTROL is taken unless 0 (RC only) or 4 (off)"),
    ParamSpec("COM_DISARM_LAND", F, 2.0, -1.0, 20.0, "auto-disarm delay after landing (s, < 0 off)"),
    ParamSpec("COM_DISARM_PRFLT", F, 10.0, -1.0, 20.0, "auto-disarm if not taking off after arming (s)"),
    ParamSpec("NAV_DLL_ACT", I, 0, 0, 6, "GCS link loss action (0 off, 1 Hold, 2 RTL, 3 Land, 5 terminate, 6 disarm)"),
    ParamSpec("NAV_ACC_RAD", F, 2.0, 0.05, 200.0, "waypoint acceptance radius (m; PX4's default is 10)"),
    ParamSpec("NAV_MC_ALT_RAD", F, 0.8, 0.05, 10.0, "waypoint altitude acceptance (m)"),
    ParamSpec("MIS_TAKEOFF_ALT", F, 2.5, 0.0, 1000.0, "takeoff height above home (m)"),
    ParamSpec("RTL_RETURN_ALT", F, 60.0, 0.0, 1000.0, "return altitude above home (m)"),
    ParamSpec("RTL_DESCEND_ALT", F, 30.0, 2.0, 100.0, "RTL loiter altitude (m)"),
    ParamSpec("MPC_XY_CRUISE", F, 5.0, 3.0, 20.0, "cruise speed in auto modes (m/s)"),
    ParamSpec("MPC_XY_VEL_MAX", F, 12.0, 0.0, 20.0, "max horizontal speed (m/s)"),
    ParamSpec("MPC_Z_VEL_MAX_UP", F, 3.0, 0.5, 8.0, "max climb speed (m/s)"),
    ParamSpec("MPC_Z_VEL_MAX_DN", F, 1.5, 0.5, 4.0, "max descent speed (m/s)"),
    ParamSpec("MPC_Z_V_AUTO_UP", F, 3.0, 0.5, 8.0, "auto climb speed (m/s)"),
    ParamSpec("MPC_Z_V_AUTO_DN", F, 1.5, 0.5, 4.0, "auto descent speed (m/s)"),
    ParamSpec("MPC_TKO_SPEED", F, 1.5, 1.0, 5.0, "takeoff climb speed (m/s)"),
    ParamSpec("MPC_LAND_SPEED", F, 0.7, 0.6, 4.0, "landing descent speed (m/s)"),
    ParamSpec("MPC_THR_HOVER", F, 0.5, 0.1, 0.8, "hover thrust (set from the vehicle at start)"),
    ParamSpec("MAV_SYS_ID", I, 1, 1, 250, "system id (read at start)"),
    ParamSpec("SYS_HAS_GPS", I, 1, 0, 1, "GPS present"),
    # PX4's own, with PX4's defaults and ranges (angles in degrees, as PX4 stores them).
    ParamSpec("SYS_AUTOSTART", I, 4001, 0, 9999999, "airframe (4001: PX4 SITL's x500 quad)"),
    ParamSpec("SYS_FAILURE_EN", I, 0, 0, 1, "allow INJECT_FAILURE"),
    ParamSpec("COM_MOT_TEST_EN", I, 1, 0, 1, "allow DO_MOTOR_TEST (disarmed only)"),
    ParamSpec("COM_DL_LOSS_T", I, 10, 5, 300, "GCS heartbeat loss timeout (s)"),
    ParamSpec("COM_RC_LOSS_T", F, 0.5, 0.0, 35.0, "manual control (MANUAL_CONTROL) loss timeout (s)"),
    ParamSpec("NAV_RCL_ACT", I, 2, 0, 6, "manual control loss action (1 Hold, 2 RTL, 3 Land, 5 term., 6 disarm)"),
    ParamSpec("GF_ACTION", I, 2, 0, 5, "geofence breach action (0 none, 1 warn, 2 Hold, 3 RTL, 4 terminate, 5 Land)"),
    ParamSpec("GF_MAX_HOR_DIST", F, 0.0, 0.0, 10000.0, "max horizontal distance from home (m, 0 off)"),
    ParamSpec("GF_MAX_VER_DIST", F, 0.0, 0.0, 1000.0, "max height above home (m, 0 off)"),
    ParamSpec("RTL_LAND_DELAY", F, 0.0, -1.0, 300.0, "RTL hover at RTL_DESCEND_ALT before landing (s, -1 forever)"),
    ParamSpec("RTL_TYPE", I, 0, 0, 0, "RTL destination: 0 closest of home and rally points (only 0 emulated)"),
    ParamSpec("MC_ORBIT_RAD_MAX", F, 1000.0, 1.0, 10000.0, "max orbit radius (m)"),
    ParamSpec("MPC_XY_P", F, 0.95, 0.0, 2.0, "horizontal position P"),
    ParamSpec("MPC_Z_P", F, 1.0, 0.0, 1.5, "vertical position P"),
    ParamSpec("MPC_XY_VEL_P_ACC", F, 1.8, 1.2, 5.0, "horizontal velocity P (m/s^2 per m/s)"),
    ParamSpec("MPC_XY_VEL_I_ACC", F, 0.4, 0.0, 60.0, "horizontal velocity I"),
    ParamSpec("MPC_XY_VEL_D_ACC", F, 0.2, 0.1, 2.0, "horizontal velocity D"),
    ParamSpec("MPC_Z_VEL_P_ACC", F, 4.0, 2.0, 15.0, "vertical velocity P"),
    ParamSpec("MPC_Z_VEL_I_ACC", F, 2.0, 0.2, 3.0, "vertical velocity I"),
    ParamSpec("MPC_Z_VEL_D_ACC", F, 0.0, 0.0, 2.0, "vertical velocity D"),
    ParamSpec("MPC_TILTMAX_AIR", F, 45.0, 20.0, 89.0, "max tilt in flight (deg)"),
    ParamSpec("MPC_MAN_TILT_MAX", F, 35.0, 0.0, 90.0, "max tilt in ALTCTL (deg)"),
    ParamSpec("MPC_THR_MIN", F, 0.05, 0.05, 1.0, "min collective thrust"),
    ParamSpec("MPC_THR_MAX", F, 1.0, 0.0, 1.0, "max collective thrust"),
    ParamSpec("MPC_THR_XY_MARG", F, 0.3, 0.0, 0.5, "horizontal thrust margin"),
    ParamSpec("MPC_VELD_LP", F, 5.0, 0.0, 10.0, "velocity derivative low-pass (Hz)"),
    ParamSpec("MPC_VEL_MANUAL", F, 10.0, 3.0, 20.0, "max horizontal speed in POSCTL (m/s)"),
    ParamSpec("MPC_MAN_Y_MAX", F, 150.0, 0.0, 400.0, "max yaw rate from the yaw stick (deg/s)"),
    ParamSpec("MPC_HOLD_DZ", F, 0.1, 0.0, 1.0, "stick deadzone"),
    ParamSpec("MPC_XY_MAN_EXPO", F, 0.6, 0.0, 1.0, "horizontal stick expo"),
    ParamSpec("MPC_Z_MAN_EXPO", F, 0.6, 0.0, 1.0, "vertical stick expo"),
    ParamSpec("MPC_LAND_ALT1", F, 10.0, 0.0, 122.0, "below this height descend slows towards MPC_LAND_SPEED (m)"),
    ParamSpec("MPC_LAND_ALT2", F, 5.0, 0.0, 122.0, "below this height descend at MPC_LAND_SPEED (m)"),
    ParamSpec("MPC_ACC_HOR", F, 3.0, 2.0, 15.0, "auto horizontal acceleration (m/s^2; orbit's limit)"),
    ParamSpec("MC_ROLL_P", F, 6.5, 0.0, 12.0, "roll angle P"),
    ParamSpec("MC_PITCH_P", F, 6.5, 0.0, 12.0, "pitch angle P"),
    ParamSpec("MC_YAW_P", F, 2.8, 0.0, 5.0, "yaw angle P"),
    ParamSpec("MC_YAW_WEIGHT", F, 0.4, 0.0, 1.0, "yaw weight of the attitude controller"),
    ParamSpec("MC_ROLLRATE_MAX", F, 220.0, 0.0, 1800.0, "max roll rate (deg/s)"),
    ParamSpec("MC_PITCHRATE_MAX", F, 220.0, 0.0, 1800.0, "max pitch rate (deg/s)"),
    ParamSpec("MC_YAWRATE_MAX", F, 200.0, 0.0, 1800.0, "max yaw rate (deg/s)"),
    *(
        ParamSpec(f"MC_{axis}RATE_{term}", F, default, lo, hi, f"{axis.lower()} rate {term}")
        for axis, p_default in (("ROLL", 0.15), ("PITCH", 0.15), ("YAW", 0.2))
        for term, default, lo, hi in (
            ("P", p_default, 0.01, 0.6),
            ("I", 0.1 if axis == "YAW" else 0.2, 0.0, 10.0),
            ("D", 0.0 if axis == "YAW" else 0.003, 0.0, 0.1),
            ("FF", 0.0, 0.0, 10.0),
            ("K", 1.0, 0.01, 5.0),
        )
    ),
    ParamSpec("MC_RR_INT_LIM", F, 0.3, 0.0, 1.0, "roll rate integrator limit"),
    ParamSpec("MC_PR_INT_LIM", F, 0.3, 0.0, 1.0, "pitch rate integrator limit"),
    ParamSpec("MC_YR_INT_LIM", F, 0.3, 0.0, 1.0, "yaw rate integrator limit"),
    ParamSpec("IMU_DGYRO_CUTOFF", F, 30.0, 0.0, 1000.0, "gyro derivative low-pass for the rate D term (Hz)"),
    ParamSpec("SIM_GT_RATE_HZ", F, 0.0, 0.0, 1000.0, "ground-truth ODOMETRY from compid 25 (Hz, 0 off)"),
    ParamSpec(
        "SIM_FAST_RATE_HZ",
        F,
        250.0,
        0.0,
        1000.0,
        "HIGHRES_IMU/ODOMETRY/ACTUATOR_OUTPUT_STATUS rate in real time (Hz; lockstep sends every step)",
    ),
    ParamSpec("SIM_MAX_STREAM_HZ", F, 0.0, 0.0, 1000.0,
              "the fastest rate a SET_MESSAGE_INTERVAL is honoured at, as a slow link (Hz, 0 no limit)"),
    ParamSpec("SIM_STAMP_SKEW_US", F, 0.0, 0.0, 100000.0,
              "real time: ODOMETRY stamped this much before HIGHRES_IMU and ACTUATOR_OUTPUT_STATUS twice as much, "
              "as a PX4's uORB topics each carry their own time (us, 0 alike)"),
    ParamSpec("SIM_REFUSE_INTERVAL", I, 0, 0, 1,
              "1: answer every SET_MESSAGE_INTERVAL with MAV_RESULT_DENIED, as an autopilot that will not stream"),
    ParamSpec("SIM_DROP_MSG_ID", I, 0, 0, 65535,
              "stop sending this fast stream (105 HIGHRES_IMU, 331 ODOMETRY, 375 ACTUATOR_OUTPUT_STATUS) from "
              "SIM_DROP_AT on, as a dead estimator or component; heartbeats go on (0 off)"),
    ParamSpec("SIM_DROP_AT", F, 0.0, 0.0, 1e6, "sim time SIM_DROP_MSG_ID stops at (s; 0 never sent)"),
    ParamSpec("SIM_WIND_N", F, 0.0, -30.0, 30.0, "steady wind north (m/s, live)"),
    ParamSpec("SIM_WIND_E", F, 0.0, -30.0, 30.0, "steady wind east (m/s, live)"),
    ParamSpec("SIM_WIND_D", F, 0.0, -30.0, 30.0, "steady wind down (m/s, live)"),
    ParamSpec("SIM_MASS_SCALE", F, 1.0, 0.2, 5.0, "true mass / nominal (read at start)"),
    ParamSpec("SIM_ACC_NOISE", F, 0.0, 0.0, 10.0, "accelerometer noise 1-sigma (m/s^2, read at start)"),
    ParamSpec("SIM_GYRO_NOISE", F, 0.0, 0.0, 1.0, "gyro noise 1-sigma (rad/s, read at start)"),
    ParamSpec("SIM_BAT_DRAIN", F, 0.0, 0.0, 10.0, "battery drain (%/min while armed)"),
)


def encode(ptype: ParamType, value: float) -> bytes:
    """Raw bytes of a value: INT32 bytewise, REAL32 as IEEE single."""
    if ptype is ParamType.INT32:
        return struct.pack("<i", int(value))
    return struct.pack("<f", float(value))


def decode(ptype: ParamType, raw: bytes) -> float | int:
    if ptype is ParamType.INT32:
        return struct.unpack("<i", raw)[0]
    return struct.unpack("<f", raw)[0]


def _id_bytes(name: str) -> bytes:
    return name.encode("ascii")[:16].ljust(16, b"\0")


class ParamStore:
    """Named parameters in a fixed order (the index MAVLink uses), each as raw bytes plus type."""

    def __init__(self, specs: Iterable[ParamSpec] = PX4_PARAMS) -> None:
        self.specs = {s.name: s for s in specs}
        self.names = list(self.specs)
        self._index = {n: i for i, n in enumerate(self.names)}
        self._raw = {n: encode(s.ptype, s.default) for n, s in self.specs.items()}
        # The decoded values, kept beside the raw bytes: the autopilot reads several every physics step.
        self._value = {n: decode(self.specs[n].ptype, raw) for n, raw in self._raw.items()}
        self.on_change: list[Callable[[str, float], None]] = []

    def __contains__(self, name: str) -> bool:
        return name in self.specs

    def get(self, name: str) -> float:
        return self._value[name]

    def set(self, name: str, value: float) -> None:
        spec = self.specs[name]
        self._raw[name] = raw = encode(spec.ptype, value)
        self._value[name] = decode(spec.ptype, raw)

    def try_set_raw(self, name: str, ptype: int, raw: bytes) -> bool:
        """Apply a PARAM_SET: only with the stored type, a finite value and inside the range."""
        spec = self.specs.get(name)
        if spec is None or ptype != spec.ptype or len(raw) != 4:
            return False
        value = decode(spec.ptype, raw)
        if not math.isfinite(value) or not spec.lo <= value <= spec.hi:
            return False
        self._raw[name] = bytes(raw)
        self._value[name] = value
        for cb in self.on_change:
            cb(name, value)
        return True

    def value_message(self, name: str) -> tuple[mavlink.MAVLink_param_value_message, bytes]:
        """PARAM_VALUE message and its payload bytes built from the raw value."""
        spec = self.specs[name]
        idx, count = self._index[name], len(self.names)
        raw = self._raw[name]
        msg = mavlink.MAVLink_param_value_message(
            _id_bytes(name),
            decode(spec.ptype, raw) if spec.ptype is ParamType.REAL32 else 0.0,
            int(spec.ptype),
            count,
            idx,
        )
        payload = raw + struct.pack("<HH16sB", count, idx, _id_bytes(name), int(spec.ptype))
        return msg, payload

    def name_at(self, index: int) -> str | None:
        return self.names[index] if 0 <= index < len(self.names) else None


@dataclass
class ParamReply:
    """What the server should send: PARAM_VALUE names (in order) and/or a PARAM_ERROR for an unknown id."""

    values: list[str]
    error_id: bytes | None = None
    error_index: int = -1


def _param_name(raw_id: bytes | str) -> str:
    if isinstance(raw_id, str):
        return raw_id.rstrip("\0")
    return raw_id.split(b"\0", 1)[0].decode("ascii", errors="replace")


def handle(store: ParamStore, msg: mavlink.MAVLink_message, raw: bytes) -> ParamReply | None:
    """React to one param message; None if the message is not a param request."""
    mid = msg.get_msgId()
    if mid == mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
        return ParamReply(values=list(store.names))
    if mid == mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
        if msg.param_index >= 0:
            name = store.name_at(msg.param_index)
            if name is None:
                return ParamReply(values=[], error_id=b"", error_index=msg.param_index)
            return ParamReply(values=[name])
        name = _param_name(msg.param_id)
        if name not in store:
            return ParamReply(values=[], error_id=_id_bytes(name), error_index=-1)
        return ParamReply(values=[name])
    if mid == mavlink.MAVLINK_MSG_ID_PARAM_SET:
        name = _param_name(msg.param_id)
        if name not in store:
            return ParamReply(values=[], error_id=_id_bytes(name), error_index=-1)
        value_raw = payload_of(raw, 23)[0:4]  # param_value is the first payload field
        store.try_set_raw(name, msg.param_type, value_raw)
        # PX4 answers with the value it now holds, accepted or not: a client compares the echo with its request.
        return ParamReply(values=[name])
    return None
