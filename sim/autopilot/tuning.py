"""PX4 gain parameters -> the cascade's ``PX4Gains``: a PARAM_SET of an MPC_* or MC_* gain retunes the autopilot.

Parameters carry PX4's units (angles and rates in degrees); ``PX4Gains`` holds SI units (radians).
"""

from __future__ import annotations

import math
from dataclasses import fields

from sim.autopilot.params import ParamStore
from sim.autopilot.px4_control import PX4Gains

DEGREE_FIELDS = frozenset({"MPC_TILTMAX_AIR", "MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX"})
GAIN_NAMES = frozenset(f.name for f in fields(PX4Gains))


def gains_from_params(params: ParamStore, base: PX4Gains | None = None) -> PX4Gains:
    """PX4Gains with every field that has a parameter of the same name taken from it (degrees -> radians)."""
    base = base or PX4Gains()
    values = {}
    for f in fields(PX4Gains):
        if f.name in params:
            v = float(params.get(f.name))
            values[f.name] = math.radians(v) if f.name in DEGREE_FIELDS else v
        else:
            values[f.name] = getattr(base, f.name)
    return PX4Gains(**values)
