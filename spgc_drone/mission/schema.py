"""The Mission and its small settings sections (schema version 1; reference: missions/README.md)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
import yaml

from sim.params import SimConfig
from spgc_drone.control.config import ControllerConfig
from spgc_drone.planning.minsnap import Limits
from spgc_drone.planning.planner import PlannerSettings
from spgc_drone.planning.world import World

SCHEMA_VERSION = 1


class MissionKind(StrEnum):
    QUADROTOR = "quadrotor"
    ARM = "arm"


class Frame(StrEnum):
    NED = "ned"
    ENU = "enu"
    PLANE = "plane"  # the arm's 2-D working plane (x, y); nothing is converted


@dataclass(frozen=True)
class Connection:
    """Where the companion connects. url None: start the bundled simulator; lockstep: step-locked (None: not
    set: the bundled simulator is step-locked, an autopilot at a url runs in real time)."""

    url: str | None = None
    lockstep: bool | None = None
    telemetry_timeout: float | None = None  # wall s without telemetry before the flight ends (None: per link)
    measurement_timeout: float | None = None  # wall s from the first frame to the first measurement (None: 10)
    control_rate_hz: float | None = None  # real time and a url: the law's rate, asked of the autopilot (None: 250)


@dataclass(frozen=True)
class LoggingSettings:
    dir: str = "logs"


@dataclass(frozen=True)
class ForestGenerator:
    """Seeded random forest (world.random_world). Lengths in metres; box half-sizes in the mission frame."""

    type: str = "forest"
    seed: int | None = None
    n_cylinders: int = 12
    n_boxes: int = 12
    n_spheres: int = 6
    radius: tuple[float, float] = (0.2, 0.6)
    height: tuple[float, float] = (4.0, 6.0)
    box_half_lo: tuple[float, float, float] = (0.3, 0.3, 0.5)
    box_half_hi: tuple[float, float, float] = (1.5, 1.5, 2.5)
    sphere_radius: tuple[float, float] = (0.3, 1.0)
    clearance: float = 1.5


@dataclass(frozen=True, eq=False)
class Mission:
    """A loaded, validated mission. Every vector is already in NED (or the arm plane).

    start/goal (m,), waypoints (K, m), eps_lo/eps_hi (m,) positive (None: an arm mission without
    eps); arm: the raw ``arm`` YAML node (kind arm
    only) for the arm module to read with ``from_node``. lines: dotted key -> 1-based line in ``path``.
    """

    path: str
    text: str
    version: int
    name: str
    kind: MissionKind
    frame: Frame
    seed: int
    world: World | None
    start: np.ndarray | None
    goal: np.ndarray | None
    waypoints: np.ndarray
    eps_lo: np.ndarray | None
    eps_hi: np.ndarray | None
    d_q: float
    limits: Limits
    sim: SimConfig
    controller: ControllerConfig
    connection: Connection
    logging: LoggingSettings
    duration_hold: float
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    description: str = ""
    arm: yaml.Node | None = None
    lines: Mapping[str, int] = field(default_factory=dict)
    max_flight_time: float | None = None  # s of sim time since the offboard switch (None: 2 x the flight + 30)
    envelope: Any = None  # spgc_drone.mission.envelope.Envelope, or None
    eps_auto: bool = False  # `eps: auto`: eps_lo/eps_hi stay None until evaluation.envelope.resolve_eps sets them
    envelope_search: Mapping | None = None  # the search that set an automatic eps (logged with the run)
    bound: Any = None  # `bound: corridor`: a spgc_drone.planning.tvbound.CorridorBound (None: eps, constant)

    def key_line(self, key: str) -> int | None:
        """Line of a dotted key ('goal', 'world.obstacles[2].radius'), or of its closest parent."""
        while key:
            if key in self.lines:
                return self.lines[key]
            cut = max(key.rfind("."), key.rfind("["))
            key = key[:cut] if cut > 0 else ""
        return None
