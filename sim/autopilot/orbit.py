"""DO_ORBIT as PX4's Orbit mode (FlightTaskOrbit): circle a centre at a radius, speed and yaw behaviour.

param1 radius (m; > 0 clockwise seen from above, < 0 counter-clockwise; |r| in [1, MC_ORBIT_RAD_MAX]), param2
tangential speed (m/s; NaN: 1 m/s, PX4's default), param3 ORBIT_YAW_BEHAVIOUR (0 front to centre, 1 initial
heading, 2 uncontrolled, 3 front tangent to the circle, 4 RC controlled = uncontrolled here), x/y the centre
(NaN or 0: the current position), z the altitude (NaN: the current one). The speed is limited so that the
centripetal acceleration stays within MPC_ACC_HOR and the speed within MPC_XY_VEL_MAX. The heartbeat shows
PX4's main mode POSCTL with sub mode ORBIT (3, 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.autopilot.px4_control import TrajectorySetpoint

DEFAULT_SPEED = 1.0
MIN_RADIUS = 1.0


@dataclass
class Orbit:
    center: np.ndarray  # (2,) local north, east
    radius: float  # > 0
    speed: float  # signed: + clockwise (north -> east), - counter-clockwise
    z: float  # local NED down
    yaw_behaviour: int = 0
    initial_yaw: float = 0.0

    @classmethod
    def limited(cls, center: np.ndarray, radius: float, speed: float, z: float, yaw_behaviour: int,
                initial_yaw: float, r_max: float, v_max: float, a_max: float) -> Orbit:
        r = min(max(abs(radius), MIN_RADIUS), r_max)
        v = abs(speed) if math.isfinite(speed) and speed != 0 else DEFAULT_SPEED
        v = min(v, v_max, math.sqrt(a_max * r))
        direction = 1.0 if radius >= 0 else -1.0
        return cls(np.asarray(center, dtype=float), r, direction * v, z, yaw_behaviour, initial_yaw)

    def setpoint(self, p: np.ndarray, dt: float) -> TrajectorySetpoint:
        d = p[:2] - self.center
        phi = math.atan2(d[1], d[0]) if float(np.hypot(*d)) > 1e-3 else 0.0
        on_circle = self.center + self.radius * np.array([math.cos(phi), math.sin(phi)])
        tangent = np.array([-math.sin(phi), math.cos(phi)]) * self.speed
        if self.yaw_behaviour == 0:
            yaw = math.atan2(-d[1], -d[0])
        elif self.yaw_behaviour == 1:
            yaw = self.initial_yaw
        elif self.yaw_behaviour == 3:
            yaw = math.atan2(tangent[1], tangent[0])
        else:
            yaw = math.nan
        return TrajectorySetpoint(
            position=(float(on_circle[0]), float(on_circle[1]), self.z),
            velocity=(float(tangent[0]), float(tangent[1]), math.nan),
            yaw=yaw,
        )
