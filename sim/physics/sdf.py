"""Scalar signed distances of single obstacles, for per-obstacle lazy collision checks.

The planning World answers one query for all obstacles at once, vectorised; for a single
point that costs tens of microseconds of numpy overhead. The collision monitor instead keeps one distance per
obstacle and re-evaluates only the obstacles that could have come close, with these plain-float formulas
(about a microsecond each). They are the same exact Euclidean signed distances as the World's
(tests/test_physics_sdf.py checks them against World.signed_distance):
- box [lo, hi]: |max(d, 0)| + min(max_k d_k, 0) with d = max(lo - p, p - hi) per axis;
- sphere: |p - c| - r;
- vertical cylinder: the same product form over (|p_xy - c| - r, max(z_lo - z, z - z_hi));
- world-box walls and ceiling (NED lo z), not the floor: min over the five faces of the distance inside.
Obstacles are recognised by their attributes (lo/hi, center/radius, center_xy/radius/z_lo/z_hi).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

Distance = Callable[[float, float, float], float]


def box_distance(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> Distance:
    lx, ly, lz = lo
    hx, hy, hz = hi

    def d(x: float, y: float, z: float) -> float:
        dx = lx - x if lx - x > x - hx else x - hx
        dy = ly - y if ly - y > y - hy else y - hy
        dz = lz - z if lz - z > z - hz else z - hz
        if dx <= 0.0 and dy <= 0.0 and dz <= 0.0:
            return max(dx, dy, dz)
        dx = dx if dx > 0.0 else 0.0
        dy = dy if dy > 0.0 else 0.0
        dz = dz if dz > 0.0 else 0.0
        return math.sqrt(dx * dx + dy * dy + dz * dz)

    return d


def sphere_distance(center: tuple[float, float, float], radius: float) -> Distance:
    cx, cy, cz = center

    def d(x: float, y: float, z: float) -> float:
        return math.sqrt((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2) - radius

    return d


def cylinder_distance(center_xy: tuple[float, float], radius: float, z_lo: float, z_hi: float) -> Distance:
    cx, cy = center_xy

    def d(x: float, y: float, z: float) -> float:
        a = math.sqrt((x - cx) ** 2 + (y - cy) ** 2) - radius
        b = z_lo - z if z_lo - z > z - z_hi else z - z_hi
        if a <= 0.0 and b <= 0.0:
            return a if a > b else b
        a = a if a > 0.0 else 0.0
        b = b if b > 0.0 else 0.0
        return math.sqrt(a * a + b * b)

    return d


def walls_distance(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> Distance:
    """Inside distance to the world box's side walls and ceiling (lo z, NED); the floor (hi z) is left out."""
    lx, ly, lz = lo
    hx, hy, _ = hi

    def d(x: float, y: float, z: float) -> float:
        return min(x - lx, hx - x, y - ly, hy - y, z - lz)

    return d


def _vec(v: Any, n: int) -> tuple[float, ...] | None:
    try:
        out = tuple(float(c) for c in v)
    except TypeError:
        return None
    return out if len(out) == n else None


def compile_world(world: Any) -> list[Distance] | None:
    """One scalar distance function per obstacle, plus one for the walls, or None if the world is not a
    3-D planning World made of boxes, spheres and vertical cylinders (callers then use signed_distance)."""
    lo = _vec(getattr(world, "bounds_lo", None), 3)
    hi = _vec(getattr(world, "bounds_hi", None), 3)
    obstacles = getattr(world, "obstacles", None)
    if lo is None or hi is None or obstacles is None:
        return None
    out: list[Distance] = []
    for o in obstacles:
        if hasattr(o, "center_xy"):
            c = _vec(o.center_xy, 2)
            if c is None:
                return None
            out.append(cylinder_distance(c, float(o.radius), float(o.z_lo), float(o.z_hi)))  # type: ignore
        elif hasattr(o, "lo") and hasattr(o, "hi"):
            blo, bhi = _vec(o.lo, 3), _vec(o.hi, 3)
            if blo is None or bhi is None:
                return None
            out.append(box_distance(blo, bhi))  # type: ignore[arg-type]
        elif hasattr(o, "center") and hasattr(o, "radius"):
            c = _vec(o.center, 3)
            if c is None:
                return None
            out.append(sphere_distance(c, float(o.radius)))  # type: ignore[arg-type]
        else:
            return None
    out.append(walls_distance(lo, hi))  # type: ignore[arg-type]
    return out
