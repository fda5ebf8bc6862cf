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
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from sim.autopilot import geofence
from sim.autopilot.geo import GeoOrigin
from sim.autopilot.heartbeat_modes import FlightMode
from sim.autopilot.px4_control import TrajectorySetpoint
from sim.autopilot.transport import mavlink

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
class NavContext:
    """What the navigator reads of the vehicle, once per call: sim time, position, home, its frame, hold yaw,
    the land detector and the navigation parameters."""

    t: float
    p: np.ndarray
    home: np.ndarray
    origin: GeoOrigin
    hold_yaw: float
    in_air: bool
    has_flown: bool
    param: Callable[[str], float]


@dataclass(frozen=True)
class NavIntent:
    """What the navigator wants of the vehicle: a setpoint to fly, or a mode to enter (NAV_RTL), plus the
    side effects of the items passed on the way (DO_CHANGE_SPEED, DO_SET_HOME). The autopilot applies it."""

    setpoint: TrajectorySetpoint | None = None
    mode: FlightMode | None = None
    cruise: float | None = None  # new horizontal cruise speed, m/s
    home: np.ndarray | None = None  # new home (local NED)

    @property
    def ended(self) -> bool:
        """No more items to fly: PX4 loiters where the mission ended."""
        return self.setpoint is None and self.mode is None


