"""Offboard control (MAVSDK's Offboard plugin): one setpoint per measurement, in the flight's control mode.

torque: SP-PGC + INDI here, SET_ACTUATOR_CONTROL_TARGET; attitude: SP-PGC here, SET_ATTITUDE_TARGET; baseline
(or no controller): the reference as SET_POSITION_TARGET_LOCAL_NED for the autopilot's own cascade. This is the
1 kHz hot path: one controller update and one encode per call.
"""

from __future__ import annotations

from spgc_drone.companion import setpoints
from spgc_drone.companion.link import MavlinkLink
from spgc_drone.control.config import ControlMode
from spgc_drone.control.quad import Reference, VehicleMeasurement


class Offboard:
    """Computes and sends this sample's setpoint; returns the controller's step (None in baseline)."""

    def __init__(self, link: MavlinkLink, mode: ControlMode, controller) -> None:
        self.link = link
        self.controller = controller
        self.mode = ControlMode.BASELINE if controller is None else mode
        self._mav = link.mav

    def send(self, t: float, meas: VehicleMeasurement, ref: Reference):
        mode = self.mode
        if mode is ControlMode.BASELINE:
            self.link.send(setpoints.position_target(self._mav, t, ref))
            return None
        step = self.controller.update(meas, ref)
        if mode is ControlMode.TORQUE:
            self.link.send_values(setpoints.ACTUATOR_TARGET, setpoints.actuator_target_values(t, step))
        else:
            scale = self.controller.allocation.thrust_scale
            self.link.send(setpoints.attitude_target(self._mav, t, step, scale))
        return step
