"""Hidden plant changes and external wrenches over time: payload, pushes, mass and inertia scaling.

The controller sees none of this. A payload is a point mass attached at the centre of mass at t_attach
(inertia unchanged). A push adds a force (world NED, N) and a torque (body FRD, N m) over
[t_start, t_start + duration).
"""

from __future__ import annotations

from sim.params import Disturbances, QuadParams


class Schedule:
    """True mass and external wrench at time t, from the vehicle and its disturbance settings."""

    def __init__(self, vehicle: QuadParams, dist: Disturbances) -> None:
        if dist.mass_scale <= 0.0 or dist.inertia_scale <= 0.0:
            raise ValueError(
                f"Disturbances.mass_scale and inertia_scale must be > 0, got {dist.mass_scale}, "
                f"{dist.inertia_scale}"
            )
        self.base_mass = vehicle.mass * dist.mass_scale
        self.payload = dist.payload
        if self.payload is not None and self.payload.mass < 0.0:
            raise ValueError(f"Payload.mass must be >= 0, got {self.payload.mass}")
        self._pushes = []
        for p in dist.pushes:
            if p.duration < 0.0:
                raise ValueError(f"Push.duration must be >= 0, got {p.duration}")
            self._pushes.append(
                (float(p.t_start), float(p.t_start + p.duration), tuple(map(float, p.force)),
                 tuple(map(float, p.torque)))
            )
        self.has_pushes = bool(self._pushes)

    def mass(self, t: float) -> float:
        """True mass (kg) at time t, payload included once attached."""
        if self.payload is not None and t >= self.payload.t_attach:
            return self.base_mass + self.payload.mass
        return self.base_mass

    def push(self, t: float) -> tuple[float, float, float, float, float, float]:
        """(force world NED N (3), torque body FRD N m (3)) of all pushes active at time t."""
        fx = fy = fz = mx = my = mz = 0.0
        for t0, t1, (ax, ay, az), (bx, by, bz) in self._pushes:
            if t0 <= t < t1:
                fx += ax
                fy += ay
                fz += az
                mx += bx
                my += by
                mz += bz
        return fx, fy, fz, mx, my, mz