@dataclass
class _Effects:
    """Side effects gathered while passing items within one call."""

    cruise: float | None = None
    home: np.ndarray | None = None

    def intent(self, want: NavIntent | None) -> NavIntent:
        want = want or NavIntent()
        return replace(want, cruise=self.cruise, home=self.home)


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
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype not in self.lists:
            return [_ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        handler = _PROTOCOL.get(msg.get_msgId())
        # MISSION_ACK from a client closes a download: nothing to do.
        return handler(self, msg, src, mtype, t) if handler is not None else []

    def _on_count(self, msg: mavlink.MAVLink_message, src: tuple[int, int], mtype: int, t: float) -> list:
        count = int(msg.count)
        if count > MAX_ITEMS:
            return [_ack(src, mavlink.MAV_MISSION_NO_SPACE, mtype)]
        if count == 0:
            self._store(mtype, [])
            return [_ack(src, mavlink.MAV_MISSION_ACCEPTED, mtype)]
        self.upload = Upload(src, mtype, count, last_request_t=t)
        return [mavlink.MAVLink_mission_request_int_message(*src, 0, mtype)]

    def _on_item_int(self, msg: mavlink.MAVLink_message, src: tuple[int, int], mtype: int, t: float) -> list:
        up = self.upload
        if up is None or up.peer != src or up.mission_type != mtype:
            return [_ack(src, mavlink.MAV_MISSION_DENIED, mtype)]
        item = item_from_msg(msg)
        if item.seq != len(up.items):
            # A duplicate or out-of-order item: ask again for the one we need.
            return [mavlink.MAVLink_mission_request_int_message(*src, len(up.items), mtype)]
        result = validate_for(mtype, item)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self.upload = None
            return [_ack(src, result, mtype)]
        up.items.append(item)
        up.last_request_t, up.retries = t, 0
        if len(up.items) < up.count:
            return [mavlink.MAVLink_mission_request_int_message(*src, len(up.items), mtype)]
        return [_ack(src, self._finish_upload(up), mtype)]

    def _finish_upload(self, up: Upload) -> int:
        """Store a complete upload (a fence list only if its areas are well formed); the MISSION_ACK result."""
        self.upload = None
        if up.mission_type == mavlink.MAV_MISSION_TYPE_FENCE:
            result, why = geofence.check_items(up.items)
            if result != mavlink.MAV_MISSION_ACCEPTED:
                self.rejections.append(why)
                return result
        self._store(up.mission_type, up.items)
        return mavlink.MAV_MISSION_ACCEPTED

    def _on_item(self, msg: mavlink.MAVLink_message, src: tuple[int, int], mtype: int, t: float) -> list:
        # PX4 wants the INT variant (MAVSDK replies to MISSION_REQUEST with UNSUPPORTED likewise).
        return [_ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]

    def _on_request_list(self, msg: mavlink.MAVLink_message, src: tuple[int, int], mtype: int, t: float) -> list:
        return [mavlink.MAVLink_mission_count_message(*src, len(self.lists[mtype]), mtype)]

    def _on_request(self, msg: mavlink.MAVLink_message, src: tuple[int, int], mtype: int, t: float) -> list:
        seq = int(msg.seq)
        lst = self.lists[mtype]
        if not 0 <= seq < len(lst):
            return [_ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)]
        return [lst[seq].message(*src)]

    def _on_clear_all(self, msg: mavlink.MAVLink_message, src: tuple[int, int], mtype: int, t: float) -> list:
        for k in self.lists if mtype == 255 else (mtype,):
            self._store(k, [])
        return [_ack(src, mavlink.MAV_MISSION_ACCEPTED, mtype)]

    def _on_set_current(self, msg: mavlink.MAVLink_message, src: tuple[int, int], mtype: int, t: float) -> list:
        seq = int(msg.seq)
        if 0 <= seq < len(self.items):
            self.current = seq
            self._target = None
            self._hold_until = None
            self.changed = True
        return []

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

    def resume(self) -> None:
        """Continue at the current item after a pause (its hold time and target start afresh)."""
        self._target = None
        self._hold_until = None

    def setpoint(self, nav: NavContext) -> NavIntent:
        """What the current item asks of the vehicle, advancing through reached items. An intent with neither a
        setpoint nor a mode means the mission has ended."""
        fx = _Effects()
        for _ in range(2 * len(self.items) + 2):
            if self.current >= len(self.items):
                self.finished = True
                return fx.intent(None)
            item = self.items[self.current]
            handler = _HANDLERS.get(item.command, MissionStore._fly if item.command in FLOWN_NAV else _PASS)
            want = handler(self, item, nav if fx.home is None else replace(nav, home=fx.home), fx)
            if want is not None:
                return fx.intent(want)
        return fx.intent(None)

    def positions(self, origin: GeoOrigin, home: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """(seq, local NED target) of every item with a position to fly to (for feasibility checks)."""
        out = []
        for item in self.items:
            here = item.x == 0 and item.y == 0 and item.frame != mavlink.MAV_FRAME_LOCAL_NED
            if item.command in FLOWN_NAV and not here:
                out.append((item.seq, _position(origin, home, item, home)))
        return out

    def rally_points(self, origin: GeoOrigin, home: np.ndarray) -> list[np.ndarray]:
        """Local NED of the rally points (RTL destinations besides home)."""
        return [_position(origin, home, it, home) for it in self.lists[mavlink.MAV_MISSION_TYPE_RALLY]]

    # One handler per kind of item: None when the item is done (the loop goes on to the next one), else what
    # the vehicle is to do now.

    def _pass(self, item: MissionItem, nav: NavContext, fx: _Effects) -> NavIntent | None:
        """Camera, gimbal, ROI, payload items: accepted, nothing to fly."""
        self._advance()
        return None

    def _change_speed(self, item: MissionItem, nav: NavContext, fx: _Effects) -> NavIntent | None:
        if math.isfinite(item.param2) and item.param2 > 0:
            fx.cruise = item.param2
        self._advance()
        return None

    def _jump(self, item: MissionItem, nav: NavContext, fx: _Effects) -> NavIntent | None:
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
        return None

    def _set_home(self, item: MissionItem, nav: NavContext, fx: _Effects) -> NavIntent | None:
        if item.param1 > 0.5 or item.frame == mavlink.MAV_FRAME_MISSION:
            fx.home = nav.p.copy()
        self._advance()
        return None

    def _delay(self, item: MissionItem, nav: NavContext, fx: _Effects) -> NavIntent | None:
        if self._hold_done(nav.t, item.param1):
            self._advance()
            return None
        if self._target is None:
            self._target = nav.p.copy()
        return NavIntent(TrajectorySetpoint(position=tuple(self._target), yaw=nav.hold_yaw))

    def _rtl(self, item: MissionItem, nav: NavContext, fx: _Effects) -> NavIntent | None:
        self._advance()
        return NavIntent(mode=FlightMode.RTL)

    def _land(self, item: MissionItem, nav: NavContext, fx: _Effects) -> NavIntent | None:
        p = nav.p
        if self._target is None:
            self._target = _position(nav.origin, nav.home, item, p)
        target = self._target
        if not nav.in_air and nav.has_flown:
            self._advance()
            return None
        if float(np.hypot(*(p[:2] - target[:2]))) > 0.5:
            return NavIntent(TrajectorySetpoint(position=(target[0], target[1], p[2]), yaw=nav.hold_yaw))
        return NavIntent(TrajectorySetpoint(
            position=(target[0], target[1], math.nan),
            velocity=(math.nan, math.nan, nav.param("MPC_LAND_SPEED")),
            yaw=nav.hold_yaw,
        ))

    def _fly(self, item: MissionItem, nav: NavContext, fx: _Effects) -> NavIntent | None:
        """Waypoints, take-off and loiters: fly to the item's position, hold there for its time, go on."""
        c, p = item.command, nav.p
        if self._target is None:
            self._target = _position(nav.origin, nav.home, item, p)
        target = self._target
        takeoff = c in (NAV_TAKEOFF, NAV_VTOL_TAKEOFF)
        if (takeoff or c == NAV_LOITER_TO_ALT) and item.x == 0 and item.y == 0:
            target = np.array([p[0], p[1], target[2]])
        acc = item.param2 if c == NAV_WAYPOINT and item.param2 > 0 else nav.param("NAV_ACC_RAD")
        alt_ok = abs(p[2] - target[2]) <= nav.param("NAV_MC_ALT_RAD")
        reached = alt_ok if takeoff else float(np.hypot(*(p[:2] - target[:2]))) <= acc and alt_ok
        self.last_target = np.array(target, dtype=float)
        if reached and c != NAV_LOITER_UNLIM:
            hold = item.param1 if c in (NAV_WAYPOINT, NAV_LOITER_TIME) else 0.0
            if self._hold_done(nav.t, hold):
                self._advance()
                return None
        yaw = math.radians(item.param4) if c == NAV_WAYPOINT and math.isfinite(item.param4) else nav.hold_yaw
        return NavIntent(TrajectorySetpoint(position=tuple(target), yaw=yaw))

    def _hold_done(self, t: float, hold: float) -> bool:
        """The item's hold time (from the first call) is over."""
        if self._hold_until is None:
            self._hold_until = t + (hold if math.isfinite(hold) and hold > 0 else 0.0)
        return t >= self._hold_until

    def _advance(self) -> None:
        self.reached.append(self.current)
        self.current += 1
        self._target = None
        self._hold_until = None
        self.changed = True


_HANDLERS = {
    DO_CHANGE_SPEED: MissionStore._change_speed,
    DO_JUMP: MissionStore._jump,
    DO_SET_HOME: MissionStore._set_home,
    NAV_DELAY: MissionStore._delay,
    CONDITION_DELAY: MissionStore._delay,
    NAV_RTL: MissionStore._rtl,
    NAV_LAND: MissionStore._land,
    NAV_VTOL_LAND: MissionStore._land,
}
_PASS = MissionStore._pass
_PROTOCOL = {
    mavlink.MAVLINK_MSG_ID_MISSION_COUNT: MissionStore._on_count,
    mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT: MissionStore._on_item_int,
    mavlink.MAVLINK_MSG_ID_MISSION_ITEM: MissionStore._on_item,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: MissionStore._on_request_list,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT: MissionStore._on_request,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST: MissionStore._on_request,
    mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: MissionStore._on_clear_all,
    mavlink.MAVLINK_MSG_ID_MISSION_SET_CURRENT: MissionStore._on_set_current,
}


def _ack(src: tuple[int, int], result: int, mtype: int) -> mavlink.MAVLink_mission_ack_message:
    return mavlink.MAVLink_mission_ack_message(*src, result, mtype)


def _position(origin: GeoOrigin, home: np.ndarray, item: MissionItem, p: np.ndarray) -> np.ndarray:
    """Local NED of an item's position (x = y = 0: here, horizontally)."""
    if item.frame == mavlink.MAV_FRAME_LOCAL_NED:
        return np.array([item.x * 1e-4, item.y * 1e-4, item.z])
    xy = p[:2] if item.x == 0 and item.y == 0 else origin.to_local(item.x * 1e-7, item.y * 1e-7, 0.0)[:2]
    if item.frame in GLOBAL_REL:
        z = home[2] - item.z
    else:
        z = origin.to_local(origin.lat_deg, origin.lon_deg, item.z)[2]
    return np.array([xy[0], xy[1], z])
