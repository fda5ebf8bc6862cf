"""COMMAND_LONG / COMMAND_INT: the commands PX4 answers, with PX4's ACK results and NaN-safe params.

Unset params arrive as NaN (MAVSDK's convention for PX4); nothing here converts a param to int without a
finiteness check. Unknown commands get UNSUPPORTED. The ACK goes back to the sender (target = its ids).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sim.autopilot.heartbeat_modes import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, FlightMode
from sim.autopilot.telemetry import REQUESTABLE
from sim.autopilot.transport import mavlink

if TYPE_CHECKING:
    from sim.autopilot.core import Autopilot

M = mavlink
ACCEPTED = M.MAV_RESULT_ACCEPTED
DENIED = M.MAV_RESULT_DENIED
TEMPORARILY_REJECTED = M.MAV_RESULT_TEMPORARILY_REJECTED
UNSUPPORTED = M.MAV_RESULT_UNSUPPORTED
FAILED = M.MAV_RESULT_FAILED
FORCE_DISARM_MAGIC = 21196


@dataclass(frozen=True)
class Command:
    """One command, LONG or INT, normalised: p5..p7 are floats (x, y scaled 1e-7 for COMMAND_INT globals)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int
    is_int: bool
    x_int: int = 0
    y_int: int = 0


@dataclass
class CommandResult:
    result: int
    text: str = ""
    send_after: list[int] = field(default_factory=list)  # message ids to send after the ACK
    interval_changed: tuple[int, float] | None = None
    interval_query: int | None = None  # GET_MESSAGE_INTERVAL: answer with MESSAGE_INTERVAL for this id


def from_message(msg: mavlink.MAVLink_message) -> Command:
    if msg.get_msgId() == M.MAVLINK_MSG_ID_COMMAND_INT:
        return Command(
            int(msg.command),
            (msg.param1, msg.param2, msg.param3, msg.param4, msg.x * 1e-7, msg.y * 1e-7, msg.z),
            int(msg.frame),
            True,
            int(msg.x),
            int(msg.y),
        )
    return Command(
        int(msg.command),
        (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7),
        M.MAV_FRAME_GLOBAL,
        False,
    )


def _finite(x: float) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def _int_or(x: float, default: int) -> int:
    return int(x) if _finite(x) and abs(x) < 2**31 else default


def _ok(ok_reason: tuple[bool, str], fail: int = DENIED) -> CommandResult:
    ok, reason = ok_reason
    return CommandResult(ACCEPTED if ok else fail, reason)


def handle(ap: Autopilot, cmd: Command) -> CommandResult:
    """Carry out one command on the vehicle; the result to ACK."""
    handler = _HANDLERS.get(cmd.command)
    if handler is None:
        return CommandResult(UNSUPPORTED, f"command {cmd.command} not supported")
    return handler(ap, cmd)


def _arm_disarm(ap: Autopilot, cmd: Command) -> CommandResult:
    p1, p2 = cmd.params[0], cmd.params[1]
    if not _finite(p1):
        return CommandResult(DENIED, "arm/disarm: param1 not set")
    force = _finite(p2) and int(p2) == FORCE_DISARM_MAGIC
    if p1 > 0.5:
        return _ok(ap.arm())
    return _ok(ap.disarm(force=force, reason="kill switch" if force else "external command"))


def _takeoff(ap: Autopilot, cmd: Command) -> CommandResult:
    # In the air PX4 accepts it: Takeoff climbs to the takeoff altitude (or stays, if already higher).
    if ap.terminated:
        return CommandResult(DENIED, "takeoff denied: flight termination active")
    lat, lon, alt = cmd.params[4], cmd.params[5], cmd.params[6]
    if not (_finite(lat) and _finite(lon)) or (lat == 0 and lon == 0):
        lat = lon = math.nan
    ap.takeoff(alt if _finite(alt) else math.nan, lat, lon)
    return CommandResult(ACCEPTED)


def _land(ap: Autopilot, cmd: Command) -> CommandResult:
    return _ok(ap.set_mode(FlightMode.LAND))


def _rtl(ap: Autopilot, cmd: Command) -> CommandResult:
    return _ok(ap.set_mode(FlightMode.RTL))


def _loiter(ap: Autopilot, cmd: Command) -> CommandResult:
    return _ok(ap.set_mode(FlightMode.HOLD))


def _mission_start(ap: Autopilot, cmd: Command) -> CommandResult:
    return _ok(ap.set_mode(FlightMode.MISSION))


def _set_mode(ap: Autopilot, cmd: Command) -> CommandResult:
    base, main, sub = cmd.params[0], cmd.params[1], cmd.params[2]
    if not (_finite(base) and _finite(main)):
        return CommandResult(DENIED, "set mode: base/main mode not set")
    if not int(base) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return CommandResult(UNSUPPORTED, "set mode: only custom (PX4) modes")
    mode = FlightMode.from_px4(int(main), _int_or(sub, 0))
    if mode is None:
        return CommandResult(UNSUPPORTED, f"mode {int(main)}/{_int_or(sub, 0)} not supported")
    return _ok(ap.set_mode(mode), fail=TEMPORARILY_REJECTED)


