"""Mission protocol (MISSION_COUNT / REQUEST_INT / ITEM_INT / ACK, download, clear, set current) and flying it.

Supported items: NAV_WAYPOINT (16), NAV_LOITER_UNLIM (17, loiters: the mission stops there), NAV_LOITER_TIME
(19), NAV_RETURN_TO_LAUNCH (20), NAV_LAND (21), NAV_TAKEOFF (22), DO_CHANGE_SPEED (178). Frames: global
(0 / 5 AMSL, 3 / 6 relative to home) and LOCAL_NED (1, x and y in 1e-4 m as MISSION_ITEM_INT scales them).
Fence and rally lists (mission_type 1, 2) are stored and returned but not enforced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sim.autopilot.px4_control import TrajectorySetpoint
from sim.autopilot.transport import mavlink

if TYPE_CHECKING:
    from sim.autopilot.core import Autopilot

NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RTL, NAV_LAND, NAV_TAKEOFF = 16, 17, 19, 20, 21, 22
DO_CHANGE_SPEED = 178
SUPPORTED_COMMANDS = {NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RTL, NAV_LAND, NAV_TAKEOFF, DO_CHANGE_SPEED}
GLOBAL_AMSL = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}
GLOBAL_REL = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
SUPPORTED_FRAMES = GLOBAL_AMSL | GLOBAL_REL | {mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_MISSION}
MAX_ITEMS = 1000


@dataclass(frozen=True)
class MissionItem:
    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0

    def message(self, target_system: int, target_component: int) -> mavlink.MAVLink_mission_item_int_message:
        return mavlink.MAVLink_mission_item_int_message(
            target_system,
            target_component,
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            self.mission_type,
        )


def item_from_msg(msg: mavlink.MAVLink_message) -> MissionItem:
    return MissionItem(
        int(msg.seq),
        int(msg.frame),
        int(msg.command),
        int(msg.current),
        int(msg.autocontinue),
        float(msg.param1),
        float(msg.param2),
        float(msg.param3),
        float(msg.param4),
        int(msg.x),
        int(msg.y),
        float(msg.z),
        int(getattr(msg, "mission_type", 0)),
    )


def validate(item: MissionItem) -> int:
    """MAV_MISSION_RESULT for one item (ACCEPTED = 0)."""
    if item.command not in SUPPORTED_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if item.command != DO_CHANGE_SPEED and item.frame not in SUPPORTED_FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if item.command in (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF) and not math.isfinite(item.z):
        return mavlink.MAV_MISSION_INVALID_PARAM7
    if item.frame in GLOBAL_AMSL | GLOBAL_REL and item.command in (NAV_WAYPOINT, NAV_LOITER_TIME):
        if not (-900_000_000 <= item.x <= 900_000_000):
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not (-1_800_000_000 <= item.y <= 1_800_000_000):
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    return mavlink.MAV_MISSION_ACCEPTED


@dataclass
class Upload:
    peer: tuple[int, int]
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_request_t: float = 0.0
    retries: int = 0


@dataclass
class MissionStore:
    """Stored lists per mission_type, the transfer in progress, and the executor of the mission list."""

    lists: dict[int, list[MissionItem]] = field(default_factory=lambda: {0: [], 1: [], 2: []})
    upload: Upload | None = None
    current: int = 0
    reached: list[int] = field(default_factory=list)
    changed: bool = True
    _hold_until: float | None = None
    _target: np.ndarray | None = None

    @property
    def items(self) -> list[MissionItem]:
        return self.lists[0]

    def start(self) -> None:
        if self.current >= len(self.items):
            self.current = 0
        self._hold_until = None
        self._target = None
        self.changed = True

    # -- protocol --------------------------------------------------------------------------------------------

    def handle(self, msg: mavlink.MAVLink_message, t: float) -> list[mavlink.MAVLink_message]:
        """One mission-protocol message in; the replies out (addressed to the sender)."""
        mid = msg.get_msgId()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype not in self.lists:
            return [mavlink.MAVLink_mission_ack_message(*src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        if mid == mavlink.MAVLINK_MSG_ID_MISSION_COUNT:
            count = int(msg.count)
            if count > MAX_ITEMS:
                return [mavlink.MAVLink_mission_ack_message(*src, mavlink.MAV_MISSION_NO_SPACE, mtype)]
            if count == 0:
                self._store(mtype, [])
                return [mavlink.MAVLink_mission_ack_message(*src, mavlink.MAV_MISSION_ACCEPTED, mtype)]
            self.upload = Upload(src, mtype, count, last_request_t=t)
            return [mavlink.MAVLink_mission_request_int_message(*src, 0, mtype)]
        if mid == mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT:
            up = self.upload
            if up is None or up.peer != src or up.mission_type != mtype:
                return [mavlink.MAVLink_mission_ack_message(*src, mavlink.MAV_MISSION_DENIED, mtype)]
            item = item_from_msg(msg)
            if item.seq != len(up.items):
                # A duplicate or out-of-order item: ask again for the one we need.
                return [mavlink.MAVLink_mission_request_int_message(*src, len(up.items), mtype)]
            result = validate(item)
            if result != mavlink.MAV_MISSION_ACCEPTED:
                self.upload = None
                return [mavlink.MAVLink_mission_ack_message(*src, result, mtype)]
            up.items.append(item)
            up.last_request_t, up.retries = t, 0
            if len(up.items) < up.count:
                return [mavlink.MAVLink_mission_request_int_message(*src, len(up.items), mtype)]
            self._store(mtype, up.items)
            self.upload = None
            return [mavlink.MAVLink_mission_ack_message(*src, mavlink.MAV_MISSION_ACCEPTED, mtype)]
        if mid == mavlink.MAVLINK_MSG_ID_MISSION_ITEM:
            # PX4 wants the INT variant (MAVSDK replies to MISSION_REQUEST with UNSUPPORTED likewise).
            return [mavlink.MAVLink_mission_ack_message(*src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        if mid == mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
            return [mavlink.MAVLink_mission_count_message(*src, len(self.lists[mtype]), mtype)]
        if mid in (mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT, mavlink.MAVLINK_MSG_ID_MISSION_REQUEST):
            seq = int(msg.seq)
            lst = self.lists[mtype]
            if not 0 <= seq < len(lst):
                return [mavlink.MAVLink_mission_ack_message(*src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)]
            return [lst[seq].message(*src)]
        if mid == mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL:
            if mtype == 255:
                for k in self.lists:
                    self._store(k, [])
            else:
                self._store(mtype, [])
            return [mavlink.MAVLink_mission_ack_message(*src, mavlink.MAV_MISSION_ACCEPTED, mtype)]
        if mid == mavlink.MAVLINK_MSG_ID_MISSION_SET_CURRENT:
            seq = int(msg.seq)
            if 0 <= seq < len(self.items):
                self.current = seq
                self._target = None
                self._hold_until = None
                self.changed = True
            return []
        return []  # MISSION_ACK from a client closes a download: nothing to do

    def retry(self, t: float) -> list[mavlink.MAVLink_message]:
        """Re-request a missing item after 0.5 s; give up after 5 tries (the client sees a timeout)."""
        up = self.upload
        if up is None or t - up.last_request_t < 0.5:
            return []
        if up.retries >= 5:
            self.upload = None
            return [
                mavlink.MAVLink_mission_ack_message(*up.peer, mavlink.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
            ]
        up.retries += 1
        up.last_request_t = t
        return [mavlink.MAVLink_mission_request_int_message(*up.peer, len(up.items), up.mission_type)]

    def _store(self, mtype: int, items: list[MissionItem]) -> None:
        self.lists[mtype] = list(items)
        if mtype == 0:
            self.current = 0
            self.reached.clear()
            self._target = None
            self.changed = True

    # -- execution -------------------------------------------------------------------------------------------

    def _position(self, ap: Autopilot, item: MissionItem, p: np.ndarray) -> np.ndarray:
        if item.frame == mavlink.MAV_FRAME_LOCAL_NED:
            xy = np.array([item.x * 1e-4, item.y * 1e-4])
            return np.array([xy[0], xy[1], item.z])
        if item.x == 0 and item.y == 0:
            xy = p[:2]
        else:
            xy = ap.config.origin.to_local(item.x * 1e-7, item.y * 1e-7, 0.0)[:2]
        if item.frame in GLOBAL_REL:
            z = ap.home[2] - item.z
        else:
            z = ap.config.origin.to_local(ap.config.origin.lat_deg, ap.config.origin.lon_deg, item.z)[2]
        return np.array([xy[0], xy[1], z])

    def setpoint(self, ap: Autopilot, p: np.ndarray) -> TrajectorySetpoint | None:
        """The setpoint for the current item, advancing through reached items; None when the mission ends."""
        from sim.autopilot.heartbeat_modes import FlightMode

        for _ in range(len(self.items) + 1):
            if self.current >= len(self.items):
                return None
            item = self.items[self.current]
            if item.command == DO_CHANGE_SPEED:
                if math.isfinite(item.param2) and item.param2 > 0:
                    ap._cruise = item.param2
                self._advance()
                continue
            if item.command == NAV_RTL:
                ap._enter_mode(FlightMode.RTL)
                self._advance()
                return ap._rtl_setpoint(p, ap.params.get("MPC_Z_V_AUTO_UP"), ap.params.get("MPC_Z_V_AUTO_DN"))
            if self._target is None:
                self._target = self._position(ap, item, p)
            target = self._target
            if item.command == NAV_LAND:
                if not ap.in_air() and ap._has_flown:
                    self._advance()
                    continue
                if float(np.hypot(*(p[:2] - target[:2]))) > 0.5:
                    return TrajectorySetpoint(position=(target[0], target[1], p[2]), yaw=ap._hold_yaw)
                return TrajectorySetpoint(
                    position=(target[0], target[1], math.nan),
                    velocity=(math.nan, math.nan, ap.params.get("MPC_LAND_SPEED")),
                    yaw=ap._hold_yaw,
                )
            if item.command == NAV_TAKEOFF:
                target = np.array([p[0], p[1], target[2]]) if item.x == 0 and item.y == 0 else target
            acc = item.param2 if item.command == NAV_WAYPOINT and item.param2 > 0 else ap.params.get("NAV_ACC_RAD")
            reached = float(np.hypot(*(p[:2] - target[:2]))) <= acc and abs(p[2] - target[2]) <= ap.params.get(
                "NAV_MC_ALT_RAD"
            )
            if item.command == NAV_TAKEOFF:
                reached = abs(p[2] - target[2]) <= ap.params.get("NAV_MC_ALT_RAD")
            if reached and item.command != NAV_LOITER_UNLIM:
                hold = item.param1 if item.command in (NAV_WAYPOINT, NAV_LOITER_TIME) else 0.0
                if self._hold_until is None:
                    self._hold_until = ap.t + (hold if math.isfinite(hold) and hold > 0 else 0.0)
                if ap.t >= self._hold_until:
                    self._advance()
                    continue
            yaw = (
                math.radians(item.param4)
                if item.command == NAV_WAYPOINT and math.isfinite(item.param4)
                else ap._hold_yaw
            )
            return TrajectorySetpoint(position=tuple(target), yaw=yaw)
        return None

    def _advance(self) -> None:
        self.reached.append(self.current)
        self.current += 1
        self._target = None
        self._hold_until = None
        self.changed = True
