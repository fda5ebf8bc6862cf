"""Collision check of the vehicle, a sphere of radius d_q, against the world's obstacles and walls.

Contact when world.signed_distance(p) < radius, i.e. clearance = signed_distance - radius < 0. The floor is
not an obstacle here: resting on it and landing are ground contact (sim.physics.quadrotor). Walls, ceiling
and every obstacle count.

Cheap and exact: signed distance is 1-Lipschitz, so after a check with clearance c the vehicle cannot touch
that obstacle before it has flown a path of length c. The monitor re-checks each obstacle once the path since
its last check reaches ``recheck_fraction`` * c (default 0.1), and every step while c <= 0. Hence:
- contact is detected on the first step it exists (no missed or late contacts, for recheck_fraction <= 1);
- min_distance is the minimum over the checked samples, so an upper bound of the true minimum over all steps,
  and min_distance_bound a certified lower bound of it (last clearance minus the path flown since);
  the true minimum lies between them, and with the default they are within 10 % of the clearance of each
  other (a 0.5 m pass to within 5 cm, a 1 cm pass to within 1 mm). Both are exact in contact.
With a planning World each obstacle is its own item (sim.physics.sdf, about 1 us per evaluation); skimming
a wall at 5 cm and 2 m/s costs one evaluation per 2-3 steps, far obstacles almost none.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol

import numpy as np

from sim.physics.sdf import Distance, compile_world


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
    """Tracks clearance to obstacles along the trajectory and records contact episodes.

    Lazy per obstacle: each obstacle i keeps its last clearance c_i, taken at path length s_i; it cannot be
    touched before the path length grows by c_i, and is re-evaluated once it has grown by
    recheck_fraction * c_i (a heap orders the obstacles by that due length), so the far ones are almost never
    evaluated and the near one costs a microsecond. A world that is not a planning World is one opaque item
    (its signed_distance).
    """

    def __init__(self, world: SignedDistanceWorld, radius: float, recheck_fraction: float = 0.1,
                 hysteresis: float = 1e-3, events: list[CollisionEvent] | None = None) -> None:
        """``events``: the list to append episodes to (shared with the plant's other collision sources)."""
        if not hasattr(world, "signed_distance"):
            raise TypeError(
                f"world must have signed_distance(points (N,3)) -> (N,), got {type(world).__name__}")
        if not 0.0 < recheck_fraction <= 1.0:
            raise ValueError(f"recheck_fraction must be in (0, 1], got {recheck_fraction}")
        self.world = without_floor(world)
        items = compile_world(world)
        self._items: list[Distance] = items if items is not None else [self._world_distance]
        self.per_obstacle = items is not None
        self.radius = float(radius)
        self.recheck_fraction = recheck_fraction
        # A contact episode ends only once the clearance is back above this (m), so grazing is one event.
        self.hysteresis = hysteresis
        self.events: list[CollisionEvent] = [] if events is None else events
        self.min_distance = math.inf  # over evaluated samples
        self.n_checks = 0  # single-item evaluations
        self.in_contact = False
        self.clearance = math.inf  # min over the items' latest values
        n = len(self._items)
        self._c = [math.inf] * n  # latest clearance per item
        self._s_at = [0.0] * n  # path length at that evaluation
        self._heap: list[tuple[float, int]] = []
        self._s = 0.0  # path length travelled
        self._prev: tuple[float, float, float] | None = None
        self._min_bound = math.inf  # certified lower bound over closed intervals

    def _world_distance(self, x: float, y: float, z: float) -> float:
        return float(np.asarray(self.world.signed_distance(np.array([[x, y, z]]))).reshape(-1)[0])

    def distance(self, x: float, y: float, z: float) -> float:
        """Clearance (m) of the vehicle sphere centred at (x, y, z): signed distance minus radius (exact)."""
        return min(f(x, y, z) for f in self._items) - self.radius

    def jump(self, t: float, x: float, y: float, z: float) -> None:
        """The vehicle was put at (x, y, z) without flying there: evaluate everything afresh."""
        if self._prev is not None:
            self._min_bound = min(self._min_bound, self._pending_bound())
        self._prev = None
        self.update(t, x, y, z)

    def update(self, t: float, x: float, y: float, z: float) -> None:
        """Account for the vehicle centre being at (x, y, z) at time t; checks only what could matter."""
        ds = self._advance(x, y, z)
        s = self._s
        heap = self._heap
        if heap[0][0] > s:
            return
        due = []
        while heap and heap[0][0] <= s:
            due.append(heapq.heappop(heap)[1])
        worst = self._check(due, x, y, z, ds)
        if worst < self.min_distance:
            self.min_distance = worst
        if worst < self._min_bound:
            self._min_bound = worst
        self.clearance = min(self._c)
        self._record_contact(t, x, y, z, worst)

    def _advance(self, x: float, y: float, z: float) -> float:
        """Move to (x, y, z): the path length grows by the straight step; the first position makes all due."""
        prev = self._prev
        self._prev = (x, y, z)
        if prev is None:
            self._heap = [(-math.inf, i) for i in range(len(self._items))]
            self._s_at = [self._s] * len(self._items)
            return 0.0
        dx, dy, dz = x - prev[0], y - prev[1], z - prev[2]
        ds = math.sqrt(dx * dx + dy * dy + dz * dz)
        self._s += ds
        return ds

    def _check(self, due: list[int], x: float, y: float, z: float, ds: float) -> float:
        """Evaluate the due items at (x, y, z), reschedule them, and return the smallest clearance among them."""
        s, heap = self._s, self._heap
        r, frac, c_all, s_at = self.radius, self.recheck_fraction, self._c, self._s_at
        worst = math.inf
        for i in due:
            if c_all[i] != math.inf:  # steps since its last evaluation, before this one, at their worst
                lb = c_all[i] - (s - ds - s_at[i])
                if lb < self._min_bound:
                    self._min_bound = lb
            c = self._items[i](x, y, z) - r
            self.n_checks += 1
            c_all[i] = c
            s_at[i] = s
            if c < worst:
                worst = c
            heapq.heappush(heap, (s + frac * c if c > 0.0 else s, i))
        return worst

    def _record_contact(self, t: float, x: float, y: float, z: float, worst: float) -> None:
        if self.clearance < 0.0:
            if not self.in_contact:
                self.events.append(CollisionEvent(t, (x, y, z), worst))
            self.in_contact = True
        elif self.clearance >= self.hysteresis:
            self.in_contact = False

    @property
    def next_due(self) -> float:
        """The path length at which the next item falls due for a check (inf when nothing is scheduled): until
        then ``update`` only accumulates the path."""
        return self._heap[0][0] if self._heap else math.inf

    @property
    def path_length(self) -> float:
        """The path length flown so far, as the monitor counts it (straight steps between updates)."""
        return self._s

    def flown_unchecked(self, path_length: float, last: tuple[float, float, float]) -> None:
        """The vehicle flew, without ``update`` calls, to ``last`` with ``path_length`` in all: what a caller that
        accumulates the path itself (several vehicles at once) reports before the next due ``update``."""
        self._s = float(path_length)
        self._prev = (float(last[0]), float(last[1]), float(last[2]))

    def _pending_bound(self) -> float:
        s = self._s
        return min(c - (s - sa) for c, sa in zip(self._c, self._s_at, strict=True))

    @property
    def min_distance_bound(self) -> float:
        """Certified lower bound (m) of the minimum clearance over every step so far."""
        return min(self._min_bound, self._pending_bound())

    def clearance_bound(self, x: float, y: float, z: float) -> float:
        """A lower bound of the clearance at (x, y, z) from the latest evaluations, without a new one."""
        if self._prev is None:
            return -math.inf
        px, py, pz = self._prev
        s = self._s + math.sqrt((x - px) ** 2 + (y - py) ** 2 + (z - pz) ** 2)
        return min(c - (s - sa) for c, sa in zip(self._c, self._s_at, strict=True))
