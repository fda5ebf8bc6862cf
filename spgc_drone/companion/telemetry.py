"""Turn the autopilot's MAVLink telemetry into the controller's measurements and the vehicle's status.

A measurement is complete when HIGHRES_IMU, ODOMETRY and ACTUATOR_OUTPUT_STATUS of the same ``time_usec`` have
arrived: the simulator stamps the three of a physics step alike. A real PX4 does not (each comes from its own
uORB topic, with that topic's timestamp): for an autopilot never seen to stamp them alike, a measurement is
complete once each of the three has a sample newer than the last measurement's, at the newest of their times.
Once the three have arrived alike, only alike ones make a measurement (a lost datagram then skips that sample
instead of mixing two steps). Time comes from the messages, never the clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from spgc_drone.companion.fastmav import hot_values
from spgc_drone.companion.link import AUTOPILOT_COMPID, mavlink
from spgc_drone.companion.px4 import FlightMode, MavResult, px4_mode_name
from spgc_drone.control.quad import VehicleMeasurement
from spgc_drone.control.rotation import quat_to_rot

SIM_TRUTH_COMPID = 25
"""The simulator's ground-truth ODOMETRY comes from this component (MAV_COMP_ID_USER1)."""

class TruthSample(NamedTuple):
    """Ground truth from the simulator (only a simulator sends it; one a step, so a tuple, cheap to make)."""

    t: float
    p: tuple[float, float, float]
    v: tuple[float, float, float]
    q: tuple[float, float, float, float]
    w: tuple[float, float, float]


def _velocity_world(v: tuple[float, float, float], q: tuple[float, ...], child_frame_id: int
                    ) -> tuple[float, float, float]:
    """ODOMETRY's velocity in the world frame (NED): rotated by R(q) when it is given in body FRD."""
    if child_frame_id == mavlink.MAV_FRAME_BODY_FRD:
        R0, R1, R2 = quat_to_rot(q)
        vx, vy, vz = v
        return (R0[0] * vx + R0[1] * vy + R0[2] * vz, R1[0] * vx + R1[1] * vy + R1[2] * vz,
                R2[0] * vx + R2[1] * vy + R2[2] * vz)
    return v


def truth_sample(odom: tuple) -> TruthSample:
    """The ground truth of the simulator's ODOMETRY (its fastmav.HOT_FIELDS tuple)."""
    q = odom[4:8]
    return TruthSample(odom[0] * 1e-6, odom[1:4], _velocity_world(odom[8:11], q, odom[14]), q, odom[11:14])


ODOMETRY_PAYLOAD = mavlink.MAVLink_odometry_message.unpacker.size
"""An ODOMETRY's whole payload (bytes); MAVLink 2 may trim its trailing zeros on the wire."""
_ODOMETRY_COLUMNS = np.dtype({"names": ["time_usec", "pose", "child_frame_id"], "formats": ["<u8", ("<f4", 13), "u1"],
                              "offsets": [0, 8, 229], "itemsize": ODOMETRY_PAYLOAD})
"""What truth_sample reads of an ODOMETRY payload: time_usec, then x, y, z, q, vx, vy, vz and the three body rates
(float32 on the wire), and child_frame_id."""


def odometry_payload(frame: bytes) -> bytes:
    """The payload of one MAVLink 2 ODOMETRY frame as it came (trimmed or not; a signature after it left out)."""
    return frame[10:10 + frame[1]]


