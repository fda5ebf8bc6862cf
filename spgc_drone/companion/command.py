"""Commands to the autopilot (MAVSDK's Action plugin): COMMAND_LONG with retry pacing, and their ACKs.

Each phase of the flight resends its command every ``retry`` seconds of sim time until the vehicle's state
shows it took effect; the ACK's result (``MavResult``) tells a refusal from a command still in flight.
"""

from __future__ import annotations

import math

from spgc_drone.companion.link import MavlinkLink, mavlink
from spgc_drone.companion.px4 import FlightMode, MavResult
from spgc_drone.companion.telemetry import VehicleStatus

PX4_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
AUTOPILOT_COMPONENT = 1


class Command:
    """Sends COMMAND_LONG to the autopilot and reads back its COMMAND_ACK results from ``status``."""

    def __init__(self, link: MavlinkLink, status: VehicleStatus, retry: float) -> None:
        self.link = link
        self.status = status
        self.retry = retry
        self.last_sent = -1e9

    def send(self, t: float, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.link.send(self.link.mav.command_long_encode(self.link.target_system, AUTOPILOT_COMPONENT, command, 0,
                                                         *p))
        self.last_sent = t

    def due(self, t: float) -> bool:
        """Whether a command may go (again): ``retry`` s since the last one."""
        return t - self.last_sent >= self.retry

    def reset(self) -> None:
        """A new phase sends its first command at once."""
        self.last_sent = -1e9

    def result(self, command: int) -> MavResult | int | None:
        """The last ACK's result for ``command`` (consumed), or None if none came since."""
        return self.status.acks.pop(command, None)

    def arm(self, t: float) -> None:
        self.send(t, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def disarm(self, t: float) -> None:
        self.send(t, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)

    def set_mode(self, t: float, mode: FlightMode) -> None:
        main, sub = mode.main_sub
        self.send(t, mavlink.MAV_CMD_DO_SET_MODE, PX4_CUSTOM_MODE_ENABLED, int(main), int(sub))

    def land(self, t: float) -> None:
        """The autopilot's own landing where it stands (NaN: current position and yaw)."""
        self.send(t, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)

    def request_message(self, t: float, message_id: int) -> None:
        self.send(t, mavlink.MAV_CMD_REQUEST_MESSAGE, message_id)


def refused(result: MavResult | int | None) -> bool:
    """An ACK that says no for good (not none yet, not accepted, not 'try again')."""
    return result not in (None, MavResult.ACCEPTED, MavResult.TEMPORARILY_REJECTED, MavResult.IN_PROGRESS)
