"""Quadrotor physics: rigid body with rotor lag, drag, wind, ground contact, sensors and collision checks."""

from sim.physics.collision import CollisionEvent, CollisionKind, CollisionMonitor
from sim.physics.mixer import Mixer
from sim.physics.quadrotor import Quadrotor, QuadState, Touchdown
from sim.physics.sensors import Measurement

__all__ = [
    "CollisionEvent", "CollisionKind", "CollisionMonitor", "Measurement", "Mixer", "QuadState", "Quadrotor",
    "Touchdown",
]
