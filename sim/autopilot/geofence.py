"""PX4's geofence: fence items (polygons and circles, inclusion and exclusion), the distance limits, and GF_ACTION.

As PX4's ``Geofence::checkPolygons``: a point is inside when it lies in at least one inclusion area (or there are
none) and in no exclusion area. GF_MAX_HOR_DIST limits the horizontal distance from home and GF_MAX_VER_DIST the
height above home (0 = off). A breach is acted on once, when it starts, while armed and flying, with GF_ACTION:
0 none, 1 warning, 2 Hold, 3 Return, 4 terminate, 5 Land (PX4's failsafe triggers on the condition's rising
edge; a pilot may take over afterwards). The breach prediction of GF_PREDICT is not emulated: the vehicle's
current position is checked.

Upload rules (PX4's ``MavlinkMissionManager`` and ``Geofence::_updateFence``): a polygon vertex carries its
polygon's vertex count in param1, which must be at least 3 and the same for the count of consecutive vertices
of that polygon; a circle's radius (param1) must be positive.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from sim.autopilot.geo import GeoOrigin
from sim.autopilot.transport import mavlink

M = mavlink
POLY_INC = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION  # 5001
POLY_EXC = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION  # 5002
CIRCLE_INC = M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION  # 5003
CIRCLE_EXC = M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION  # 5004
RETURN_POINT = M.MAV_CMD_NAV_FENCE_RETURN_POINT  # 5000
FENCE_COMMANDS = frozenset({POLY_INC, POLY_EXC, CIRCLE_INC, CIRCLE_EXC, RETURN_POINT})
CHECK_PERIOD = 0.1  # s; PX4's navigator checks the fence at its own ~10-20 Hz


class FenceItem(Protocol):
    """What the fence reads of an uploaded item (the mission protocol's MissionItem)."""

    @property
    def seq(self) -> int: ...
    @property
    def command(self) -> int: ...
    @property
    def param1(self) -> float: ...
    @property
    def x(self) -> int: ...
    @property
    def y(self) -> int: ...


class _Params(Protocol):
    def get(self, name: str) -> float: ...


class _Measured(Protocol):
    @property
    def p(self) -> np.ndarray: ...


class Vehicle(Protocol):
    """What the monitor reads of the autopilot: its parameters, home, sim time, arming and position."""

    @property
    def params(self) -> _Params: ...
    @property
    def home(self) -> np.ndarray: ...
    @property
    def meas(self) -> _Measured: ...
    @property
    def armed(self) -> bool: ...
    @property
    def t(self) -> float: ...
    def in_air(self) -> bool: ...


class GfAction:
    NONE, WARNING, HOLD, RETURN, TERMINATE, LAND = range(6)


@dataclass(frozen=True)
class Area:
    inclusion: bool
    vertices: np.ndarray | None = None  # (N, 2) local north, east (polygon)
    center: np.ndarray | None = None  # (2,) (circle)
    radius: float = 0.0

    def contains(self, ne: np.ndarray) -> bool:
        if self.vertices is None:
            assert self.center is not None
            return float(np.hypot(*(ne - self.center))) <= self.radius
        return point_in_polygon(ne, self.vertices)


def point_in_polygon(ne: np.ndarray, vertices: np.ndarray) -> bool:
    """Even-odd ray casting (the test PX4's ``insidePolygon`` uses)."""
    x, y = float(ne[0]), float(ne[1])
    inside = False
    n = len(vertices)
    j = n - 1
    for i in range(n):
        xi, yi = vertices[i]
        xj, yj = vertices[j]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


@dataclass
class Fence:
    areas: list[Area] = field(default_factory=list)

    def inside(self, ne: np.ndarray) -> bool:
        had_inclusion = False
        in_inclusion = False
        for a in self.areas:
            if a.inclusion:
                had_inclusion = True
                in_inclusion = in_inclusion or a.contains(ne)
            elif a.contains(ne):
                return False
        return in_inclusion or not had_inclusion


def check_items(items: Sequence[FenceItem]) -> tuple[int, str]:
    """(MAV_MISSION_RESULT, reason) for a whole fence list: PX4's vertex-count and radius rules."""
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in (POLY_INC, POLY_EXC):
            count = int(it.param1 + 0.5) if math.isfinite(it.param1) else 0
            if count < 3:
                return M.MAV_MISSION_ERROR, f"Fence: too few vertices (item {it.seq}: {count})"
            group = items[i : i + count]
            if len(group) < count or any(g.command != it.command or int(g.param1 + 0.5) != count for g in group):
                return M.MAV_MISSION_ERROR, f"Fence: invalid polygon at item {it.seq} ({count} vertices expected)"
            i += count
            continue
        if it.command in (CIRCLE_INC, CIRCLE_EXC):
            if not (math.isfinite(it.param1) and it.param1 > 0):
                return M.MAV_MISSION_ERROR, f"Fence: circle radius must be > 0 (item {it.seq})"
        i += 1
    return M.MAV_MISSION_ACCEPTED, ""


def build_fence(origin: GeoOrigin, items: Sequence[FenceItem]) -> Fence:
    """Areas in local NED of a checked fence list."""

    def ne(it: FenceItem) -> np.ndarray:
        return origin.to_local(it.x * 1e-7, it.y * 1e-7, 0.0)[:2]

    areas: list[Area] = []
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in (POLY_INC, POLY_EXC):
            count = int(it.param1 + 0.5)
            verts = np.array([ne(v) for v in items[i : i + count]])
            areas.append(Area(it.command == POLY_INC, vertices=verts))
            i += count
            continue
        if it.command in (CIRCLE_INC, CIRCLE_EXC):
            areas.append(Area(it.command == CIRCLE_INC, center=ne(it), radius=float(it.param1)))
        i += 1
    return Fence(areas)


@dataclass
class GeofenceMonitor:
    """Checks the vehicle against the fence and the distance limits; runs GF_ACTION on a breach."""

    fence: Fence = field(default_factory=Fence)
    breached: bool = False
    breaches: int = 0
    _next_check: float = 0.0

    def violation(self, ap: Vehicle, p: np.ndarray) -> str:
        """Why position p (local NED) is outside, or ''."""
        g = ap.params.get
        max_hor, max_ver = g("GF_MAX_HOR_DIST"), g("GF_MAX_VER_DIST")
        if max_hor > 0 and float(np.hypot(*(p[:2] - ap.home[:2]))) > max_hor:
            return f"more than {max_hor:g} m from home"
        if max_ver > 0 and ap.home[2] - p[2] > max_ver:
            return f"more than {max_ver:g} m above home"
        if self.fence.areas and not self.fence.inside(p[:2]):
            return "outside the fence"
        return ""

    def update(self, ap: Vehicle) -> str | None:
        """Check the vehicle (every CHECK_PERIOD); the reason when a breach starts, for the autopilot to run
        GF_ACTION on (see ``action_name``), else None."""
        if ap.t + 1e-9 < self._next_check:
            return None
        self._next_check = ap.t + CHECK_PERIOD
        if not (ap.armed and ap.in_air()):
            self.breached = False
            return None
        why = self.violation(ap, ap.meas.p)
        if not why:
            self.breached = False
            return None
        if self.breached:
            return None
        self.breached = True
        self.breaches += 1
        return why


ACTION_NAMES = {GfAction.WARNING: "warning", GfAction.HOLD: "Hold", GfAction.RETURN: "Return",
                GfAction.TERMINATE: "terminate", GfAction.LAND: "Land"}
