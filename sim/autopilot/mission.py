"""Mission protocol (MISSION_COUNT / REQUEST_INT / ITEM_INT / ACK, download, clear, set current) for the three
mission types, and flying the mission list.

Items are accepted as PX4's ``MavlinkMissionManager::parse_mavlink_mission_item`` accepts them: global frames
(0 / 5 AMSL, 3 / 6 relative to home) for the positional commands (waypoint, loiters, land, takeoff, ROI, VTOL
takeoff/land, gate, fence items, rally points) and MAV_FRAME_MISSION (2) for the others (DO_JUMP, speed, home,
land start, camera, gimbal 1000/1001, mount, video, triggers, delays, actuator, winch, gripper, ...). Anything
else gets MAV_MISSION_UNSUPPORTED or UNSUPPORTED_FRAME. LOCAL_NED (1, x and y in 1e-4 m) is also taken for
positional items (an extension: PX4 refuses it). Fence lists follow the vertex-count rules of ``geofence.py``;
rally lists hold NAV_RALLY_POINT items, which RTL uses as PX4 does (closest of home and the rally points).

Flown: waypoints (hold time, acceptance radius, yaw), takeoff (and VTOL takeoff), land (and VTOL land), loiter
unlimited / time / to altitude, RTL, DO_JUMP (repeat count), DO_CHANGE_SPEED, DO_SET_HOME, NAV_DELAY and
CONDITION_DELAY. Camera, gimbal, ROI and other payload items are accepted and passed over (there is no payload).
At the end of the mission the vehicle loiters at its last position in Mission mode, as PX4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sim.autopilot import geofence
from sim.autopilot.px4_control import TrajectorySetpoint
from sim.autopilot.transport import mavlink

if TYPE_CHECKING:
    from sim.autopilot.core import Autopilot

NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RTL, NAV_LAND, NAV_TAKEOFF = 16, 17, 19, 20, 21, 22
NAV_LOITER_TO_ALT, NAV_DELAY, NAV_VTOL_TAKEOFF, NAV_VTOL_LAND = 31, 93, 84, 85
NAV_ROI, DO_SET_ROI, DO_SET_ROI_LOCATION = 80, 201, 195
DO_JUMP, DO_CHANGE_SPEED, DO_SET_HOME, CONDITION_DELAY = 177, 178, 179, 112
NAV_RALLY_POINT = 5100
# Commands PX4 takes with a global (or, here, local) position.
POSITIONAL_COMMANDS = frozenset(
    {
        NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF, NAV_LOITER_TO_ALT, NAV_ROI, DO_SET_ROI,
        DO_SET_ROI_LOCATION, NAV_VTOL_TAKEOFF, NAV_VTOL_LAND, 4501, 5000, 5001, 5002, 5003, 5004, NAV_RALLY_POINT,
    }
)
# Commands PX4 takes in MAV_FRAME_MISSION (no position): parse_mavlink_mission_item's second list.
MISSION_FRAME_COMMANDS = frozenset(
    {
        DO_JUMP, NAV_ROI, DO_SET_ROI, 42600, 211, DO_CHANGE_SPEED, DO_SET_HOME, 189, 2003, 203, 204, 205, 1000, 532,
        1001, 2000, 2001, 2500, 2501, 200, 206, 260, 214, 530, 531, 534, 3000, NAV_DELAY, NAV_RTL, 213, 197,
        CONDITION_DELAY, 114, 187,
    }
)
SUPPORTED_COMMANDS = POSITIONAL_COMMANDS | MISSION_FRAME_COMMANDS
FLOWN_NAV = frozenset(
    {NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF, NAV_LOITER_TO_ALT, NAV_VTOL_TAKEOFF,
     NAV_VTOL_LAND}
)
# Which commands each mission type holds.
TYPE_COMMANDS = {
    0: SUPPORTED_COMMANDS - {5000, 5001, 5002, 5003, 5004, NAV_RALLY_POINT},
    1: frozenset({5000, 5001, 5002, 5003, 5004}),
    2: frozenset({NAV_RALLY_POINT}),
}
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
    """MAV_MISSION_RESULT for one item (ACCEPTED = 0), as PX4's parser answers it."""
    c, frame = item.command, item.frame
    if frame in GLOBAL_AMSL | GLOBAL_REL or frame == mavlink.MAV_FRAME_LOCAL_NED:
        if c not in POSITIONAL_COMMANDS:
            return mavlink.MAV_MISSION_UNSUPPORTED
        if c in (NAV_ROI, DO_SET_ROI) and int(item.param1) not in (0, 3):  # ROI_NONE or ROI_LOCATION
            return mavlink.MAV_MISSION_INVALID_PARAM1
    elif frame == mavlink.MAV_FRAME_MISSION:
        if c not in MISSION_FRAME_COMMANDS:
            return mavlink.MAV_MISSION_UNSUPPORTED
        if c in (NAV_ROI, DO_SET_ROI) and not (math.isfinite(item.param1) and int(item.param1) in (0, 1, 2)):
            return mavlink.MAV_MISSION_INVALID_PARAM1
        return mavlink.MAV_MISSION_ACCEPTED
    else:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME if c in SUPPORTED_COMMANDS else mavlink.MAV_MISSION_UNSUPPORTED
    if c in (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF) and not math.isfinite(item.z):
        return mavlink.MAV_MISSION_INVALID_PARAM7
    if frame in GLOBAL_AMSL | GLOBAL_REL:
        if not (-900_000_000 <= item.x <= 900_000_000):
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not (-1_800_000_000 <= item.y <= 1_800_000_000):
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    return mavlink.MAV_MISSION_ACCEPTED


