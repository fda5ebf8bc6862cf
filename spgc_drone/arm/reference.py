"""The arm's task references: circles in the arm plane (Sections V-A and VI), with the Plan.reference API."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CircleReference:
    """p_d(t) = c + r (cos(omega t + phase), sin(omega t + phase)), analytic up to jerk.

    ``evaluate`` follows the planner's Plan.reference interface: (N,) times to four (N, 2) arrays, clamped to
    [0, duration] (held at the end point with zero derivatives beyond it).
    """

    center: tuple[float, float]
    radius: float
    omega: float
    phase: float
    duration: float

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        inside = ((t >= 0.0) & (t <= self.duration)).astype(float)[:, None]
        tc = np.clip(t, 0.0, self.duration)
        ang = self.omega * tc + self.phase
        c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
        r, w = self.radius, self.omega
        p = np.asarray(self.center, float)[None, :] + r * np.hstack([c, s])
        v = r * w * np.hstack([-s, c]) * inside
        a = -r * w * w * np.hstack([c, s]) * inside
        j = r * w**3 * np.hstack([s, -c]) * inside
        return p, v, a, j

    def speed_bound(self, t0: float = 0.0, t1: float | None = None) -> float:
        """An upper bound of |v_d| on [t0, t1] (the certificate's Lipschitz constant): r |omega|."""
        return abs(self.radius * self.omega)
