"""The shape of a flight from its events: phases, how it ended, whether it landed and disarmed.

Pure functions over the ``/events`` list (spgc_drone.log.events texts) and the metadata records, so the report
does not depend on how the reader loads them.

- Phases come from ``phase: <from> -> <to>`` events: the first phase (the first event's <from>) starts with
  the log, each <to> starts at its event and lasts until the next one, the last until the log ends. A log
  without phase events is one phase, ``flight``.
- Ground phases are the ones whose name says the vehicle is on, leaving or reaching the floor (connect,
  preflight, arming, takeoff/climb, land/descent, done, ...). Every other phase is airborne: there the floor
  is an obstacle like any other, and ground truth must cover it.
- The flight ended as its ``flight end: <outcome>: <reason>`` event says (exactly one is expected).
- A log that records an arming must also record ``landed`` and ``disarmed`` after the last arming. A log with
  no arming at all is a segment flown in the air (the in-process harness, the arm runner): there is nothing
  to land or disarm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from spgc_drone.log import events as ev

GROUND_WORDS = ("connect", "preflight", "arming", "takeoff", "take-off", "take off", "climb", "land",
                "descen", "touchdown", "done", "abort", "disarm", "ground", "idle")
"""A phase whose name contains one of these is a ground phase (the vehicle on, leaving or reaching the floor)."""


@dataclass(frozen=True)
class Phase:
    name: str
    t0: float
    t1: float
    airborne: bool


@dataclass(frozen=True)
class FlightEnd:
    outcome: str  # one of events.FLIGHT_OUTCOMES, or the unparsed text
    reason: str
    t: float
    count: int  # how many flight-end events the log has (one expected)


@dataclass(frozen=True)
class FlightShape:
    phases: tuple[Phase, ...]
    from_events: bool  # False: no phase events, one phase for the whole log
    end: FlightEnd | None
    armed: bool  # the log records an arming
    landed: bool  # ... and a landing after the last arming
    disarmed: bool  # ... and a disarm after the last arming


def phase_starts(phases: Sequence[Phase]) -> np.ndarray:
    """Every phase's start time but the first's, for ``phase_index``."""
    return np.array([p.t0 for p in phases[1:]], float)


def phase_index(starts: np.ndarray, t: Any) -> Any:
    """The phase (its index) each time in ``t`` falls in, a phase holding [its t0, the next one's t0);
    ``starts`` from ``phase_starts``."""
    return np.searchsorted(starts, t, side="right")


def in_phase(t: np.ndarray, phase: Phase, last: bool) -> np.ndarray:
    """Which times fall in the phase: [t0, t1), and [t0, t1] for the flight's ``last`` phase."""
    return (t >= phase.t0) & ((t <= phase.t1) if last else (t < phase.t1))


def is_ground_phase(name: str) -> bool:
    low = name.lower()
    return any(word in low for word in GROUND_WORDS)


def _text_is(text: str, what: str) -> bool:
    low = text.strip().lower()
    return low == what or low.startswith(what + ":") or low.startswith(what + " ")


def is_arming(text: str) -> bool:
    return _text_is(text, ev.ARMED)


def parse_phase(text: str) -> tuple[str, str] | None:
    """``"phase: a -> b"`` -> ("a", "b"); None if the text is not of that form."""
    body = text.split(":", 1)[1] if ":" in text else ""
    if "->" not in body:
        return None
    a, b = body.split("->", 1)
    return a.strip(), b.strip()


def parse_flight_end(text: str) -> tuple[str, str]:
    """``"flight end: complete: mission complete"`` -> ("complete", "mission complete")."""
    body = text.split(":", 1)[1].strip() if ":" in text else ""
    low = body.lower()
    for outcome in sorted(ev.FLIGHT_OUTCOMES, key=len, reverse=True):
        if low.startswith(outcome):
            return outcome, body[len(outcome):].lstrip(" :")
    return body or "?", ""


def flight_shape(events: Sequence[Any], t_first: float, t_last: float) -> FlightShape:
    """The phases and ending of a flight from its events (objects with ``t``, ``text``, ``kind``)."""
    evs = sorted(events, key=lambda e: e.t)
    changes = [(e.t, p) for e in evs if e.kind is ev.EventKind.PHASE and (p := parse_phase(e.text)) is not None]
    phases: list[Phase] = []
    if changes:
        first = changes[0][1][0]
        starts = [(min(t_first, changes[0][0]), first)] + [(t, p[1]) for t, p in changes]
        for k, (t0, name) in enumerate(starts):
            t1 = starts[k + 1][0] if k + 1 < len(starts) else max(t_last, t0)
            phases.append(Phase(name, t0, t1, not is_ground_phase(name)))
    else:
        phases.append(Phase("flight", t_first, t_last, True))
    ends = [e for e in evs if e.kind is ev.EventKind.FLIGHT_END]
    end = None
    if ends:
        outcome, reason = parse_flight_end(ends[-1].text)
        end = FlightEnd(outcome, reason, ends[-1].t, len(ends))
    arm_times = [e.t for e in evs if _text_is(e.text, ev.ARMED)]
    armed = bool(arm_times)
    after = max(arm_times) if arm_times else -float("inf")
    landed = any(_text_is(e.text, ev.LANDED) and e.t >= after for e in evs)
    disarmed = any(_text_is(e.text, ev.DISARMED) and e.t >= after for e in evs)
    return FlightShape(tuple(phases), bool(changes), end, armed, landed, disarmed)


def recovered_from_crash(other_metadata: dict[str, dict[str, str]]) -> dict[str, str] | None:
    """The ``spgc.recovered`` mark of a file rebuilt from a cut-short log (None if it was not)."""
    from spgc_drone.log.recover import RECOVERED_METADATA

    mark = other_metadata.get(RECOVERED_METADATA)
    if mark is None or mark.get("was_complete") == "true":
        return None
    return mark