def _reposition(ap: Autopilot, cmd: Command) -> CommandResult:
    speed, flags, _, yaw, lat, lon, alt = cmd.params
    if not ap.armed or not ap.in_air():
        return CommandResult(DENIED, "reposition denied: not flying")
    if not (_int_or(flags, 0) & 1) and ap.mode is not FlightMode.HOLD:
        return CommandResult(DENIED, "reposition needs CHANGE_MODE or Hold")
    origin = ap.config.origin
    target = np.full(3, math.nan)
    has_xy = _finite(lat) and _finite(lon) and (cmd.x_int != 0 or cmd.y_int != 0 or not cmd.is_int)
    if has_xy and (lat != 0 or lon != 0):
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            return CommandResult(DENIED, "reposition: lat/lon out of range")
        target[:2] = origin.to_local(lat, lon, 0.0)[:2]
    if _finite(alt):
        if cmd.frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            target[2] = ap.home[2] - alt
        else:
            target[2] = origin.to_local(origin.lat_deg, origin.lon_deg, alt)[2]
    if np.any(np.abs(np.nan_to_num(target - ap.quad.state.p)) > 10_000.0):
        return CommandResult(DENIED, "reposition target too far")
    ap.reposition(target, yaw if _finite(yaw) else math.nan, speed if _finite(speed) else math.nan)
    return CommandResult(ACCEPTED)


def _change_speed(ap: Autopilot, cmd: Command) -> CommandResult:
    speed = cmd.params[1]
    if _finite(speed) and 0 < speed <= 20:
        ap.set_cruise(float(speed))
        return CommandResult(ACCEPTED)
    if _finite(speed) and speed == -1:
        return CommandResult(ACCEPTED)
    return CommandResult(DENIED, "change speed: speed out of range")


def _set_message_interval(ap: Autopilot, cmd: Command) -> CommandResult:
    mid, interval = cmd.params[0], cmd.params[1]
    if not (_finite(mid) and _finite(interval)):
        return CommandResult(FAILED, "message interval: params not set")
    cap = ap.params.get("SIM_MAX_STREAM_HZ")
    if interval > 0 and cap > 0:  # accepted, as PX4 does, and streamed at what the link allows
        interval = max(float(interval), 1e6 / cap)
    return CommandResult(ACCEPTED, interval_changed=(int(mid), float(interval)))


def _request_message(ap: Autopilot, cmd: Command) -> CommandResult:
    mid = cmd.params[0]
    if not _finite(mid) or int(mid) not in REQUESTABLE:
        return CommandResult(DENIED, "requested message not available")
    return CommandResult(ACCEPTED, send_after=[int(mid)])


def _request_capabilities(ap: Autopilot, cmd: Command) -> CommandResult:
    return CommandResult(ACCEPTED, send_after=[M.MAVLINK_MSG_ID_AUTOPILOT_VERSION])


def _termination(ap: Autopilot, cmd: Command) -> CommandResult:
    if _finite(cmd.params[0]) and cmd.params[0] > 0.5:
        ap.terminate()
    return CommandResult(ACCEPTED)


def _set_home(ap: Autopilot, cmd: Command) -> CommandResult:
    use_current, lat, lon, alt = cmd.params[0], cmd.params[4], cmd.params[5], cmd.params[6]
    if _finite(use_current) and use_current > 0.5:
        ap.home = ap.quad.state.p.copy()
    elif _finite(lat) and _finite(lon) and _finite(alt) and -90 <= lat <= 90 and -180 <= lon <= 180:
        ap.home = ap.config.origin.to_local(lat, lon, alt)
    else:
        return CommandResult(DENIED, "set home: position not set")
    ap.home_changed = True
    return CommandResult(ACCEPTED)


def _orbit(ap: Autopilot, cmd: Command) -> CommandResult:
    from sim.autopilot.orbit import Orbit

    radius, speed, yaw_beh, _, lat, lon, alt = cmd.params
    if not (ap.armed and ap.in_air()):
        return CommandResult(TEMPORARILY_REJECTED, "Orbit denied: not flying")
    if not ap.position_valid():
        return CommandResult(DENIED, "Orbit denied: no position")
    if not _finite(radius) or radius == 0:
        radius = 1.0
    p = ap.meas.p
    center = p[:2].copy()
    has_xy = _finite(lat) and _finite(lon) and (cmd.x_int != 0 or cmd.y_int != 0 or not cmd.is_int)
    if has_xy and (lat != 0 or lon != 0):
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            return CommandResult(DENIED, "Orbit: lat/lon out of range")
        center = ap.config.origin.to_local(lat, lon, 0.0)[:2]
    if not _finite(alt):
        z = float(p[2])
    elif cmd.frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        z = float(ap.home[2] - alt)
    else:
        z = float(ap.config.origin.to_local(ap.config.origin.lat_deg, ap.config.origin.lon_deg, alt)[2])
    if float(np.hypot(*(center - p[:2]))) > 10_000.0:
        return CommandResult(DENIED, "Orbit centre too far")
    g = ap.params.get
    orbit = Orbit.limited(
        center, radius, speed if _finite(speed) else math.nan, z, _int_or(yaw_beh, 0), ap.hold_yaw,
        g("MC_ORBIT_RAD_MAX"), g("MPC_XY_VEL_MAX"), g("MPC_ACC_HOR"),
    )
    ap.start_orbit(orbit)
    return CommandResult(ACCEPTED)


