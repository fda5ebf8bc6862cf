"""Messages PX4 handles outside the command protocol: SET_MODE, MANUAL_CONTROL, GCS heartbeats, log download.

SET_MODE (11) is what MAVROS's ``set_mode`` service sends. PX4's mavlink receiver turns it into a DO_SET_MODE
vehicle command (param1 = base_mode, param2 = main mode, param3 = sub mode of the custom_mode union) that the
commander answers with a COMMAND_ACK for command 176, exactly as if DO_SET_MODE had been sent.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol

from sim.autopilot import commands
from sim.autopilot.transport import mavlink

if TYPE_CHECKING:
    from sim.autopilot.core import Autopilot
    from sim.autopilot.logs import LogServer
    from sim.autopilot.telemetry import Streams
    from sim.autopilot.transport import Received

M = mavlink
NAN = math.nan


class Server(Protocol):
    """What these handlers use of the server loop: its autopilot, its stream table and its log server."""

    @property
    def ap(self) -> Autopilot: ...
    @property
    def streams(self) -> Streams: ...
    @property
    def logs(self) -> LogServer: ...


def set_mode_command(msg: mavlink.MAVLink_message) -> commands.Command:
    """The DO_SET_MODE a SET_MODE message stands for (PX4's ``handle_message_set_mode``)."""
    custom = int(msg.custom_mode) & 0xFFFFFFFF
    main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
    return commands.Command(
        M.MAV_CMD_DO_SET_MODE, (float(msg.base_mode), float(main), float(sub), NAN, NAN, NAN, NAN), 0, False
    )


def _set_mode(server: Server, rec: Received) -> list[mavlink.MAVLink_message]:
    from sim.autopilot.core import Severity

    msg = rec.msg
    res = commands.handle(server.ap, set_mode_command(msg))
    if res.result != commands.ACCEPTED and res.text:
        server.ap.event(Severity.WARNING, res.text)
    return [
        M.MAVLink_command_ack_message(
            M.MAV_CMD_DO_SET_MODE, res.result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
    ]


def message_interval(server: Server, mid: int) -> mavlink.MAVLink_message:
    """MESSAGE_INTERVAL for GET_MESSAGE_INTERVAL: the interval in us, -1 if not streamed, 0 if unknown."""
    from sim.autopilot import telemetry

    iv = server.streams.intervals_us.get(mid)
    if iv is None:
        iv = -1 if mid in telemetry.BUILDERS or mid == M.MAVLINK_MSG_ID_SYSTEM_TIME else 0
    elif iv == 0:
        iv = int(round(server.ap.dt * 1e6))  # lockstep: every physics step
    return M.MAVLink_message_interval_message(mid, int(iv))


def _manual_control(server: Server, rec: Received) -> list[mavlink.MAVLink_message]:
    """MANUAL_CONTROL from a MAVLink joystick (COM_RC_IN_MODE 1-3): sticks for POSCTL / ALTCTL."""
    msg = rec.msg
    values = (msg.x, msg.y, msg.z, msg.r)
    if all(math.isfinite(v) for v in values) and int(server.ap.params.get("COM_RC_IN_MODE")) not in (0, 4):
        x, y, z, r = (float(v) for v in values)
        server.ap.manual.update(x, y, z, r, server.ap.t)
    return []


def _heartbeat(server: Server, rec: Received) -> list[mavlink.MAVLink_message]:
    """A ground station's heartbeat keeps the data link alive (NAV_DLL_ACT acts after COM_DL_LOSS_T without)."""
    if rec.msg.type == M.MAV_TYPE_GCS:
        server.ap.gcs_heartbeat()
    return []


HANDLERS = {
    M.MAVLINK_MSG_ID_SET_MODE: _set_mode,
    M.MAVLINK_MSG_ID_MANUAL_CONTROL: _manual_control,
    M.MAVLINK_MSG_ID_HEARTBEAT: _heartbeat,
    M.MAVLINK_MSG_ID_LOG_REQUEST_LIST: lambda server, rec: server.logs.handle(rec),
    M.MAVLINK_MSG_ID_LOG_REQUEST_DATA: lambda server, rec: server.logs.handle(rec),
    M.MAVLINK_MSG_ID_LOG_REQUEST_END: lambda server, rec: server.logs.handle(rec),
}
MESSAGE_IDS = frozenset(HANDLERS)


def handle(server: Server, rec: Received) -> list[mavlink.MAVLink_message]:
    """Replies to one of MESSAGE_IDS (addressed to the sender)."""
    return HANDLERS[rec.msg.get_msgId()](server, rec)
