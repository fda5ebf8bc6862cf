"""Discrete low-pass filters used to synchronise the one-step-backward signals (INDI practice).

The accelerometer-derived x2dot_0 and the realised input u_0 must pass through the *same* filter, so the
increment du is computed against signals with the same delay; that is what makes eq. (7)'s estimate h_0
consistent when the raw signals are noisy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


class Butterworth2:
    """Second-order Butterworth low-pass per channel, bilinear transform with pre-warping.

    Direct form II transposed; unity DC gain. ``reset(x)`` starts it at steady state x, so a filter
    started at hover does not produce a transient.
    """

    def __init__(self, cutoff_hz: float, rate_hz: float, channels: int) -> None:
        if not 0.0 < cutoff_hz < 0.5 * rate_hz:
            raise ValueError(f"cutoff {cutoff_hz} Hz must be in (0, Nyquist = {0.5 * rate_hz} Hz)")
        k = math.tan(math.pi * cutoff_hz / rate_hz)
        q = 1.0 / math.sqrt(2.0)
        norm = 1.0 / (1.0 + k / q + k * k)
        self.b0 = k * k * norm
        self.b1 = 2.0 * self.b0
        self.b2 = self.b0
        self.a1 = 2.0 * (k * k - 1.0) * norm
        self.a2 = (1.0 - k / q + k * k) * norm
        self.channels = channels
        self._s1 = [0.0] * channels
        self._s2 = [0.0] * channels
        self.y = [0.0] * channels

    def reset(self, x: Sequence[float]) -> None:
        for i in range(self.channels):
            xi = float(x[i])
            # Steady state of DF-II transposed for a constant input xi (output xi).
            self._s2[i] = (self.b2 - self.a2) * xi
            self._s1[i] = (self.b1 - self.a1) * xi + self._s2[i]
            self.y[i] = xi

    def update(self, x: Sequence[float]) -> list[float]:
        b0, b1, b2, a1, a2 = self.b0, self.b1, self.b2, self.a1, self.a2
        s1, s2, y = self._s1, self._s2, self.y
        for i in range(self.channels):
            xi = float(x[i])
            yi = b0 * xi + s1[i]
            s1[i] = b1 * xi - a1 * yi + s2[i]
            s2[i] = b2 * xi - a2 * yi
            y[i] = yi
        return list(y)
