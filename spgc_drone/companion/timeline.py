"""The reference the companion flies after the offboard switch: capture, the certified plan, hold at the goal.

The autopilot's own take-off leaves the vehicle a few centimetres from the plan's start, and Theorem 1 needs
the error inside the bound from the first sample. So the reference starts exactly where the vehicle is and
joins the plan's start with a 7th-order smoothstep (zero velocity, acceleration and jerk at both ends), which
keeps p_d C^3 across the junction. The guarantee window ("tracking start" to "tracking end") is the plan.
"""

from __future__ import annotations

import numpy as np

SMOOTHSTEP7 = np.array([35.0, -84.0, 70.0, -20.0])  # s(x) = 35x^4 - 84x^5 + 70x^6 - 20x^7


def _smoothstep7(x: np.ndarray) -> tuple[np.ndarray, ...]:
    """s, s', s'', s''' of the 7th-order smoothstep on [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    c4, c5, c6, c7 = SMOOTHSTEP7
    s = c4 * x**4 + c5 * x**5 + c6 * x**6 + c7 * x**7
    d1 = 4 * c4 * x**3 + 5 * c5 * x**4 + 6 * c6 * x**5 + 7 * c7 * x**6
    d2 = 12 * c4 * x**2 + 20 * c5 * x**3 + 30 * c6 * x**4 + 42 * c7 * x**5
    d3 = 24 * c4 * x + 60 * c5 * x**2 + 120 * c6 * x**3 + 210 * c7 * x**4
    return s, d1, d2, d3


class Timeline:
    """p_d(t) for t since the offboard switch: capture [0, T_c), plan [T_c, T_c + T_plan), then hold."""

    def __init__(self, p_capture, plan_reference, plan_duration: float, capture_time: float = 3.0) -> None:
        self.p0 = np.asarray(p_capture, dtype=float)
        self.plan = plan_reference
        self.T_c = float(capture_time)
        self.T_plan = float(plan_duration)
        self.p_start = np.asarray(plan_reference.evaluate(np.array([0.0]))[0][0], dtype=float)

    @property
    def tracking_start(self) -> float:
        return self.T_c

    @property
    def tracking_end(self) -> float:
        return self.T_c + self.T_plan

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, a, j), each (N, 3), at times t (N,) since the switch."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = [np.zeros((t.size, 3)) for _ in range(4)]
        cap = t < self.T_c
        if np.any(cap):
            s = _smoothstep7(t[cap] / self.T_c)
            d = self.p_start - self.p0
            for k in range(4):
                out[k][cap] = np.outer(s[k] / self.T_c**k, d) + (self.p0 if k == 0 else 0.0)
        rest = ~cap
        if np.any(rest):
            tp = np.clip(t[rest] - self.T_c, 0.0, self.T_plan)
            vals = self.plan.evaluate(tp)
            held = t[rest] - self.T_c > self.T_plan
            for k in range(4):
                v = np.asarray(vals[k], dtype=float)
                if k > 0:
                    v = np.where(held[:, None], 0.0, v)
                out[k][rest] = v
        return tuple(out)


class SampledTimeline:
    """The timeline (and the plan's tube) sampled on the control grid, so the 1 kHz loop only indexes.

    Telemetry timestamps are the simulator's step times (multiples of 1/rate after the switch), so the lookup
    is exact; between grid points (a real autopilot's jittered samples) it takes the nearest one. The grid is
    filled one block (``block_s`` seconds) at a time, when first needed: sampling a whole flight at once costs
    a few hundred milliseconds, and in real time the vehicle would fly that long on a stale command.
    """

    def __init__(self, timeline: Timeline, rate_hz: float, tube=None, margin_s: float = 60.0,
                 block_s: float = 0.1) -> None:
        self.timeline = timeline
        self.rate = float(rate_hz)
        self._n = int((timeline.tracking_end + margin_s) * self.rate) + 1
        self._block = max(1, int(block_s * self.rate))
        self._blocks: dict[int, tuple[list, list, list, list]] = {}
        self._n_tube = int(timeline.T_plan * self.rate) + 1
        self._tube_blocks: dict[int, tuple[list, list]] = {}
        self._tube = tube
        self.at(0.0)

    def index(self, t: float) -> int:
        return min(max(int(round(t * self.rate)), 0), self._n - 1)

    def _rows(self, b: int) -> tuple[list, list, list, list]:
        rows = self._blocks.get(b)
        if rows is None:
            k = np.arange(b * self._block, min((b + 1) * self._block, self._n))
            rows = self._blocks[b] = tuple(x.tolist() for x in self.timeline.evaluate(k / self.rate))
        return rows

    def at(self, t: float) -> tuple[list, list, list, list]:
        """(p, v, a, j) at time t since the switch."""
        b, r = divmod(self.index(t), self._block)
        p, v, a, j = self._rows(b)
        return p[r], v[r], a[r], j[r]

    def tube_at(self, t_plan: float) -> tuple[list, list] | None:
        """(k_lo, k_hi) at time t_plan since tracking start, or None without a tube."""
        if self._tube is None:
            return None
        k = min(max(int(round(t_plan * self.rate)), 0), self._n_tube - 1)
        b, r = divmod(k, self._block)
        rows = self._tube_blocks.get(b)
        if rows is None:
            lo, hi = self._tube(np.arange(b * self._block, min((b + 1) * self._block, self._n_tube)) / self.rate)
            rows = self._tube_blocks[b] = (np.asarray(lo).tolist(), np.asarray(hi).tolist())
        return rows[0][r], rows[1][r]
