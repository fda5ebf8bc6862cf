"""Autopilot parameters (MAVSDK's Param plugin): PARAM_SET out, PARAM_VALUE back into the vehicle status."""

from __future__ import annotations

from spgc_drone.companion.link import MavlinkLink, mavlink
from spgc_drone.companion.telemetry import VehicleStatus

AUTOPILOT_COMPONENT = 1


class Params:
    """Sets REAL32 parameters and reads the values the autopilot reported."""

    def __init__(self, link: MavlinkLink, status: VehicleStatus) -> None:
        self.link = link
        self.status = status

    def set(self, name: str, value: float) -> None:
        self.link.send(self.link.mav.param_set_encode(self.link.target_system, AUTOPILOT_COMPONENT, name.encode(),
                                                      float(value), mavlink.MAV_PARAM_TYPE_REAL32))

    def get(self, name: str) -> float | None:
        """The last PARAM_VALUE the autopilot sent for ``name`` (None: none yet)."""
        return self.status.params.get(name)
