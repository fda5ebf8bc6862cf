"""A real autopilot's stream timing, for real-time runs: sample-instant jitter and one-way latency.

PX4 streams HIGHRES_IMU and ODOMETRY at 100-250 Hz from its MAVLink thread, which wakes a little late or early
and sends the newest sample it has, so the samples' own timestamps are not evenly spaced; the link then delays
every frame each way (serial, radio, UDP through a companion's network stack). This emulates both on the sim
clock (which is the wall clock in real time):

- jitter J: each fast-trio sample is taken a random 0..J after its slot on the stream's grid (uniform, on the
  physics grid), so consecutive time_usec differ by interval +- J; it never drops a slot;
- latency L: every outgoing datagram leaves L after it was produced, and every incoming one is handled L after
  it arrived (a round trip of 2 L between a sample and the command computed from it).

Lockstep has no wall clock to be late against, so these apply to real time only.
"""

from __future__ import annotations

import random
from collections import deque

from sim.autopilot.transport import Received

EPS = 1e-9


class LinkTiming:
    """Holds the fast trio for its jittered sampling instant and datagrams for the latency, in sim time."""

    def __init__(self, jitter: float = 0.0, latency: float = 0.0, step_dt: float = 1e-3, seed: int = 0) -> None:
        if not (jitter >= 0.0 and latency >= 0.0):
            raise ValueError(f"telemetry jitter and latency must be >= 0 s, got {jitter} and {latency}")
        self.jitter = float(jitter)
        self.latency = float(latency)
        self._half_step = 0.5 * step_dt
        self._rng = random.Random(seed)
        self._held_sample: tuple[float, list[int]] | None = None
        self._down: deque[tuple[float, bytes]] = deque()
        self._up: deque[tuple[float, Received]] = deque()

    @property
    def active(self) -> bool:
        return self.jitter > 0.0 or self.latency > 0.0

    def fast_ids(self, t: float, due: list[int]) -> list[int]:
        """The fast-trio ids to sample at sim time t, given those due on their grid now (``due``)."""
        if self.jitter <= 0.0:
            return due
        if due:
            if self._held_sample is not None:  # the previous slot is still held: take it now, this slot with it
                self._held_sample = None
                return due
            delay = self._rng.uniform(0.0, self.jitter)
            if delay < self._half_step:
                return due
            self._held_sample = (t + delay, due)
            return []
        if self._held_sample is not None and t + EPS >= self._held_sample[0] - self._half_step:
            ids = self._held_sample[1]
            self._held_sample = None
            return ids
        return []

    def downlink(self, t: float, batch: bytes) -> bytes:
        """What leaves now: ``batch`` (produced at t) joins the queue; datagrams whose latency is over go."""
        if self.latency <= 0.0:
            return batch
        if batch:
            self._down.append((t + self.latency, batch))
        out = []
        while self._down and self._down[0][0] <= t + EPS:
            out.append(self._down.popleft()[1])
        return b"".join(out)

    def uplink(self, t: float, received: list[Received]) -> list[Received]:
        """What is handled now: ``received`` (arrived at t) joins the queue; messages whose latency is over."""
        if self.latency <= 0.0:
            return received
        for rec in received:
            self._up.append((t + self.latency, rec))
        out = []
        while self._up and self._up[0][0] <= t + EPS:
            out.append(self._up.popleft()[1])
        return out
