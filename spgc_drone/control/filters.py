"""Discrete low-pass filters used to synchronise the one-step-backward signals (INDI practice).

The accelerometer-derived x2dot_0 and the realised input u_0 must pass through the *same* filter, so the
increment du is computed against signals with the same delay; that is what makes eq. (7)'s estimate h_0
consistent when the raw signals are noisy.

An autopilot streams its samples at its own rate (PX4: 100-250 Hz) with jitter, not at the rate a controller
was configured for, so the filters take each sample's actual interval ``dt``: each step is the bilinear
transform (prewarped at the cutoff) for that interval, as PX4 re-designs its own filters for the sample rate
it measures, so a filter designed for 25 Hz stays a 25 Hz filter whatever the stream's rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

PREWARPED_TRAPEZOID_MAX = 1.2
"""Up to w_c dt / 2 = 1.2 rad (15 ms at 25 Hz) a step is the prewarped trapezoid (bilinear); longer gaps (a
stalled stream) take a backward-Euler step, which settles towards the input instead of ringing."""


def _step_coefficients(w: float, zeta: float, dt: float) -> tuple[float, ...]:
    """The affine map (y, v), u_prev, u -> (y+, v+) of y'' = w^2 (u - y) - 2 zeta w y' over one step dt.

    Returns (p00, p01, p10, p11, c0, c1, d0, d1): y+ = p00 y + p01 v + c0 u_prev + d0 u, likewise v+.
    """
    half_angle = 0.5 * w * dt
    w2 = w * w
    if half_angle <= PREWARPED_TRAPEZOID_MAX:
        # Trapezoid with the prewarped step h: exactly the bilinear transform matched at the cutoff.
        a = math.tan(half_angle) / w  # h / 2
        d = 1.0 + 2.0 * zeta * w * a + a * a * w2
        m00, m01, m10, m11 = (1.0 + 2.0 * zeta * w * a) / d, a / d, -a * w2 / d, 1.0 / d
        # rhs = (y + a v, -a w^2 y + (1 - 2 zeta w a) v + a w^2 (u_prev + u))
        r00, r01, r10, r11, ru = 1.0, a, -a * w2, 1.0 - 2.0 * zeta * w * a, a * w2
        p00 = m00 * r00 + m01 * r10
        p01 = m00 * r01 + m01 * r11
        p10 = m10 * r00 + m11 * r10
        p11 = m10 * r01 + m11 * r11
        return p00, p01, p10, p11, m01 * ru, m11 * ru, m01 * ru, m11 * ru
    h = dt
    d = 1.0 + 2.0 * zeta * w * h + h * h * w2
    m00, m01, m10, m11 = (1.0 + 2.0 * zeta * w * h) / d, h / d, -h * w2 / d, 1.0 / d
    return m00, m01, m10, m11, 0.0, 0.0, m01 * h * w2, m11 * h * w2


class Butterworth2:
    """Second-order Butterworth low-pass per channel; unity DC gain.

    ``update(x)`` steps one design period 1 / rate_hz; ``update(x, dt)`` steps the actual interval dt. Its
    states are the output and its rate (physical quantities), so a changing dt never disturbs a steady signal,
    and at a constant dt it is the bilinear transform with prewarping of the analog filter. ``reset(x)``
    starts it at steady state x, so a filter started at hover does not produce a transient. b0..a2 are the
    design-rate difference-equation coefficients (the same filter at the design rate, for analysis).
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
        self.cutoff_hz = cutoff_hz
        self.dt = 1.0 / rate_hz
        self._w = 2.0 * math.pi * cutoff_hz
        self._zeta = q
        self._coef: dict[float, tuple[float, ...]] = {}
        self._last_dt = self.dt
        self._last_coef = self.coefficients(self.dt)
        self._v = [0.0] * channels
        self._u = [0.0] * channels
        self.y = [0.0] * channels

    def reset(self, x: Sequence[float]) -> None:
        for i in range(self.channels):
            xi = float(x[i])
            self.y[i], self._v[i], self._u[i] = xi, 0.0, xi

    def coefficients(self, dt: float) -> tuple[float, ...]:
        c = self._coef.get(dt)
        if c is None:
            if not dt > 0.0:
                raise ValueError(f"filter step dt must be positive, got {dt}")
            if len(self._coef) > 4096:  # a jittered stream has a few hundred distinct intervals
                self._coef.clear()
            c = self._coef[dt] = _step_coefficients(self._w, self._zeta, dt)
        return c

    def update(self, x: Sequence[float], dt: float | None = None) -> list[float]:
        """Step every channel by dt with input x (floats; a numpy array is taken as its floats); the outputs
        as a new list (the filter keeps its own)."""
        if dt is None:
            dt = self.dt
        if dt != self._last_dt:
            self._last_coef, self._last_dt = self.coefficients(dt), dt
        p00, p01, p10, p11, c0, c1, d0, d1 = self._last_coef
        if type(x) is not list:
            x = float_list(x)
        y, v, u = self.y, self._v, self._u
        i = 0
        for xi in x:  # butterworth_step inline, in its order (a counter and indexing beat zip's tuples here)
            yi, vi, ui = y[i], v[i], u[i]
            y[i] = p00 * yi + p01 * vi + c0 * ui + d0 * xi
            v[i] = p10 * yi + p11 * vi + c1 * ui + d1 * xi
            i += 1  # noqa: SIM113  (a counter: enumerate would build a tuple a channel)
        u[:] = x
        return y[:]


def float_list(x: Sequence[float]) -> list[float]:
    """x as a list of floats: itself when it is a list already (the 1 kHz path passes lists of floats)."""
    if type(x) is list:
        return x
    return x.tolist() if isinstance(x, np.ndarray) else [float(xi) for xi in x]


def butterworth_step(c: tuple[float, ...], y, v, u_prev, u):
    """One step of the filter's states (output y, its rate v) for input u after u_prev, with the coefficients
    of _step_coefficients; floats for one channel or arrays for many (BatchButterworth2)."""
    p00, p01, p10, p11, c0, c1, d0, d1 = c
    return p00 * y + p01 * v + c0 * u_prev + d0 * u, p10 * y + p11 * v + c1 * u_prev + d1 * u


class BatchButterworth2:
    """Butterworth2 over (N, channels) arrays at the design rate: the same states and butterworth_step."""

    def __init__(self, cutoff_hz: float, rate_hz: float, shape: tuple[int, int]) -> None:
        self._coef = Butterworth2(cutoff_hz, rate_hz, 1).coefficients(1.0 / rate_hz)
        self.y = np.zeros(shape)
        self._v = np.zeros(shape)
        self._u = np.zeros(shape)

    def reset(self, x: np.ndarray) -> None:
        self.y, self._v, self._u = np.array(x, float), np.zeros_like(x, float), np.array(x, float)

    def update(self, x: np.ndarray) -> np.ndarray:
        self.y, self._v = butterworth_step(self._coef, self.y, self._v, self._u, x)
        self._u = x
        return self.y
