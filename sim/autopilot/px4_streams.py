"""Streams PX4's onboard link sends besides the core set: VFR_HUD and ALTITUDE (both 10 Hz by default)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from sim.autopilot.transport import mavlink

if TYPE_CHECKING:
    from sim.autopilot.core import Autopilot

M = mavlink
DEFAULT_RATES_HZ = {M.MAVLINK_MSG_ID_VFR_HUD: 10.0, M.MAVLINK_MSG_ID_ALTITUDE: 10.0}


def _yaw(q) -> float:  # noqa: ANN001
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def vfr_hud(ap: Autopilot) -> mavlink.MAVLink_message:
    """Ground speed as airspeed (no airspeed sensor on a multicopter), heading, throttle %, AMSL altitude, climb."""
    m = ap.meas
    ground = math.hypot(float(m.v[0]), float(m.v[1]))
    heading = int(round(math.degrees(_yaw(m.q)))) % 360
    # the autopilot's cascade flies one vehicle: its last thrust is a scalar
    throttle = int(round(100 * min(max(float(ap.cascade.last_thrust) if ap.armed else 0.0, 0.0), 1.0)))
    alt = ap.config.origin.alt_m - float(m.p[2])
    return M.MAVLink_vfr_hud_message(ground, ground, heading, throttle, alt, -float(m.v[2]))


def altitude(ap: Autopilot) -> mavlink.MAVLink_message:
    """ALTITUDE: monotonic = AMSL = barometric; local = above the local origin; relative = above home."""
    z = float(ap.meas.p[2])
    amsl = ap.config.origin.alt_m - z
    return M.MAVLink_altitude_message(
        int(round(ap.t * 1e6)), amsl, amsl, -z, float(ap.home[2]) - z, math.nan, math.nan
    )


BUILDERS = {M.MAVLINK_MSG_ID_VFR_HUD: vfr_hud, M.MAVLINK_MSG_ID_ALTITUDE: altitude}
