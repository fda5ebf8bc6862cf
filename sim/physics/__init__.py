"""Quadrotor physics: rigid body with rotor lag, drag, wind, ground contact, sensors and collision checks.

Modules, one responsibility each:
- rigid_body: the step as a pure function on a 17-float state (exact motor lag, Heun rates, quaternion
  exponential, trapezoidal translation; second order, ~5 us per step) and the free-flight acceleration;
- mixer: quad-X allocation with the yaw-first saturation priority;
- wind, disturbances: steady wind and gusts; payload, pushes, mass scaling over time;
- sensors: Measurement and seeded noise; collision: sphere-vs-world contact episodes with lazy exact checks;
- quadrotor: the Quadrotor plant that ties them together (ground contact, landing, crash detection);
- reference: a slow numpy RK4 of the same ODE for tests and the benchmark baseline.

The default vehicle (550 mm class, 1.5 kg, d_q = 0.27 m) and the sources of its figures are in sim.params.
"""

from sim.physics.collision import CollisionEvent, CollisionKind, CollisionMonitor
from sim.physics.mixer import Mixer
from sim.physics.quadrotor import Quadrotor, QuadState, Touchdown
from sim.physics.sensors import Measurement

__all__ = [
    "CollisionEvent", "CollisionKind", "CollisionMonitor", "Measurement", "Mixer", "QuadState", "Quadrotor",
    "Touchdown",
]
