"""Wind: a steady velocity plus gusts, as seen by the drag model F = -drag_coeff (v - v_wind).

Gust shapes (sim.params.Gust.shape), both "turn-on" gusts as in MIL-F-8785C's discrete gust model:
- ``step``: the full gust velocity from t_start on (a sharp-edged gust; ``duration`` is not used);
- ``one_minus_cos``: v_g (1 - cos(pi (t - t_start) / duration)) / 2 while it builds up over ``duration``,
  then the full v_g (MIL-F-8785C, section 3.7.5: the "1 - cosine" ramp to the gust magnitude);
- ``ramp``: linear from 0 to v_g over ``duration``, then v_g: a disturbance of bounded rate
  |v_g| / duration, the class in which the one-step-backward residual (about d_dot * dt) is bounded.
Several gusts add up, and add to the steady wind.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import Enum

from sim.params import Gust


class GustShape(Enum):
    STEP = "step"
    ONE_MINUS_COS = "one_minus_cos"
    RAMP = "ramp"


def gust_shape(gust: Gust) -> GustShape:
    """The gust's shape as an enum; a clear error for anything else."""
    try:
        return GustShape(gust.shape)
    except ValueError:
        names = ", ".join(s.value for s in GustShape)
        raise ValueError(f"Gust.shape must be one of {names}, got {gust.shape!r}") from None


def gust_factor(shape: GustShape, t_start: float, duration: float, t: float) -> float:
    """Fraction in [0, 1] of the gust velocity present at time t."""
    if t < t_start:
        return 0.0
    if shape is GustShape.STEP or t >= t_start + duration:
        return 1.0
    if shape is GustShape.RAMP:
        return (t - t_start) / duration
    return 0.5 * (1.0 - math.cos(math.pi * (t - t_start) / duration))


class Wind:
    """Wind velocity (NED, m/s) at time t: steady plus gusts. Uniform in space."""

    def __init__(self, steady: Sequence[float], gusts: Sequence[Gust] = ()) -> None:
        self.steady = (float(steady[0]), float(steady[1]), float(steady[2]))
        self._gusts = []
        for g in gusts:
            shape = gust_shape(g)
            if shape is not GustShape.STEP and g.duration <= 0.0:
                raise ValueError(f"Gust with shape {shape.value} needs duration > 0, got {g.duration}")
            vel = tuple(float(c) for c in g.velocity)
            self._gusts.append((shape, float(g.t_start), float(g.duration), vel))
        # Constant wind needs no per-step work: the simulator skips the call.
        self.is_constant = not self._gusts

    def at(self, t: float) -> tuple[float, float, float]:
        """Wind velocity (NED m/s) at time t."""
        wx, wy, wz = self.steady
        for shape, t0, dur, (gx, gy, gz) in self._gusts:
            f = gust_factor(shape, t0, dur, t)
            if f != 0.0:
                wx += f * gx
                wy += f * gy
                wz += f * gz
        return wx, wy, wz
