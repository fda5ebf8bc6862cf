"""The geodetic origin of the local NED frame, shared by the autopilot, its navigator and its geofence."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EARTH_RADIUS = 6_378_137.0


@dataclass(frozen=True)
class GeoOrigin:
    """Geodetic position of the local NED origin (PX4 SITL's default: Zurich airfield)."""

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    alt_m: float = 488.0

    def to_global(self, p: np.ndarray) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt AMSL m) of a local NED point (flat earth, fine over kilometres)."""
        lat = self.lat_deg + math.degrees(p[0] / EARTH_RADIUS)
        lon = self.lon_deg + math.degrees(p[1] / (EARTH_RADIUS * math.cos(math.radians(self.lat_deg))))
        return lat, lon, self.alt_m - p[2]

    def to_local(self, lat: float, lon: float, alt: float) -> np.ndarray:
        x = math.radians(lat - self.lat_deg) * EARTH_RADIUS
        y = math.radians(lon - self.lon_deg) * EARTH_RADIUS * math.cos(math.radians(self.lat_deg))
        return np.array([x, y, self.alt_m - alt])
