"""The reference the companion flies: the whole-flight plan on the control grid, and smooth pauses along it.

The whole flight (take-off climb, capture, track, hold, descent; spgc_drone.planning.whole_flight) is one C^3
reference of plan time sigma. Flown nominally, sigma = t - t_0 since the offboard switch. An interrupted
flight brakes *along the plan*: sigma advances at a rate r(t) that falls smoothly from 1 to 0 (and rises from
0 to 1 to resume), so p_d stays on the certified path (a time warp moves along the same positions, which is
what the certificate proves free) and, with r = 1 - S or S for the 7th-order smoothstep S, stays C^3:

    v = p' r,   a = p'' r^2 + p' r',   j = p''' r^3 + 3 p'' r r' + p' r''     (' of p: d/dsigma)
"""

from __future__ import annotations

import math

import numpy as np

SMOOTHSTEP7 = np.array([35.0, -84.0, 70.0, -20.0])  # S(x) = 35x^4 - 84x^5 + 70x^6 - 20x^7


def _smoothstep7(x: float) -> tuple[float, float, float, float]:
    """S, S', S'' and the integral of S from 0 to x, for x clipped to [0, 1] (the integral over [0, 1] is 1/2)."""
    x = min(max(x, 0.0), 1.0)
    c4, c5, c6, c7 = SMOOTHSTEP7
    s = c4 * x**4 + c5 * x**5 + c6 * x**6 + c7 * x**7
    d1 = 4 * c4 * x**3 + 5 * c5 * x**4 + 6 * c6 * x**5 + 7 * c7 * x**6
    d2 = 12 * c4 * x**2 + 20 * c5 * x**3 + 30 * c6 * x**4 + 42 * c7 * x**5
    integral = c4 / 5 * x**5 + c5 / 6 * x**6 + c6 / 7 * x**7 + c7 / 8 * x**8
    return s, d1, d2, integral


class Warp:
    """Plan time sigma(t) while the rate changes smoothly over ``duration`` s from ``t0``: a brake (1 -> 0,
    sigma advances duration / 2 more) or a resume (0 -> 1). ``at(t)`` -> (sigma, r, r_dot, r_ddot)."""

    def __init__(self, sigma0: float, t0: float, duration: float, braking: bool) -> None:
        self.sigma0, self.t0, self.T, self.braking = float(sigma0), float(t0), float(duration), braking

    def done(self, t: float) -> bool:
        return t - self.t0 >= self.T

    def at(self, t: float) -> tuple[float, float, float, float]:
        tau = t - self.t0
        if tau >= self.T:
            return self.sigma0 + (self.T / 2 if self.braking else tau - self.T / 2), float(not self.braking), 0.0, 0.0
        s, d1, d2, integral = _smoothstep7(tau / self.T)
        if self.braking:
            return self.sigma0 + tau - self.T * integral, 1.0 - s, -d1 / self.T, -d2 / self.T**2
        return self.sigma0 + self.T * integral, s, d1 / self.T, d2 / self.T**2


def warped(reference, sigma: float, r: float, r_dot: float, r_ddot: float) -> tuple[list, list, list, list]:
    """(p, v, a, j) of p_d(sigma(t)) at rate r = d sigma / dt (see the module doc)."""
    p, v, a, j = (x[0] for x in reference.evaluate(np.array([sigma])))
    return (p.tolist(), (v * r).tolist(), (a * r * r + v * r_dot).tolist(),
            (j * r**3 + 3 * a * r * r_dot + v * r_ddot).tolist())


