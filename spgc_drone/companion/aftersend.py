"""A step's bookkeeping moved behind its setpoint, in the order the step asked for it.

In lockstep the simulator waits for the setpoint before it steps physics, so whatever the companion does before
the setpoint is on both processes' clock, and whatever it does after runs while the simulator steps (the two
processes on two cores). ``AfterSetpoint`` queues the work that does not feed the command (log writes, the
ground truth and its distances to the world) while a step is ``held`` and runs it, in the order it was asked
for, once the setpoint is out. The log is therefore written message for message as it would be without the
queue: the same records, in the same order, with the same sequence numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class AfterSetpoint:
    """Calls made while held wait for ``release``; otherwise they run at once."""

    def __init__(self) -> None:
        self._queue: list[tuple[Callable[..., Any], tuple]] = []
        self.held = False

    def hold(self) -> None:
        self.held = True

    def call(self, fn: Callable[..., Any], *args: Any) -> None:
        """fn(*args) now, or at the release if held (positional only: no keyword dict made per call)."""
        if self.held:
            self._queue.append((fn, args))
        else:
            fn(*args)

    def release(self) -> None:
        """Run what waited, in order (what it asks for in turn runs at once: the step is no longer held)."""
        self.held = False
        queue = self._queue
        if queue:
            self._queue = []
            for fn, args in queue:
                fn(*args)


class HeldRecorder:
    """The recorder as the flight loop sees it: its writes go through ``after`` (the rest passes through).

    Arguments are kept as given until the write: callers pass values that nothing changes before the release
    (bytes, tuples, floats, strings, and the arrays of this step's controller output, written after the send).
    """

    def __init__(self, rec: Any, after: AfterSetpoint) -> None:
        self.rec = rec
        self.after = after
        self._mavlink = rec.mavlink  # bound once: a step queues two or more frames
        # A queued frame runs after the setpoint: written at once (the recorder would hold a received one
        # until its next write, which is where it goes anyway).
        self._released_frame = getattr(rec, "write_frame", rec.mavlink)

    def signal(self, topic: str, t: float, **fields: Any) -> None:
        self.after.call(self._signal, topic, t, fields)

    def _signal(self, topic: str, t: float, fields: dict[str, Any]) -> None:
        self.rec.signal(topic, t, **fields)

    def mavlink(self, t: float, direction: str, raw: bytes) -> None:
        after = self.after
        if after.held:  # AfterSetpoint.call inlined: this runs for every frame
            after._queue.append((self._released_frame, (t, direction, raw)))
        else:
            self._mavlink(t, direction, raw)

    def event(self, t: float, level: Any, text: str) -> None:
        self.after.call(self.rec.event, t, level, text)

    def pose(self, t: float, p: Any, q: Any) -> None:
        self.after.call(self.rec.pose, t, p, q)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.rec, name)
