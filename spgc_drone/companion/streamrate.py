"""The control rate of a flight, and the measurement stream asked for at it, as a PX4 companion does.

In lockstep the autopilot sends the measurement (HIGHRES_IMU, ODOMETRY, ACTUATOR_OUTPUT_STATUS) after every
physics step, and the law is built for that step. In real time and over ``--connect`` the law is built for a
control rate (default ``DEFAULT_CONTROL_RATE_HZ``, what the bundled simulator and a PX4 onboard link deliver),
and before arming the companion asks for it: MAV_CMD_SET_MESSAGE_INTERVAL at 1e6 / rate us for each message of
the measurement, one after the other (their ACKs name only the command), retried every ``retry`` s until
acknowledged. Then it measures what it gets: the median interval of each message's samples (their own
timestamps, the law's clock). A refusal, no answer, or a stream slower than the rate by more than
``STREAM_TOLERANCE`` ends the flight before arming, with the message, the rate asked for and the rate seen.

A stream faster than asked is flown as it comes, every sample (one setpoint per measurement): the law's filters
use each sample's own interval, and the barrier cap derived at the slower rate asked for is the smaller one
(the cap falls with the period: ``loop_derived_cap``), so it errs on the safe side. The companion says so in an
event, and the report's control-period line states the periods flown against T.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field

from spgc_drone.companion.command import Command
from spgc_drone.companion.link import mavlink
from spgc_drone.companion.px4 import MavResult

DEFAULT_CONTROL_RATE_HZ = 250.0
"""Real time and --connect: the bundled simulator's fast stream and a PX4 onboard link's usual fast rate."""
STREAM_TOLERANCE = 0.05
"""A stream whose median interval exceeds T by more than this fraction is slower than the law's rate."""
MEASURED_INTERVALS = 50
"""Intervals of each message measured before arming (0.2 s at 250 Hz)."""
MEASURE_TIMEOUT = 2.0
"""Sim seconds the measurement may take; a message with fewer intervals by then is judged on what came."""
ACK_TIMEOUT = 5.0
"""Sim seconds without an ACK to a SET_MESSAGE_INTERVAL before the autopilot counts as not answering."""
MEASUREMENT_MESSAGES = {
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU: "HIGHRES_IMU",
    mavlink.MAVLINK_MSG_ID_ODOMETRY: "ODOMETRY",
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: "ACTUATOR_OUTPUT_STATUS",
}
"""The messages a measurement is assembled from (spgc_drone.companion.telemetry)."""


def control_rate(lockstep: bool, physics_rate_hz: float, asked: float | None) -> float:
    """The rate the law is built for: the physics rate in lockstep, else ``asked`` or the default."""
    if lockstep:
        return float(physics_rate_hz)
    return float(asked) if asked is not None else DEFAULT_CONTROL_RATE_HZ


@dataclass
class _Watch:
    """One message's sample times (us) since the measurement began."""

    times: list[int] = field(default_factory=list)

    def median_interval(self) -> float | None:
        if len(self.times) < 2:
            return None
        return statistics.median(b - a for a, b in zip(self.times, self.times[1:], strict=False)) * 1e-6


class StreamRequest:
    """Asks for the measurement stream at ``rate_hz`` and checks it; ``step(t)`` at every sample until it says
    "ok" (fly) or "refused" (do not arm). ``feed(msg)`` sees every message while ``measuring``."""

    def __init__(self, command: Command, rate_hz: float) -> None:
        self.command = command
        self.rate_hz = float(rate_hz)
        self.interval_us = int(round(1e6 / self.rate_hz))
        self._todo = list(MEASUREMENT_MESSAGES)
        self._asked_t: float | None = None  # sim time of the first request for the message asked now
        self.measuring = False
        self._t_measure = 0.0
        self._start_us = 0
        self._watch = {mid: _Watch() for mid in MEASUREMENT_MESSAGES}
        self._by_name = {name: self._watch[mid] for mid, name in MEASUREMENT_MESSAGES.items()}

    def feed(self, msg) -> None:
        """A message off the link (not the simulator's ground truth): a measurement message's own timestamp, once
        it is newer than the last request's answer."""
        w = self._by_name.get(msg.get_type())
        if w is not None:
            t_us = int(msg.time_usec)
            if t_us > self._start_us and (not w.times or t_us > w.times[-1]):
                w.times.append(t_us)

    def step(self, t: float) -> tuple[str, str]:
        """("wait", ""), ("ok", what was measured) or ("refused", why)."""
        if self._todo:
            state = self._ask(t)
            if self._todo or state[0] != "wait":
                return state
        if not self.measuring:  # every message accepted: measure from here on
            self.measuring, self._t_measure, self._start_us = True, t, int(round(t * 1e6))
            return "wait", ""
        enough = all(len(w.times) > MEASURED_INTERVALS for w in self._watch.values())
        if not enough and t - self._t_measure < MEASURE_TIMEOUT:
            return "wait", ""
        self.measuring = False
        return self._judge()

    def _ask(self, t: float) -> tuple[str, str]:
        mid = self._todo[0]
        name = MEASUREMENT_MESSAGES[mid]
        ack = self.command.result(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
        if self._asked_t is None:
            ack = None  # an answer to no request of this flight
        if ack == MavResult.ACCEPTED:
            self._todo.pop(0)
            self._asked_t = None
            self.command.reset()
            return self._ask(t) if self._todo else ("wait", "")  # the next message, or measure now
        if ack is not None and ack not in (MavResult.TEMPORARILY_REJECTED, MavResult.IN_PROGRESS):
            return "refused", (f"the autopilot refused SET_MESSAGE_INTERVAL for {name} at {self.rate_hz:g} Hz "
                               f"({self.interval_us} us; MAV_RESULT {_result_name(ack)}): the law is built for "
                               f"T = {1e3 / self.rate_hz:g} ms")
        if self._asked_t is not None and t - self._asked_t > ACK_TIMEOUT:
            return "refused", (f"the autopilot did not answer SET_MESSAGE_INTERVAL for {name} at {self.rate_hz:g} "
                               f"Hz in {ACK_TIMEOUT:g} s")
        if self.command.due(t):
            self.command.send(t, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mid, self.interval_us)
            if self._asked_t is None:
                self._asked_t = t
        return "wait", ""

    def _judge(self) -> tuple[str, str]:
        T = 1.0 / self.rate_hz
        seen = {}
        for mid, w in self._watch.items():
            name, dt = MEASUREMENT_MESSAGES[mid], w.median_interval()
            if dt is None or dt > T * (1 + STREAM_TOLERANCE):
                got = "none" if dt is None else f"{1.0 / dt:.1f} Hz (median interval {dt * 1e3:.3g} ms)"
                return "refused", (f"the autopilot streams {name} slower than asked: asked {self.rate_hz:g} Hz, "
                                   f"seen {got} over {len(w.times)} samples; the law is built for T = "
                                   f"{T * 1e3:g} ms, so the vehicle is not armed")
            seen[name] = 1.0 / dt
        faster = [n for n, hz in seen.items() if 1.0 / hz < T * (1 - STREAM_TOLERANCE)]
        rates = ", ".join(f"{n} {hz:.1f} Hz" for n, hz in seen.items())
        text = f"measurement stream asked at {self.rate_hz:g} Hz (T = {T * 1e3:g} ms), seen {rates}"
        if faster:
            text += (f"; {', '.join(faster)} faster than asked: the controller runs on every sample (its cap, "
                     "derived at the slower rate, is the smaller one)")
        return "ok", text


def _result_name(result: MavResult | int) -> str:
    return result.name if isinstance(result, MavResult) else str(int(result))