class SampledTimeline:
    """A reference (and the track's tube) sampled on the control grid, so the 1 kHz loop only indexes.

    Telemetry timestamps are the simulator's step times (multiples of 1/rate after the switch), so the lookup
    is exact; between grid points (a real autopilot's jittered samples) it takes the nearest one. ``tube``:
    a function of the reference's time -> (k_lo, k_hi), sampled on [tube_start, tube_end] only. The grid is
    filled one block (``block_s`` seconds) at a time, when first needed: sampling a whole flight at once costs
    a few hundred milliseconds, and in real time the vehicle would fly that long on a stale command.
    """

    def __init__(self, reference, rate_hz: float, tube=None, tube_start: float = 0.0,
                 tube_end: float | None = None, margin_s: float = 1.0, block_s: float = 0.1) -> None:
        self.reference = reference
        self.rate = float(rate_hz)
        self._n = int((reference.duration + margin_s) * self.rate) + 1
        self._block = max(1, int(block_s * self.rate))
        self._blocks: dict[int, tuple[list, list, list, list]] = {}
        self._tube = tube
        self.tube_start = float(tube_start)
        self.tube_end = reference.duration if tube_end is None else float(tube_end)
        self._n_tube = int((self.tube_end - self.tube_start) * self.rate) + 1
        self._tube_blocks: dict[int, tuple[list, list]] = {}
        self._ready_lo, self._ready_hi = 0.0, 0.0  # prefetch: times whose blocks are filled (none yet)
        self.at(0.0)

    @property
    def duration(self) -> float:
        return self.reference.duration

    def index(self, t: float) -> int:
        return min(max(int(round(t * self.rate)), 0), self._n - 1)

    def _rows(self, b: int) -> tuple[list, list, list, list]:
        rows = self._blocks.get(b)
        if rows is None:
            k = np.arange(b * self._block, min((b + 1) * self._block, self._n))
            rows = self._blocks[b] = tuple(x.tolist() for x in self.reference.evaluate(k / self.rate))
        return rows

    def at(self, t: float) -> tuple[list, list, list, list]:
        """(p, v, a, j) at reference time t."""
        b, r = divmod(self.index(t), self._block)
        p, v, a, j = self._rows(b)
        return p[r], v[r], a[r], j[r]

    def tube_at(self, t: float) -> tuple[list, list] | None:
        """(k_lo, k_hi) at reference time t inside the tube's window, else None."""
        if self._tube is None or not self.tube_start - 0.5 / self.rate <= t <= self.tube_end + 0.5 / self.rate:
            return None
        k = min(max(int(round((t - self.tube_start) * self.rate)), 0), self._n_tube - 1)
        b, r = divmod(k, self._block)
        rows = self._tube_rows(b)
        return rows[0][r], rows[1][r]

    def _tube_rows(self, b: int) -> tuple[list, list]:
        rows = self._tube_blocks.get(b)
        if rows is None:
            t_k = self.tube_start + np.arange(b * self._block, min((b + 1) * self._block, self._n_tube)) / self.rate
            lo, hi = self._tube(t_k)
            rows = self._tube_blocks[b] = (np.asarray(lo).tolist(), np.asarray(hi).tolist())
        return rows

    def prefetch(self, t: float) -> None:
        """Fill the grid blocks that hold reference time t, if not yet filled: called once a setpoint is out, so
        the step that reaches a new block finds a lookup there, not a block's evaluation before its command.
        The blocks are the ones ``at`` and ``tube_at`` would fill (the same times, the same numbers). A call
        inside the span the last one made ready (``ready``) is two comparisons: a step's call, but a block's
        work."""
        if self._ready_lo <= t < self._ready_hi:
            return
        rate, block = self.rate, self._block
        b = self.index(t) // block
        self._rows(b)
        # Times whose grid index is surely in block b (index = round(t * rate)): its first to its last point.
        lo = -math.inf if b == 0 else b * block / rate
        hi = math.inf if (b + 1) * block >= self._n else ((b + 1) * block - 1) / rate
        if self._tube is not None:
            start, end, half = self.tube_start, self.tube_end, 0.5 / rate
            if start - half <= t <= end + half:
                k = min(max(int(round((t - start) * rate)), 0), self._n_tube - 1) // block
                self._tube_rows(k)
                lo = max(lo, -math.inf if k == 0 else start + k * block / rate)
                hi = min(hi, math.inf if (k + 1) * block >= self._n_tube else start + ((k + 1) * block - 1) / rate)
                lo, hi = max(lo, start - half), min(hi, end + half)  # the window's edges close the span too
            elif t < start - half:
                hi = min(hi, start - half)
            else:
                lo = max(lo, end + half + 1e-9)
        self._ready_lo, self._ready_hi = lo, hi