def _pause_continue(ap: Autopilot, cmd: Command) -> CommandResult:
    p1 = cmd.params[0]
    if not _finite(p1):
        return CommandResult(DENIED, "pause/continue: param1 not set")
    return _ok(ap.pause() if p1 < 0.5 else ap.resume())


def _inject_failure(ap: Autopilot, cmd: Command) -> CommandResult:
    from sim.autopilot.core import Severity

    if int(ap.params.get("SYS_FAILURE_EN")) != 1:
        return CommandResult(DENIED, "Failure injection disabled (SYS_FAILURE_EN)")
    unit, ftype, instance = (_int_or(cmd.params[i], -1) for i in range(3))
    if unit < 0 or ftype < 0:
        return CommandResult(DENIED, "inject failure: unit/type not set")
    ok, text = ap.failures.inject(unit, ftype, max(instance, 0), ap.meas)
    if not ok:
        return CommandResult(UNSUPPORTED, text)
    ap.event(Severity.CRITICAL, f"Failure injected: {text}")
    return CommandResult(ACCEPTED)


def _motor_test(ap: Autopilot, cmd: Command) -> CommandResult:
    motor, thr_type, value, timeout = cmd.params[0], cmd.params[1], cmd.params[2], cmd.params[3]
    if int(ap.params.get("COM_MOT_TEST_EN")) != 1:
        return CommandResult(DENIED, "Motor test disabled (COM_MOT_TEST_EN)")
    if ap.armed:
        return CommandResult(DENIED, "Motor test denied: vehicle armed")
    index = _int_or(motor, 0)
    if not 1 <= index <= 4:
        return CommandResult(DENIED, f"Motor test: motor {index} does not exist")
    if _int_or(thr_type, -1) != M.MOTOR_TEST_THROTTLE_PERCENT or not _finite(value) or not 0 <= value <= 100:
        return CommandResult(UNSUPPORTED, "Motor test: only throttle in percent (0-100)")
    duration = min(max(timeout, 0.0), 3.0) if _finite(timeout) else 1.0  # PX4 caps a test at 3 s
    ap.motor_test = (index - 1, value / 100.0, ap.t + duration) if value > 0 else None
    return CommandResult(ACCEPTED)


def _set_actuator(ap: Autopilot, cmd: Command) -> CommandResult:
    # PX4: values of "Offboard Actuator Set 1..6" outputs; this quad has no outputs mapped to them.
    index = _int_or(cmd.params[6], 0)
    if index != 0:
        return CommandResult(DENIED, "set actuator: only index 0 (actuator sets 1-6)")
    for i, v in enumerate(cmd.params[:6]):
        if _finite(v):
            if not -1.0 <= v <= 1.0:
                return CommandResult(DENIED, "set actuator: values must be in [-1, 1]")
            ap.actuator_set[i] = float(v)
    return CommandResult(ACCEPTED)


def _get_message_interval(ap: Autopilot, cmd: Command) -> CommandResult:
    mid = cmd.params[0]
    if not _finite(mid) or not 0 <= mid < 2**24:
        return CommandResult(DENIED, "get message interval: message id not set")
    return CommandResult(ACCEPTED, interval_query=int(mid))


def _get_home_position(ap: Autopilot, cmd: Command) -> CommandResult:
    return CommandResult(ACCEPTED, send_after=[M.MAVLINK_MSG_ID_HOME_POSITION])


_HANDLERS = {
    M.MAV_CMD_DO_ORBIT: _orbit,
    M.MAV_CMD_DO_PAUSE_CONTINUE: _pause_continue,
    M.MAV_CMD_INJECT_FAILURE: _inject_failure,
    M.MAV_CMD_DO_MOTOR_TEST: _motor_test,
    M.MAV_CMD_DO_SET_ACTUATOR: _set_actuator,
    M.MAV_CMD_GET_MESSAGE_INTERVAL: _get_message_interval,
    M.MAV_CMD_GET_HOME_POSITION: _get_home_position,
    M.MAV_CMD_COMPONENT_ARM_DISARM: _arm_disarm,
    M.MAV_CMD_NAV_TAKEOFF: _takeoff,
    M.MAV_CMD_NAV_LAND: _land,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: _rtl,
    M.MAV_CMD_NAV_LOITER_UNLIM: _loiter,
    M.MAV_CMD_MISSION_START: _mission_start,
    M.MAV_CMD_DO_SET_MODE: _set_mode,
    M.MAV_CMD_DO_REPOSITION: _reposition,
    M.MAV_CMD_DO_CHANGE_SPEED: _change_speed,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
    M.MAV_CMD_REQUEST_MESSAGE: _request_message,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _request_capabilities,
    M.MAV_CMD_DO_FLIGHTTERMINATION: _termination,
    M.MAV_CMD_DO_SET_HOME: _set_home,
}
