"""Messages PX4 handles outside the command protocol: SET_MODE, MANUAL_CONTROL and the log-download protocol.

SET_MODE (11) is what MAVROS's ``set_mode`` service sends. PX4's mavlink receiver turns it into a DO_SET_MODE
vehicle command (param1 = base_mode, param2 = main mode, param3 = sub mode of the custom_mode union) that the
commander answers with a COMMAND_ACK for command 176, exactly as if DO_SET_MODE had been sent.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from sim.autopilot import commands
from sim.autopilot.transport import mavlink

if TYPE_CHECKING:
    from sim.autopilot.server import Server
    from sim.autopilot.transport import Received

M = mavlink
NAN = math.nan


def set_mode_command(msg: M.MAVLink_message) -> commands.Command:
    """The DO_SET_MODE a SET_MODE message stands for (PX4's ``handle_message_set_mode``)."""
    custom = int(msg.custom_mode) & 0xFFFFFFFF
    main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
    return commands.Command(
        M.MAV_CMD_DO_SET_MODE, (float(msg.base_mode), float(main), float(sub), NAN, NAN, NAN, NAN), 0, False
    )


def _set_mode(server: Server, rec: Received) -> list[M.MAVLink_message]:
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


HANDLERS = {
    M.MAVLINK_MSG_ID_SET_MODE: _set_mode,
}
MESSAGE_IDS = frozenset(HANDLERS)


def handle(server: Server, rec: Received) -> list[M.MAVLink_message]:
    """Replies to one of MESSAGE_IDS (addressed to the sender)."""
    return HANDLERS[rec.msg.get_msgId()](server, rec)
