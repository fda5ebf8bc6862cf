"""Planning level of SP-PGC: world geometry, the certified tube planner and the safety certificate.

Pure numpy/scipy; imports neither MAVLink, nor the simulator, nor the logger.
"""

from spgc_drone.planning.bezier import PiecewiseBezier
from spgc_drone.planning.certificate import Certificate, certify
from spgc_drone.planning.minsnap import Limits
from spgc_drone.planning.planner import (
    Plan,
    PlanError,
    PlanFailure,
    PlannerSettings,
    PlanTimings,
    check,
    plan,
    plan_mission,
)
from spgc_drone.planning.whole_flight import FlightPlan, descent_from, plan_flight, plan_mission_flight
from spgc_drone.planning.world import WALL, Box, Cylinder, Sphere, World, random_world

__all__ = [
    "WALL",
    "Box",
    "Certificate",
    "Cylinder",
    "FlightPlan",
    "Limits",
    "PiecewiseBezier",
    "Plan",
    "PlanError",
    "PlanFailure",
    "PlanTimings",
    "PlannerSettings",
    "Sphere",
    "World",
    "certify",
    "check",
    "descent_from",
    "plan",
    "plan_flight",
    "plan_mission",
    "plan_mission_flight",
    "random_world",
]
