"""A circle reference with a C^3 start: hover, then the angular rate ramps with a quintic smoothstep.

Used by the controller's acceptance cases and the benchmarks: p_d(t) and its first three
derivatives in closed form, vectorised over t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CircleReference:
    """Horizontal circle through ``start`` (NED), radius r, tangential speed ``speed`` after the ramp."""

    start: tuple[float, float, float] = (2.0, 0.0, -5.0)
    radius: float = 2.0
    speed: float = 2.0
    t_hover: float = 2.0
    t_ramp: float = 3.0
    duration: float = 15.0

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, a, j), each (N, 3), at times t (N,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w, r, Tr = self.speed / self.radius, self.radius, self.t_ramp
        tau = np.clip((t - self.t_hover) / Tr, 0.0, 1.0)
        S = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        dS = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / Tr
        ddS = (60 * tau - 180 * tau**2 + 120 * tau**3) / Tr**2
        ramp_angle = w * Tr * (2.5 * tau**4 - 3 * tau**5 + tau**6)
        after = np.maximum(t - self.t_hover - Tr, 0.0)
        th = ramp_angle + w * after
        th1, th2, th3 = w * S, w * dS, w * ddS
        c, s = np.cos(th), np.sin(th)
        cx = self.start[0] - r
        p = np.stack([cx + r * c, self.start[1] + r * s, np.full_like(t, self.start[2])], axis=1)
        v = np.stack([-r * th1 * s, r * th1 * c, np.zeros_like(t)], axis=1)
        a = np.stack([-r * th2 * s - r * th1**2 * c, r * th2 * c - r * th1**2 * s, np.zeros_like(t)], axis=1)
        k1 = r * th3 - r * th1**3
        k2 = 3 * r * th1 * th2
        j = np.stack([-k1 * s - k2 * c, k1 * c - k2 * s, np.zeros_like(t)], axis=1)
        return p, v, a, j