def truth_columns(payloads: Sequence[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``truth_sample`` of each of the simulator's ODOMETRY payloads (``odometry_payload``), as columns: t (N,), p
    (N, 3), v (N, 3, world frame), q (N, 4), w (N, 3). The same numbers: float32 values widened as the hot tuple
    widens them, and a body-frame velocity rotated by the same arithmetic in the same order, elementwise over the
    batch (the flight logs its ground truth 200 at a time, and reads the bytes once: no tuple of floats a step)."""
    rows = np.frombuffer(b"".join([b.ljust(ODOMETRY_PAYLOAD, b"\0") for b in payloads]), dtype=_ODOMETRY_COLUMNS)
    a = rows["pose"].astype(float)
    v = a[:, 7:10].copy()
    body = rows["child_frame_id"] == mavlink.MAV_FRAME_BODY_FRD
    if body.any():
        w, x, y, z = a[body, 3:7].T
        vx, vy, vz = v[body].T
        # quat_to_rot's entries, then each row times v left to right: _velocity_world's sums.
        v[body] = np.column_stack([
            (1.0 - 2.0 * (y * y + z * z)) * vx + 2.0 * (x * y - w * z) * vy + 2.0 * (x * z + w * y) * vz,
            2.0 * (x * y + w * z) * vx + (1.0 - 2.0 * (x * x + z * z)) * vy + 2.0 * (y * z - w * x) * vz,
            2.0 * (x * z - w * y) * vx + 2.0 * (y * z + w * x) * vy + (1.0 - 2.0 * (x * x + y * y)) * vz])
    return rows["time_usec"].astype(float) * 1e-6, a[:, 0:3], v, a[:, 3:7], a[:, 10:13]


STATUSTEXT_CHUNK = 50
"""Characters in one STATUSTEXT; a longer text comes in chunks of one ``id`` and rising ``chunk_seq``."""


class StatusTextAssembler:
    """Joins MAVLink 2 STATUSTEXT chunks into whole texts, as MAVSDK does.

    A chunk of ``id`` 0 is a whole text. Chunks of one non-zero id are appended in order until one shorter than
    50 characters (its NUL terminator) ends the text. A skipped chunk_seq leaves "[missing]" in its place; a
    text cut short by another id (or never terminated) is still delivered, marked "[incomplete]", when the next
    one starts, so nothing an autopilot says is lost.
    """

    def __init__(self) -> None:
        self._pending: dict[int, tuple[int, int, int, list[str]]] = {}  # comp -> (id, severity, last seq, parts)

    def feed(self, comp: int, severity: int, text: str, text_id: int = 0, chunk_seq: int = 0) -> list[tuple[int, str]]:
        """The (severity, text) pairs this chunk completes (none, one, or an interrupted one and this one)."""
        text = text.split("\x00", 1)[0]
        out: list[tuple[int, str]] = []
        pending = self._pending.get(comp)
        if pending is not None and (text_id == 0 or text_id != pending[0]):
            del self._pending[comp]
            out.append((pending[1], "".join(pending[3]) + " [incomplete]"))
            pending = None
        if text_id == 0:
            out.append((severity, text))
            return out
        if pending is None:
            parts = ["[missing]"] if chunk_seq > 0 else []
            pending = (text_id, severity, chunk_seq, parts)
        else:
            parts = pending[3]
            if chunk_seq > pending[2] + 1:
                parts.append("[missing]")
            elif chunk_seq <= pending[2]:
                return out  # a repeated chunk
            pending = (text_id, pending[1], chunk_seq, parts)
        parts.append(text)
        if len(text) < STATUSTEXT_CHUNK:
            out.append((pending[1], "".join(parts)))
            self._pending.pop(comp, None)
        else:
            self._pending[comp] = pending
        return out


@dataclass
class VehicleStatus:
    """What the autopilot says of itself: heartbeat, landed state, acks, text."""

    heartbeat_count: int = 0
    armed: bool = False
    mode: FlightMode = FlightMode.UNKNOWN
    mode_name: str = "UNKNOWN"  # for messages: also names a mode this list does not know (AUTO.9)
    landed_state: int = 0
    home_received: bool = False
    acks: dict[int, MavResult | int] = field(default_factory=dict)  # command -> its last result
    params: dict[str, float] = field(default_factory=dict)
    texts: list[tuple[int, str]] = field(default_factory=list)


class TelemetryAssembler:
    """Feeds on messages; yields a VehicleMeasurement each time a new sample is complete."""

    def __init__(self) -> None:
        self.stamped_alike = False  # the autopilot stamps the trio alike (the simulator): then only alike ones
        self.status = VehicleStatus()
        # The newest of each, as its fastmav.HOT_FIELDS tuple.
        self._imu: tuple | None = None
        self._odom: tuple | None = None
        self._act: tuple | None = None
        self._last_time_usec = -1
        self.new_texts: list[tuple[int, str]] = []
        self._texts = StatusTextAssembler()

    def feed(self, msg) -> VehicleMeasurement | None:
        name = msg.get_type()
        if name == "HIGHRES_IMU":
            self._imu = hot_values(msg)
        elif name == "ODOMETRY":
            if msg.get_srcComponent() == SIM_TRUTH_COMPID:
                return None  # the simulator's ground truth: logged by the flight, never a measurement
            self._odom = hot_values(msg)
        elif name == "ACTUATOR_OUTPUT_STATUS":
            self._act = hot_values(msg)
        else:
            self._status(name, msg, msg.get_srcComponent())
            return None
        return self._complete()

    def _complete(self) -> VehicleMeasurement | None:
        # The three are fastmav.HOT_FIELDS tuples: imu (t, accel, gyro), odom (t, p, q, v, rates,
        # child_frame_id), act (t, the first four actuator outputs).
        imu, odom, act = self._imu, self._odom, self._act
        if imu is None or odom is None or act is None:
            return None
        t_us, last = imu[0], self._last_time_usec
        t_odom, t_act = odom[0], act[0]
        if t_odom == t_us == t_act:
            self.stamped_alike = True
        elif self.stamped_alike or min(t_odom, t_act, t_us) <= last:
            return None  # a step's trio still arriving, or one of the three not renewed since the last one
        t_us = max(t_us, t_odom, t_act)
        if t_us <= last:
            return None
        self._last_time_usec = t_us
        q = odom[4:8]
        # Positional, in the field order (t, p, v, q, gyro, accel, rotor_speed): the 1 kHz path.
        return VehicleMeasurement(t_us * 1e-6, odom[1:4], _velocity_world(odom[8:11], q, odom[14]), q, imu[4:7],
                                  imu[1:4], act[1:5])

    def _status(self, name: str, msg, comp: int) -> None:
        s = self.status
        if name == "HEARTBEAT":
            if comp != AUTOPILOT_COMPID:
                return
            s.heartbeat_count += 1
            s.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            s.mode = FlightMode.from_custom_mode(msg.custom_mode)
            s.mode_name = px4_mode_name(msg.custom_mode)
        elif name == "EXTENDED_SYS_STATE":
            s.landed_state = msg.landed_state
        elif name == "HOME_POSITION":
            s.home_received = True
        elif name == "COMMAND_ACK":
            s.acks[msg.command] = MavResult.of(msg.result)
        elif name == "PARAM_VALUE":
            s.params[msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id] = (
                msg.param_value
            )
        elif name == "STATUSTEXT":
            for entry in self._texts.feed(comp, msg.severity, msg.text, getattr(msg, "id", 0) or 0,
                                          getattr(msg, "chunk_seq", 0) or 0):
                s.texts.append(entry)
                self.new_texts.append(entry)


def is_finite_measurement(m: VehicleMeasurement) -> bool:
    """Refuse to control on NaN/inf telemetry (a broken estimator or a corrupted message)."""
    # One sum is finite exactly when every term is (NaN and inf propagate), unless finite terms overflow:
    # only then is each term checked.
    if math.isfinite(sum((*m.p, *m.v, *m.q, *m.gyro, *m.accel, *m.rotor_speed))):
        return True
    return all(math.isfinite(x) for part in (m.p, m.v, m.q, m.gyro, m.accel, m.rotor_speed) for x in part)
