"""Collision check of the vehicle, a sphere of radius d_q, against the world's obstacles and walls.

Contact when world.signed_distance(p) < radius, i.e. clearance = signed_distance - radius < 0. The floor is
not an obstacle here: resting on it and landing are ground contact (sim.physics.quadrotor). Walls, ceiling
and every obstacle count.

Cheap and exact: signed distance is 1-Lipschitz, so after a check at p_c with clearance c the vehicle cannot
touch anything before it has moved |p - p_c| >= c. The monitor re-checks once the vehicle has moved
``recheck_fraction`` * c (default 0.1) away from p_c, and every step while c <= 0. Hence:
- contact is detected on the first step it exists (no missed or late contacts, for recheck_fraction <= 1);
- min_distance is the minimum over the checked samples and the true running minimum is at least
  (1 - recheck_fraction) times it when positive: with the default, within 10 % of the clearance (a 0.5 m
  pass is reported to within 5 cm, a 1 cm pass to within 1 mm), and exact in contact.
At 2 m/s past a 1 m clearance that is one signed-distance evaluation per 50 steps.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol

import numpy as np


class SignedDistanceWorld(Protocol):
    def signed_distance(self, points: np.ndarray) -> np.ndarray: ...


class CollisionKind(Enum):
    OBSTACLE = "obstacle"  # an obstacle, a wall or the ceiling of the world box
    GROUND = "ground"  # a touchdown too fast or too tilted to be a landing (see sim.physics.quadrotor)


@dataclass(frozen=True)
class CollisionEvent:
    """Start of one contact episode: time, vehicle centre (NED), clearance (sd - radius < 0; 0 for ground)."""

    t: float
    p: tuple[float, float, float]
    distance: float
    kind: CollisionKind = CollisionKind.OBSTACLE


# How far below the world box a floorless copy puts its floor (m): far enough never to be the nearest surface.
_FLOOR_DROP = 1.0e4


def without_floor(world: Any) -> Any:
    """A copy of a planning World whose floor is moved far down, so signed_distance ignores the floor.

    Works for anything that is a dataclass with ``bounds_hi`` (NED: the floor is bounds_hi z); any other
    object is returned unchanged (its signed_distance is taken to mean obstacles and walls only).
    """
    hi = getattr(world, "bounds_hi", None)
    if hi is None or not dataclasses.is_dataclass(world):
        return world
    new_hi = np.array(hi, dtype=float).copy()
    new_hi[2] += _FLOOR_DROP
    try:
        return dataclasses.replace(world, bounds_hi=type(hi)(new_hi) if isinstance(hi, tuple) else new_hi)
    except (TypeError, ValueError):
        return world


class CollisionMonitor:
    """Tracks clearance to obstacles along the trajectory and records contact episodes."""

    def __init__(self, world: SignedDistanceWorld, radius: float, recheck_fraction: float = 0.1,
                 hysteresis: float = 1e-3, events: list[CollisionEvent] | None = None) -> None:
        """``events``: the list to append episodes to (shared with the plant's other collision sources)."""
        if not hasattr(world, "signed_distance"):
            raise TypeError(
                f"world must have signed_distance(points (N,3)) -> (N,), got {type(world).__name__}")
        if not 0.0 < recheck_fraction <= 1.0:
            raise ValueError(f"recheck_fraction must be in (0, 1], got {recheck_fraction}")
        self.world = without_floor(world)
        self.radius = float(radius)
        self.recheck_fraction = recheck_fraction
        # A contact episode ends only once the clearance is back above this (m), so grazing is one event.
        self.hysteresis = hysteresis
        self.events: list[CollisionEvent] = [] if events is None else events
        self.min_distance = math.inf
        self.n_checks = 0
        self.in_contact = False
        self.clearance = math.inf  # at the last check
        self._pc = (math.nan, math.nan, math.nan)
        self._move2 = -1.0  # squared distance that triggers the next check (< 0: check next step)

    def distance(self, x: float, y: float, z: float) -> float:
        """Clearance (m) of the vehicle sphere centred at (x, y, z): signed distance minus radius."""
        d = self.world.signed_distance(np.array([[x, y, z]]))
        return float(np.asarray(d).reshape(-1)[0]) - self.radius

    def update(self, t: float, x: float, y: float, z: float) -> None:
        """Account for the vehicle centre being at (x, y, z) at time t; checks only when it could matter."""
        cx, cy, cz = self._pc
        dx, dy, dz = x - cx, y - cy, z - cz
        if dx * dx + dy * dy + dz * dz < self._move2:  # False also for NaN at the start
            return
        c = self.distance(x, y, z)
        self.n_checks += 1
        self.clearance = c
        self._pc = (x, y, z)
        if c < self.min_distance:
            self.min_distance = c
        if c < 0.0:
            if not self.in_contact:
                self.events.append(CollisionEvent(t, (x, y, z), c))
            self.in_contact = True
            self._move2 = -1.0
        else:
            if c >= self.hysteresis:
                self.in_contact = False
            r = self.recheck_fraction * c
            self._move2 = r * r if r > 0.0 else -1.0

    def clearance_bound(self, x: float, y: float, z: float) -> float:
        """A lower bound of the clearance at (x, y, z) from the last check, without a new evaluation."""
        cx, cy, cz = self._pc
        moved = math.sqrt((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2)
        return self.clearance - moved if math.isfinite(moved) else -math.inf
