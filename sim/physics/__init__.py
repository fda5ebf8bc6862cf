"""Quadrotor physics: rigid body with rotor lag, drag, wind, ground contact, sensors and collision checks."""

from sim.physics.collision import CollisionEvent, CollisionMonitor
from sim.physics.mixer import Mixer
from sim.physics.quadrotor import QuadState, Quadrotor, Touchdown
from sim.physics.sensors import Measurement

__all__ = ["CollisionEvent", "CollisionMonitor", "Measurement", "Mixer", "QuadState", "Quadrotor", "Touchdown"]
