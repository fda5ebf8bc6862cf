"""Mission files: versioned YAML (schema in missions/README.md) -> validated, NED-converted Mission.

    from spgc_drone.mission import load_mission, MissionError
    mission = load_mission("missions/paper_world_1.yaml")

``from_node(cls, node, source)`` maps a YAML node onto a frozen dataclass with line-numbered errors; the
arm module uses it on ``mission.arm``.
"""

from spgc_drone.mission.loader import enu_to_ned, load_mission, mission_from_text
from spgc_drone.mission.nodes import MissionError, child, from_node, line_of
from spgc_drone.mission.schema import (
    SCHEMA_VERSION,
    Connection,
    ForestGenerator,
    Frame,
    LoggingSettings,
    Mission,
    MissionKind,
)

__all__ = [
    "SCHEMA_VERSION",
    "Connection",
    "ForestGenerator",
    "Frame",
    "LoggingSettings",
    "Mission",
    "MissionError",
    "MissionKind",
    "child",
    "enu_to_ned",
    "from_node",
    "line_of",
    "load_mission",
    "mission_from_text",
]
