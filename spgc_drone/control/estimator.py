"""The one-step-backward incremental estimator of eqs. (5)-(8).

h_hat = h_0 = gbar^+ x2dot_0 - u_0 (7) needs the previous sample's state derivative x2dot_0 and the input
u_0 that produced it. Both pass through the same low-pass filter (or none), so they stay synchronised.
u_0 must be the *realised* input (from an actuator model or measured rotor speeds), not the last command:
with an actuator lag in between, the last command is not what produced x2dot_0. ``dt`` is the interval since
the previous sample (the stream's actual rate and jitter); None steps the design period 1 / rate_hz.
"""

from __future__ import annotations

from collections.abc import Sequence

from spgc_drone.control.filters import Butterworth2


class IncrementalEstimator:
    """Holds x2dot_0 and u_0 (eq. 6), filtered alike by a Butterworth2 at ``cutoff_hz`` (None: unfiltered).

    One filter of m + n channels carries both (the same coefficients, one step per sample)."""

    def __init__(self, m: int, n: int, rate_hz: float, cutoff_hz: float | None) -> None:
        self.m, self.n = m, n
        self._f = Butterworth2(cutoff_hz, rate_hz, m + n) if cutoff_hz else None
        self.x2dot_0 = [0.0] * m
        self.u_0 = [0.0] * n
        self._started = False

    def update(self, x2dot: Sequence[float], u_realised: Sequence[float],
               dt: float | None = None) -> tuple[list[float], list[float]]:
        """Take this sample's measured x2dot and realised u, ``dt`` after the previous one; return (x2dot_0, u_0)."""
        x = [*x2dot, *u_realised]
        m = self.m
        if self._f is not None:
            if self._started:
                x = self._f.update(x, dt)
            else:
                self._f.reset(x)
        self._started = True
        self.x2dot_0, self.u_0 = x[:m], x[m:]
        return self.x2dot_0, self.u_0
