"""MANUAL_CONTROL as PX4 takes it from a joystick over MAVLink, and the POSCTL / ALTCTL flight tasks it drives.

Sticks: x pitch (forward +), y roll (right +), r yaw, each in [-1000, 1000]; z throttle in [0, 1000] with 500 =
centre (PX4's convention for MAVLink joysticks). Each stick gets MPC_HOLD_DZ deadzone and the expo curve of PX4's
``math::expo_deadzone``.
- POSCTL: horizontal velocity = stick * MPC_VEL_MANUAL in the heading frame, vertical velocity from the throttle
  (up to MPC_Z_VEL_MAX_UP / _DN), yaw rate = r * MPC_MAN_Y_MAX; centred sticks hold position and altitude.
- ALTCTL: the roll/pitch sticks tilt the vehicle (up to MPC_MAN_TILT_MAX, as a horizontal acceleration), the
  throttle drives climb rate and a centred throttle holds altitude.
Input older than COM_RC_LOSS_T counts as lost (NAV_RCL_ACT in the manual modes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.autopilot.px4_control import G, TrajectorySetpoint


def expo_deadzone(value: float, expo: float, dz: float) -> float:
    """PX4's math::expo_deadzone on [-1, 1]."""
    v = max(-1.0, min(1.0, value))
    dz = max(0.0, min(0.99, dz))
    dead = (v - math.copysign(dz, v)) / (1.0 - dz) if abs(v) > dz else 0.0
    e = max(0.0, min(1.0, expo))
    return (1.0 - e) * dead + e * dead * dead * dead


@dataclass
class ManualInput:
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0  # [-1, 1], + up
    r: float = 0.0
    t: float = -math.inf

    def update(self, x: float, y: float, z: float, r: float, t: float) -> None:
        self.x = max(-1.0, min(1.0, x / 1000.0))
        self.y = max(-1.0, min(1.0, y / 1000.0))
        self.z = max(-1.0, min(1.0, (z - 500.0) / 500.0))
        self.r = max(-1.0, min(1.0, r / 1000.0))
        self.t = t

    def fresh(self, t: float, timeout: float) -> bool:
        return t - self.t <= timeout


@dataclass
class ManualTask:
    """Position/altitude locks of PX4's FlightTaskManualPosition / ManualAltitude."""

    lock_xy: np.ndarray | None = None
    lock_z: float | None = None
    yaw: float = 0.0

    def reset(self, p: np.ndarray, yaw: float) -> None:
        self.lock_xy = p[:2].copy()
        self.lock_z = float(p[2])
        self.yaw = yaw

    def setpoint(self, sticks: ManualInput, params, p: np.ndarray, dt: float, position: bool) -> TrajectorySetpoint:  # noqa: ANN001
        g = params.get
        dz = g("MPC_HOLD_DZ")
        sx = expo_deadzone(sticks.x, g("MPC_XY_MAN_EXPO"), dz)
        sy = expo_deadzone(sticks.y, g("MPC_XY_MAN_EXPO"), dz)
        sz = expo_deadzone(sticks.z, g("MPC_Z_MAN_EXPO"), dz)
        sr = expo_deadzone(sticks.r, 0.0, dz)
        yaw_rate = sr * math.radians(g("MPC_MAN_Y_MAX"))
        self.yaw = math.atan2(math.sin(self.yaw + yaw_rate * dt), math.cos(self.yaw + yaw_rate * dt))
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        # Vertical: throttle -> climb rate, centred -> hold the altitude where the stick was released.
        if sz != 0.0:
            vz = -sz * (g("MPC_Z_VEL_MAX_UP") if sz > 0 else g("MPC_Z_VEL_MAX_DN"))
            self.lock_z = None
            pz = math.nan
        else:
            vz = math.nan
            if self.lock_z is None:
                self.lock_z = float(p[2])
            pz = self.lock_z
        if position:
            if sx != 0.0 or sy != 0.0:
                vmax = g("MPC_VEL_MANUAL")
                vn, ve = vmax * (c * sx - s * sy), vmax * (s * sx + c * sy)
                self.lock_xy = None
                return TrajectorySetpoint(position=(math.nan, math.nan, pz), velocity=(vn, ve, vz), yaw=self.yaw,
                                          yaw_rate=yaw_rate)
            if self.lock_xy is None:
                self.lock_xy = p[:2].copy()
            return TrajectorySetpoint(position=(self.lock_xy[0], self.lock_xy[1], pz),
                                      velocity=(math.nan, math.nan, vz), yaw=self.yaw, yaw_rate=yaw_rate)
        # ALTCTL: sticks tilt (horizontal acceleration), no horizontal position or velocity control.
        a = G * math.tan(math.radians(g("MPC_MAN_TILT_MAX")))
        an, ae = a * (c * sx - s * sy), a * (s * sx + c * sy)
        return TrajectorySetpoint(position=(math.nan, math.nan, pz), velocity=(math.nan, math.nan, vz),
                                  acceleration=(an, ae, math.nan), yaw=self.yaw, yaw_rate=yaw_rate)
