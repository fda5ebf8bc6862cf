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
from spgc_drone.planning.world import WALL, Box, Cylinder, Sphere, World, random_world

__all__ = [
    "WALL",
    "Box",
    "Certificate",
    "Cylinder",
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
    "plan",
    "plan_mission",
    "random_world",
]