def validate_for(mission_type: int, item: MissionItem) -> int:
    """validate() plus the mission type's own command set (a fence list holds fence items only, etc.)."""
    result = validate(item)
    if result == mavlink.MAV_MISSION_ACCEPTED and item.command not in TYPE_COMMANDS[mission_type]:
        return mavlink.MAV_MISSION_UNSUPPORTED
    return result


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
    fence_changed: bool = True
    rejections: list[str] = field(default_factory=list)  # why an upload was refused, for a STATUSTEXT
    finished: bool = False
    last_target: np.ndarray | None = None  # the last position setpoint flown (PX4 loiters there at the end)
    _jumps: dict[int, int] = field(default_factory=dict)
    _hold_until: float | None = None
    _target: np.ndarray | None = None

    @property
    def items(self) -> list[MissionItem]:
        return self.lists[0]

    def start(self) -> None:
        if self.current >= len(self.items) or self.finished:
            self.current = 0
            self.finished = False
            self.last_target = None
            self._jumps.clear()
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
            result = validate_for(mtype, item)
            if result != mavlink.MAV_MISSION_ACCEPTED:
                self.upload = None
                return [mavlink.MAVLink_mission_ack_message(*src, result, mtype)]
            up.items.append(item)
            up.last_request_t, up.retries = t, 0
            if len(up.items) < up.count:
                return [mavlink.MAVLink_mission_request_int_message(*src, len(up.items), mtype)]
            if mtype == mavlink.MAV_MISSION_TYPE_FENCE:
                result, why = geofence.check_items(up.items)
                if result != mavlink.MAV_MISSION_ACCEPTED:
                    self.upload = None
                    self.rejections.append(why)
                    return [mavlink.MAVLink_mission_ack_message(*src, result, mtype)]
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
        if mtype == mavlink.MAV_MISSION_TYPE_FENCE:
            self.fence_changed = True
        if mtype == 0:
            self.finished = False
            self._jumps.clear()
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

        for _ in range(2 * len(self.items) + 2):
            if self.current >= len(self.items):
                self.finished = True
                return None
            item = self.items[self.current]
            c = item.command
            if c == DO_CHANGE_SPEED:
                if math.isfinite(item.param2) and item.param2 > 0:
                    ap._cruise = item.param2
                self._advance()
                continue
            if c == DO_JUMP:
                target, repeats = int(item.param1), int(item.param2) if math.isfinite(item.param2) else 0
                done = self._jumps.get(self.current, 0)
                if 0 <= target < len(self.items) and (repeats < 0 or done < repeats):
                    self._jumps[self.current] = done + 1
                    self.reached.append(self.current)
                    self.current = target
                    self._target = None
                    self._hold_until = None
                    self.changed = True
                else:
                    self._advance()
                continue
            if c == DO_SET_HOME:
                if item.param1 > 0.5 or item.frame == mavlink.MAV_FRAME_MISSION:
                    ap.home = p.copy()
                    ap.home_changed = True
                self._advance()
                continue
            if c in (NAV_DELAY, CONDITION_DELAY):
                if self._hold_until is None:
                    self._hold_until = ap.t + (item.param1 if math.isfinite(item.param1) and item.param1 > 0 else 0.0)
                if ap.t >= self._hold_until:
                    self._advance()
                    continue
                if self._target is None:
                    self._target = p.copy()
                return TrajectorySetpoint(position=tuple(self._target), yaw=ap._hold_yaw)
            if c == NAV_RTL:
                ap._enter_mode(FlightMode.RTL)
                self._advance()
                return ap._rtl_setpoint(p, ap.params.get("MPC_Z_V_AUTO_UP"), ap.params.get("MPC_Z_V_AUTO_DN"))
            if c not in FLOWN_NAV:
                # Camera, gimbal, ROI, payload items: accepted, nothing to fly.
                self._advance()
                continue
            if self._target is None:
                self._target = self._position(ap, item, p)
            target = self._target
            if c in (NAV_LAND, NAV_VTOL_LAND):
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
            takeoff = c in (NAV_TAKEOFF, NAV_VTOL_TAKEOFF)
            if takeoff or c == NAV_LOITER_TO_ALT:
                target = np.array([p[0], p[1], target[2]]) if item.x == 0 and item.y == 0 else target
            acc = item.param2 if c == NAV_WAYPOINT and item.param2 > 0 else ap.params.get("NAV_ACC_RAD")
            alt_ok = abs(p[2] - target[2]) <= ap.params.get("NAV_MC_ALT_RAD")
            reached = float(np.hypot(*(p[:2] - target[:2]))) <= acc and alt_ok
            if takeoff:
                reached = alt_ok
            self.last_target = np.array(target, dtype=float)
            if reached and c != NAV_LOITER_UNLIM:
                hold = item.param1 if c in (NAV_WAYPOINT, NAV_LOITER_TIME) else 0.0
                if self._hold_until is None:
                    self._hold_until = ap.t + (hold if math.isfinite(hold) and hold > 0 else 0.0)
                if ap.t >= self._hold_until:
                    self._advance()
                    continue
            yaw = math.radians(item.param4) if c == NAV_WAYPOINT and math.isfinite(item.param4) else ap._hold_yaw
            return TrajectorySetpoint(position=tuple(target), yaw=yaw)
        return None

    def positions(self, ap: Autopilot) -> list[tuple[int, np.ndarray]]:
        """(seq, local NED target) of every item with a position to fly to (for feasibility checks)."""
        out = []
        for item in self.items:
            here = item.x == 0 and item.y == 0 and item.frame != mavlink.MAV_FRAME_LOCAL_NED
            if item.command in FLOWN_NAV and not here:
                out.append((item.seq, self._position(ap, item, ap.home)))
        return out

    def rally_points(self, ap: Autopilot) -> list[np.ndarray]:
        """Local NED of the rally points (RTL destinations besides home)."""
        return [self._position(ap, it, ap.home) for it in self.lists[mavlink.MAV_MISSION_TYPE_RALLY]]

    def _advance(self) -> None:
        self.reached.append(self.current)
        self.current += 1
        self._target = None
        self._hold_until = None
        self.changed = True
