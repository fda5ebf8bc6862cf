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
    ParamSpec("COM_RC_IN_MODE", I, 4, 0, 4, "RC input mode (4: none, as SITL without RC)"),
    ParamSpec("COM_DISARM_LAND", F, 2.0, -1.0, 20.0, "auto-disarm delay after landing (s, < 0 off)"),
    ParamSpec("COM_DISARM_PRFLT", F, 10.0, -1.0, 20.0, "auto-disarm if not taking off after arming (s)"),
    ParamSpec("NAV_DLL_ACT", I, 0, 0, 6, "datalink loss action"),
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
    ParamSpec("SIM_GT_RATE_HZ", F, 0.0, 0.0, 1000.0, "ground-truth ODOMETRY from compid 25 (Hz, 0 off)"),
    ParamSpec(
        "SIM_FAST_RATE_HZ",
        F,
        250.0,
        0.0,
        1000.0,
        "HIGHRES_IMU/ODOMETRY/ACTUATOR_OUTPUT_STATUS rate in real time (Hz; lockstep sends every step)",
    ),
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
        self.on_change: list[Callable[[str, float], None]] = []

    def __contains__(self, name: str) -> bool:
        return name in self.specs

    def get(self, name: str) -> float:
        spec = self.specs[name]
        return decode(spec.ptype, self._raw[name])

    def set(self, name: str, value: float) -> None:
        spec = self.specs[name]
        self._raw[name] = encode(spec.ptype, value)

    def try_set_raw(self, name: str, ptype: int, raw: bytes) -> bool:
        """Apply a PARAM_SET: only with the stored type, a finite value and inside the range."""
        spec = self.specs.get(name)
        if spec is None or ptype != spec.ptype or len(raw) != 4:
            return False
        value = decode(spec.ptype, raw)
        if not math.isfinite(value) or not spec.lo <= value <= spec.hi:
            return False
        self._raw[name] = bytes(raw)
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
