"""Event texts on ``/events`` (foxglove.Log) that the report understands.

Emitters (companion, harness, arm) write these exact texts, optionally followed by details after a colon
or a space, e.g. ``"failsafe: offboard signal lost"``. Classification is by case-insensitive prefix.
"""

from __future__ import annotations

from enum import Enum, IntEnum

ARMED = "armed"
TOOK_OFF = "took off"
OFFBOARD = "offboard"
LANDED = "landed"
DISARMED = "disarmed"
#: The window the performance guarantee covers starts and ends with these two events.
TRACKING_START = "tracking start"
TRACKING_END = "tracking end"
FAILSAFE = "failsafe"
SAFETY = "safety"
COLLISION = "collision"
#: Every phase change of the flight: ``"phase: <from> -> <to>"`` (phase names of the companion's state machine).
PHASE = "phase"
#: The companion's last word on a flight, exactly once: ``"flight end: <outcome>: <reason>"``, where outcome is
#: one of FLIGHT_OUTCOMES. A log without it (killed, crashed, recovered) is an incomplete flight.
FLIGHT_END = "flight end"
FLIGHT_OUTCOMES = ("complete", "interrupted", "aborted", "time cap")
#: The companion's count of the vehicle's measurements, once, right before the flight end:
#: ``"telemetry: <received> measurement samples received, <used> used by the controller; in the phases flown
#: under SP-PGC <received> received, <used> used"`` (in real time the control loop runs on the newest sample, so
#: fewer are used than received when it falls behind; the second pair is the control-period evidence, the first
#: the whole flight's, start-up waits included; logs written before the second pair have the first only).
TELEMETRY = "telemetry"
TELEMETRY_FLOWN = "in the phases flown under SP-PGC"  # the scope of the telemetry event's second counts


class LogLevel(IntEnum):
    """foxglove.Log levels."""

    UNKNOWN = 0
    DEBUG = 1
    INFO = 2
    WARNING = 3
    ERROR = 4
    FATAL = 5


class EventKind(Enum):
    TRACKING_START = TRACKING_START
    TRACKING_END = TRACKING_END
    FAILSAFE = FAILSAFE
    SAFETY = SAFETY
    COLLISION = COLLISION
    PHASE = PHASE
    FLIGHT_END = FLIGHT_END
    OTHER = "other"


def classify(text: str) -> EventKind:
    low = text.strip().lower()
    for kind in (
        EventKind.TRACKING_START,
        EventKind.TRACKING_END,
        EventKind.FAILSAFE,
        EventKind.SAFETY,
        EventKind.COLLISION,
        EventKind.PHASE,
        EventKind.FLIGHT_END,
    ):
        if low.startswith(kind.value):
            return kind
    return EventKind.OTHER


def level_of(level: int | str | LogLevel) -> LogLevel:
    """Accept a LogLevel, its integer, or a name such as 'info' / 'WARNING' / 'warn'."""
    if isinstance(level, str):
        key = level.strip().upper()
        key = {"WARN": "WARNING", "ERR": "ERROR", "CRITICAL": "FATAL"}.get(key, key)
        try:
            return LogLevel[key]
        except KeyError:
            raise ValueError(f"unknown log level {level!r}; expected one of {[m.name for m in LogLevel]}") from None
    return LogLevel(int(level))
