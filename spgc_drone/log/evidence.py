"""The evidence behind a run's report, measured from whole arrays, and the verdict written from it.

``flight_evidence`` measures what ``spgc_drone.log.report`` describes; ``report_of`` turns the evidence into a
SafetyReport. The streamed report (``spgc_drone.log.report_stream``) gathers the same Evidence chunk by chunk
and writes its verdict with the same ``report_of``; the whole-array path stays the reference its tests check
against, and the fallback for logs whose times run backwards.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from spgc_drone.log import coverage as cv
from spgc_drone.log import phases as ph
from spgc_drone.log import theorem as th
from spgc_drone.log.events import EventKind
from spgc_drone.log.reader import RunLog

TOPIC_POSITION = "/control/position"
TOPIC_REFERENCE = "/reference"
TOPIC_TRUTH = "/truth"
TOPIC_TUBE = "/tube"
# what the report reads: the columns it judges (readers that load by field keep only these)
REPORT_FIELDS = {
    TOPIC_TRUTH: ("p", "v", "min_distance", "collision"),
    TOPIC_POSITION: ("e1", "e2", "P", "z_dot", "du", "x2dot_0", "eps_lo", "eps_hi", "violation"),
    TOPIC_REFERENCE: ("p_d",),
    TOPIC_TUBE: ("k_lo", "k_hi"),
}

TOUCHDOWN_SPEED_MAX = 2.0
"""m/s: a final touchdown faster than this is a crash, not a landing (the simulator's crash speed)."""
GROUND_TOLERANCE = 1e-3
"""m: the vehicle's centre within this of the floor plane is on the floor."""

VERDICTS = ("PASS", "FAIL", "INCOMPLETE")


@dataclass(frozen=True)
class AxisReport:
    axis: str
    eps_lo: float  # tightest bound seen in the judged samples, each side (positive numbers)
    eps_hi: float
    max_abs_e: float
    rms_e: float
    min_margin: float  # min over the judged samples of min(e + eps_lo, eps_hi - e); negative = outside
    t_min_margin: float
    inside_pct: float
    max_abs_e1: float | None  # the controller's measured e1, for comparison with the true error
    min_tube_margin: float | None


@dataclass(frozen=True)
class Incident:
    t: float
    text: str


@dataclass(frozen=True)
class PhaseReport:
    """One phase of the flight: what was judged in it and what went wrong there."""

    name: str
    t0: float
    t1: float
    airborne: bool
    samples: int  # unique ground-truth (or measured) samples in the phase
    judged: int  # of those, judged on e against the bound (the phase has a reference)
    max_abs_e: float | None
    min_margin: float | None
    min_clearance: float | None  # of the vehicle body: obstacles, and the floor when airborne
    floor: bool  # the floor counted in min_clearance
    problems: tuple[str, ...]


@dataclass(frozen=True)
class SafetyReport:
    path: str
    ok: bool
    reasons: tuple[str, ...]  # why not PASS: the failures first, then what is missing
    source: str  # "truth" or "measured"
    window: tuple[float, float]  # first and last judged sample
    window_source: str  # which phases were judged on e
    samples: int
    axes: tuple[AxisReport, ...]
    inside_pct: float  # samples with every axis inside its bound
    min_margin: float
    t_min_margin: float
    axis_min_margin: str
    min_tube_margin: float | None
    min_distance: float | None
    t_min_distance: float | None
    collisions: tuple[Incident, ...]
    failsafes: tuple[Incident, ...]
    safety_events: tuple[Incident, ...]
    violation_flags: int
    complete: bool
    mission: str
    seed: Any
    revision: str
    duration: float
    verdict: str = "INCOMPLETE"
    failures: tuple[str, ...] = ()
    missing: tuple[str, ...] = ()
    phases: tuple[PhaseReport, ...] = ()
    flight_end: str = ""
    segment: bool = False  # no arming in the log: a segment flown in the air
    recovered: bool = False
    min_distance_to: str = ""  # "obstacle" or "floor"
    floor_judged: str = ""
    touchdown_speed: float | None = None
    t_touchdown: float | None = None
    theorem1: th.Theorem1Check | None = None
    coverage: tuple[cv.PhaseCoverage, ...] = ()  # the judged phases' ground truth in time
    truth_period: float = 0.0  # the ground truth's nominal period (its median interval), s
    control: cv.ControlPeriods | None = None
    priority: str = ""  # the scheduling priority the flight ran at (metadata ``priority``), "" if not recorded
    placement: str = ""  # the CPU the companion shared with its simulator (metadata ``placement``), "" if none
    log_writer: str = ""  # the writer process that wrote the log file (metadata ``recorder``), "" if none

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def text(self) -> str:
        L = []
        L.append(f"SP-PGC run report: {self.path}")
        L.append(
            f"mission {self.mission}  seed {self.seed}  revision {self.revision}  log {self.duration:.2f} s"
            + ("" if self.complete else "  (TRUNCATED log)")
            + ("  (RECOVERED from a cut-short log)" if self.recovered else "")
        )
        L.append(f"flight: {self.flight_end or 'no flight-end event'}")
        if self.priority:
            L.append(f"priority: {self.priority}")
        if self.placement:
            L.append(f"placement: {self.placement}")
        if self.log_writer:
            L.append(f"log writer: {self.log_writer}")
        L.append(
            "error from "
            + (
                "ground truth (/truth.p - /reference.p_d)"
                if self.source == "truth"
                else "the controller's measured e1 (no ground truth in this log)"
            )
            + f" in {self.window_source}, {self.samples} samples"
        )
        L += self._phase_lines() + self._axis_lines()
        if self.axes:
            L.append("")
            L.append(
                f"inside the bound on every axis: {self.inside_pct:.3f} % of samples; tightest margin "
                f"{self.min_margin:.4f} m on {self.axis_min_margin} at {self.t_min_margin:.3f} s"
            )
        if self.min_tube_margin is not None:
            L.append(f"tube (planner's free space minus d_q): min margin {self.min_tube_margin:.4f} m")
        if self.min_distance is not None:
            L.append(
                f"clearance: min distance of the vehicle body {self.min_distance:.4f} m at "
                f"{self.t_min_distance:.3f} s, to {self.min_distance_to or 'an obstacle'} (ground truth); "
                f"{self.floor_judged}"
            )
        if self.touchdown_speed is not None:
            kind = "a landing" if self.touchdown_speed <= TOUCHDOWN_SPEED_MAX else "a CRASH"
            L.append(
                f"touchdown: {self.touchdown_speed:.2f} m/s at {self.t_touchdown:.3f} s ({kind}: the limit is "
                f"{TOUCHDOWN_SPEED_MAX:g} m/s)"
            )
        L.append("collisions: " + (", ".join(f"{c.text} at {c.t:.3f} s" for c in self.collisions) or "none"))
        L.append("failsafes: " + (", ".join(f"{c.text} at {c.t:.3f} s" for c in self.failsafes) or "none"))
        L.append(
            "safety events: "
            + (", ".join(f"{c.text} at {c.t:.3f} s" for c in self.safety_events) or "none")
            + f"; controller violation flags: {self.violation_flags}"
        )
        if self.theorem1 is not None:
            L.append(self.theorem1.line())
        L += self._coverage_lines()
        L.append(self.verdict_line())
        return "\n".join(L)

    def _coverage_lines(self) -> list[str]:
        L = []
        if self.coverage:
            c = self.coverage
            worst = max(c, key=lambda r: r.max_gap)
            ends = max(max(r.start_gap, r.end_gap) for r in c)
            bad = sum(1 for r in c if r.problem)
            L.append(f"ground-truth coverage of the judged phases (nominal {self.truth_period * 1e3:.3f} ms): "
                     f"{sum(r.present for r in c)} samples of {sum(r.expected for r in c)} expected, largest gap "
                     f"{worst.max_gap * 1e3:.3f} ms ({worst.name} at {worst.t_gap:.3f} s), phase ends within "
                     f"{ends * 1e3:.3f} ms; " + (f"{bad} phase(s) NOT covered" if bad else "every phase covered"))
        if self.control is not None:
            L.append(self.control.line())
        return L

    def _phase_lines(self) -> list[str]:
        if not self.phases:
            return []
        L = ["", f"{'phase':<16} {'from - to (s)':>17} {'samples':>8} {'max|e|':>8} {'min mrg':>8} "
             f"{'clear':>8}  judged"]
        for p in self.phases:
            cells = " ".join(_cell(v, 8) for v in (p.max_abs_e, p.min_margin, p.min_clearance))
            what = ("e, " if p.judged else "") + "clearance" + (" + floor" if p.floor else "")
            tail = "; ".join(p.problems)
            L.append(f"{p.name[:16]:<16} {f'{p.t0:.2f} - {p.t1:.2f}':>17} {p.samples:>8} {cells}  {what}"
                     + (f"  ** {tail}" if tail else ""))
        return L

    def _axis_lines(self) -> list[str]:
        if not self.axes:
            return []
        L = ["", f"{'axis':<5} {'bound [-lo, +hi]':>18} {'max|e|':>9} {'RMS':>9} {'min margin (at s)':>21} "
             f"{'inside %':>9} {'max|e1|':>9} {'tube mrg':>9}"]
        for a in self.axes:
            L.append(
                f"{a.axis:<5} {f'[-{a.eps_lo:.4f}, +{a.eps_hi:.4f}]':>18} {a.max_abs_e:9.4f} "
                f"{a.rms_e:9.4f} {f'{a.min_margin:.4f} ({a.t_min_margin:.3f})':>21} {a.inside_pct:9.3f} "
                f"{_cell(a.max_abs_e1, 9)} {_cell(a.min_tube_margin, 9)}"
            )
        return L

    def verdict_line(self) -> str:
        src = "ground truth" if self.source == "truth" else "measured e1"
        if self.verdict == "PASS":
            what = ("a complete segment flown in the air (flight end: complete; no take-off or landing in the log)"
                    if self.segment else "a complete flight (flight end: complete, landed and disarmed)")
            return (
                f"VERDICT: PASS - {what}; strictly inside the bound at all {self.samples} samples of "
                f"{self.window_source} ({src}), no collision, no failsafe"
            )
        if self.verdict == "FAIL":
            extra = f" (and incomplete: {'; '.join(self.missing)})" if self.missing else ""
            return "VERDICT: FAIL - " + "; ".join(self.failures) + extra
        judged = (f"; what the log holds shows no failure ({self.samples} samples inside the bound)"
                  if self.samples else "")
        return "VERDICT: INCOMPLETE - no PASS on this evidence: " + "; ".join(self.missing) + judged


def _cell(value: float | None, width: int) -> str:
    """A number of the report's tables (4 decimals), or '-' when there is none."""
    return f"{value:{width}.4f}" if value is not None else f"{'-':>{width}}"


def axis_names(m: int, kind: str | None = None) -> list[str]:
    """Task-space axes: x, y, z (NED) for the drone, x, y of the tool tip in the arm's plane; e1..em otherwise.

    The arm's error is the tool-tip position error in metres (the controller is kinematics-free: it works in
    task space), not a joint angle.
    """
    if m <= 3:
        return ["x", "y", "z"][:m]
    return [f"e{i + 1}" for i in range(m)]


def _hold(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Zero-order hold of values (N, k) sampled at t_src onto t (before the first sample: the first)."""
    idx = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, len(t_src) - 1)
    return values[idx]


def _interp(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, t_src, values[:, k]) for k in range(values.shape[1])])


def _episodes(t: np.ndarray, flag: np.ndarray) -> list[float]:
    """Start times of each run of True in flag."""
    f = np.asarray(flag, dtype=bool)
    starts = np.flatnonzero(f & ~np.concatenate([[False], f[:-1]]))
    return t[starts].tolist()


def tracking_window(run: RunLog) -> tuple[float, float, str]:
    starts = [e.t for e in run.events if e.kind is EventKind.TRACKING_START]
    ends = [e.t for e in run.events if e.kind is EventKind.TRACKING_END]
    if starts:
        t0 = min(starts)
        later = [t for t in ends if t >= t0]
        return t0, (max(later) if later else run.end_time), "tracking events"
    return run.start_time, run.end_time, "whole run"


def _bounds_from(pos: dict[str, np.ndarray] | None, meta: dict[str, Any], t: np.ndarray,
                 m: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The bound (-eps_lo, eps_hi) at times t: /control/position's, held between samples, else the metadata's."""
    if pos is not None and "eps_lo" in pos and "eps_hi" in pos and pos["eps_lo"].ndim == 2 \
            and pos["eps_lo"].shape[1] == m:
        return _hold(pos["t"], pos["eps_lo"], t), _hold(pos["t"], pos["eps_hi"], t)
    if "eps_lo" in meta and "eps_hi" in meta:
        lo = np.broadcast_to(np.asarray(meta["eps_lo"], float), (m,))
        hi = np.broadcast_to(np.asarray(meta["eps_hi"], float), (m,))
        return np.tile(lo, (len(t), 1)), np.tile(hi, (len(t), 1))
    return None


def _bounds(run: RunLog, t: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray] | None:
    return _bounds_from(run.series(TOPIC_POSITION) if run.has(TOPIC_POSITION) else None, run.metadata, t, m)


@dataclass
class FlightData:
    """Everything the report reads, as per-topic arrays (``series`` dicts) and the events and metadata."""

    truth: dict[str, np.ndarray] | None
    pos: dict[str, np.ndarray] | None
    ref: dict[str, np.ndarray] | None
    tube: dict[str, np.ndarray] | None
    events: list
    metadata: dict[str, Any]
    other_metadata: dict[str, dict[str, str]]
    complete: bool
    t_first: float
    t_last: float


def unique_times(series: dict[str, np.ndarray] | None) -> dict[str, np.ndarray] | None:
    """A series with one sample per time (the first), in time order: repeated samples count once."""
    if series is None or "t" not in series or not len(series["t"]):
        return series
    t = np.asarray(series["t"], float)
    if np.all(np.diff(t) > 0):
        return series
    _, idx = np.unique(t, return_index=True)
    n = len(t)
    return {k: (np.asarray(v)[idx] if np.ndim(v) >= 1 and len(v) == n else v) for k, v in series.items()}


def load_flight(run: RunLog) -> FlightData:
    """Read what the report needs through the reader's API (one pass over the file)."""
    run.load(REPORT_FIELDS)  # one pass over the chunks

    def get(topic: str) -> dict[str, np.ndarray] | None:
        return run.series(topic) if run.has(topic) else None

    truth, pos, ref, tube = (get(t) for t in (TOPIC_TRUTH, TOPIC_POSITION, TOPIC_REFERENCE, TOPIC_TUBE))
    events = list(run.events)
    times = [float(s["t"][k]) for s in (truth, pos, ref) if s is not None and len(s["t"]) for k in (0, -1)]
    times += [e.t for e in events]
    t_first, t_last = (min(times), max(times)) if times else (run.start_time, run.end_time)
    return FlightData(unique_times(truth), pos, ref, tube, events, run.metadata, run.other_metadata,
                      run.complete, t_first, t_last)


def _world(meta: dict[str, Any]):
    from spgc_drone.log.metadata import world_from_dict

    return world_from_dict(meta["world"]) if meta.get("world") else None


def _obstacle_clearance(data: FlightData) -> np.ndarray | None:
    """Per truth sample: the body's distance to obstacles and walls (the floor apart), m."""
    truth = data.truth
    if truth is None or not len(truth["t"]):
        return None
    if "min_distance" in truth:
        return np.asarray(truth["min_distance"], float).reshape(len(truth["t"]), -1).min(axis=1)
    p = truth.get("p")
    world = _world(data.metadata)
    if world is None or p is None or p.shape[1] != 3:
        return None
    from sim.physics.collision import without_floor

    return without_floor(world).signed_distance(p) - float(data.metadata.get("d_q", 0.0))


def _ground_z(data: FlightData) -> float | None:
    """The floor plane z (NED, the world box's bounds_hi z) of a drone log with 3-D ground truth."""
    world = data.metadata.get("world")
    truth = data.truth
    if (not world or data.metadata.get("kind") == "arm" or truth is None or "p" not in truth
            or np.ndim(truth["p"]) != 2 or truth["p"].shape[1] != 3):
        return None
    return float(np.asarray(world["bounds_hi"], float)[2])


def _touchdown(data: FlightData, ground_z: float) -> tuple[float, float] | None:
    """(t, speed) of the final touchdown: the vehicle on the floor from then until the log ends."""
    t, p = data.truth["t"], data.truth["p"]
    on = p[:, 2] >= ground_z - GROUND_TOLERANCE
    if not len(t) or not on[-1] or on.all():
        return None
    k = int(np.flatnonzero(~on)[-1])  # last sample in the air
    v = data.truth.get("v")
    speed = float(np.linalg.norm(v[k])) if v is not None else float("nan")
    if v is None and k > 0:
        speed = float(np.linalg.norm(p[k] - p[k - 1]) / max(t[k] - t[k - 1], 1e-9))
    return float(t[k + 1]), speed


@dataclass
class Evidence:
    """What the verdict is built from: the flight's samples reduced to numbers (by the full-array path,
    ``flight_evidence``, or chunk by chunk, spgc_drone.log.report_stream). ``report_of`` turns it into the
    report; the two paths give the same evidence."""

    source: str  # "truth", "measured" or "none"
    names: list[str]
    judged_phase: list[int]  # samples judged on e in each phase
    samples: int
    window: tuple[float, float] | None  # first and last judged sample
    no_bound: bool = False
    axes: tuple[AxisReport, ...] = ()
    inside_pct: float = 0.0
    min_margin: float = float("nan")
    t_min_margin: float = float("nan")
    axis_min_margin: str = "-"
    first_outside: float | None = None
    min_tube: float | None = None
    violations: int = 0
    phase_e: list[tuple[float, float] | None] = dataclasses.field(default_factory=list)  # (max|e|, min margin)
    floor: bool = False  # the floor counted in the airborne phases
    floor_judged: str = ""
    dmin: float | None = None
    t_dmin: float | None = None
    dmin_to: str = ""
    obstacle_min: tuple[float, float] | None = None  # (clearance to obstacles, t) at its minimum
    floor_min: tuple[float, float] | None = None  # (clearance to the floor while airborne, t) at its minimum
    phase_truth: list[int] = dataclasses.field(default_factory=list)  # unique ground-truth samples per phase
    phase_clear: list[tuple[float, bool] | None] = dataclasses.field(default_factory=list)  # (min, obstacle < 0)
    truth_collisions: list[float] = dataclasses.field(default_factory=list)  # episode starts
    touchdown: tuple[float, float] | None = None
    has_truth: bool = False
    step: float = 0.0  # median ground-truth sample time
    first_data: list[float] = dataclasses.field(default_factory=list)  # first /truth and /control/position t
    theorem1: th.Theorem1Check | None = None
    coverage: cv.Coverage | None = None  # of the judged ground-truth samples (source "truth")
    periods: dict[int, int] = dataclasses.field(default_factory=dict)  # controller periods in command, us -> n


def floor_plan(shape: ph.FlightShape, ground_z: float | None) -> tuple[bool, str]:
    """Whether the floor counts in the airborne phases, and the report's words for it."""
    if ground_z is None:
        return False, "the floor not judged (no floor in this log's world)"
    if not (shape.from_events or not shape.armed):
        return False, "the floor not judged (no phase events: take-off and landing cannot be told apart)"
    if shape.from_events:
        return True, ("the floor counted in the airborne phases ("
                      + ", ".join(dict.fromkeys(p.name for p in shape.phases if p.airborne)) + ")")
    return True, "the floor counted throughout (a segment flown in the air)"


def error_source(has_truth_p: bool, has_ref_pd: bool, has_e1: bool) -> str:
    source = "truth" if has_truth_p and has_ref_pd else "measured"
    return "none" if source == "measured" and not has_e1 else source


def theorem_law(meta: dict[str, Any], eps0: tuple[np.ndarray, np.ndarray] | None) -> th.LawFlown | str:
    """The law flown, with the bound of the first controller sample."""
    return th.law_from_metadata(meta, eps0[0], eps0[1]) if eps0 is not None else "no bound eps recorded"


def judge_flight(data: FlightData, path: str, duration: float) -> SafetyReport:
    """The report of a flight from its full arrays (see module docstring): the reference the streamed report
    is checked against."""
    shape = ph.flight_shape(data.events, data.t_first, data.t_last)
    return report_of(flight_evidence(data, shape), data, shape, path, duration)


def flight_evidence(data: FlightData, shape: ph.FlightShape) -> Evidence:
    """The evidence of a flight from its full arrays: every sample in memory at once."""
    source, t, e, judged_phase, pos_use = _judged_error(data, shape)
    m = e.shape[1] if e is not None and e.ndim == 2 else 0
    names = axis_names(m, data.metadata.get("kind"))
    ev = Evidence(source, names, judged_phase, int(len(t)), (float(t[0]), float(t[-1])) if len(t) else None)
    ev.phase_e = [None] * len(shape.phases)
    if e is not None and len(t):
        _bound_evidence(ev, data, shape, t, e, pos_use)
        if source == "truth":
            ev.coverage = cv.Coverage()
            ev.coverage.add(t, ph.phase_index(ph.phase_starts(shape.phases), t))
    pos = data.pos
    if pos is not None and pos_use is not None:
        cv.count_periods(ev.periods, pos["t"], pos_use, None)
    if pos is not None and "violation" in pos:
        ev.violations = int(np.count_nonzero(pos["violation"][pos_use]))
    _clearance_evidence(ev, data, shape)
    if pos is not None and m:
        eps = _bounds_from(pos, data.metadata, pos["t"][:1], m) if len(pos["t"]) else None
        eps = (eps[0][0], eps[1][0]) if eps is not None else None
        judged_names = [p.name for k, p in enumerate(shape.phases) if judged_phase[k]]
        ev.theorem1 = th.check_theorem1(pos, theorem_law(data.metadata, eps), pos_use, names,
                                        ", ".join(dict.fromkeys(judged_names)))
    return ev


def _judged_error(data: FlightData, shape: ph.FlightShape):
    """(source, t, e, judged samples per phase, which /control/position samples count): the error in the phases
    with a reference, from the truth (or the measured e1), at coverage.judged_samples."""
    truth, pos, ref = data.truth, data.pos, data.ref
    source = error_source(truth is not None and "p" in truth, ref is not None and "p_d" in ref,
                          pos is not None and "e1" in pos)
    driver = truth["t"] if source == "truth" and truth is not None else (
        pos["t"] if source == "measured" and pos is not None else None)
    picked, pos_use = cv.judged_samples(shape.phases, source, driver, ref["t"] if ref is not None else None,
                                        pos["t"] if pos is not None else None)
    idx = np.concatenate(picked) if picked else np.zeros(0, np.int64)
    judged_phase = [int(p.size) for p in picked]
    if driver is None or not idx.size:
        return source, np.zeros(0), None, judged_phase, pos_use
    t = driver[idx]
    if source == "truth":
        return source, t, truth["p"][idx] - _interp(ref["t"], ref["p_d"], t), judged_phase, pos_use
    return source, t, pos["e1"][idx], judged_phase, pos_use


def _bound_evidence(ev: Evidence, data: FlightData, shape: ph.FlightShape, t: np.ndarray, e: np.ndarray,
                    pos_use) -> None:
    """Per axis and per phase: max |e|, RMS, the margin to the bound and to the tube, inside %."""
    pos, m, names, n_ph = data.pos, e.shape[1], ev.names, len(shape.phases)
    bounds = _bounds_from(pos, data.metadata, t, m)
    if bounds is None:
        ev.no_bound = True
        lo = hi = np.full_like(e, np.inf)
    else:
        lo, hi = bounds
    margin = np.minimum(e + lo, hi - e)
    inside = (e > -lo) & (e < hi)
    tube_margin = _tube_margin(data, t, e, m)
    if tube_margin is not None:
        ev.min_tube = float(tube_margin.min())
    e1_abs = None
    if pos is not None and "e1" in pos and pos["e1"].ndim == 2 and pos["e1"].shape[1] == m and pos_use.any():
        e1_abs = np.abs(pos["e1"][pos_use]).max(axis=0)
    axes = []
    for k in range(m):
        j = int(np.argmin(margin[:, k]))
        axes.append(
            AxisReport(
                axis=names[k],
                eps_lo=float(lo[:, k].min()),
                eps_hi=float(hi[:, k].min()),
                max_abs_e=float(np.abs(e[:, k]).max()),
                rms_e=float(np.sqrt(np.mean(e[:, k] ** 2))),
                min_margin=float(margin[j, k]),
                t_min_margin=float(t[j]),
                inside_pct=float(100.0 * inside[:, k].mean()),
                max_abs_e1=None if e1_abs is None else float(e1_abs[k]),
                min_tube_margin=None if tube_margin is None else float(tube_margin[:, k].min()),
            )
        )
    ev.axes = tuple(axes)
    all_inside = inside.all(axis=1)
    ev.inside_pct = float(100.0 * all_inside.mean())
    flat = int(np.argmin(margin))
    jrow, kcol = divmod(flat, m)
    ev.min_margin, ev.t_min_margin, ev.axis_min_margin = float(margin[jrow, kcol]), float(t[jrow]), names[kcol]
    if not all_inside.all():
        ev.first_outside = float(t[np.argmax(~all_inside)])
    for k, phase in enumerate(shape.phases):
        if ev.judged_phase[k]:
            sel = ph.in_phase(t, phase, k == n_ph - 1)
            ev.phase_e[k] = (float(np.abs(e[sel]).max()), float(margin[sel].min()))


def _tube_margin(data: FlightData, t: np.ndarray, e: np.ndarray, m: int) -> np.ndarray | None:
    """The error's margin to the planner's tube (k_lo, k_hi held between samples) where the tube is logged."""
    tube = data.tube
    if tube is None or tube.get("k_lo") is None or tube["k_lo"].ndim != 2 or tube["k_lo"].shape[1] != m:
        return None
    tsel = (t >= tube["t"][0]) & (t <= tube["t"][-1])
    if not tsel.any():
        return None
    k_lo, k_hi = _hold(tube["t"], tube["k_lo"], t[tsel]), _hold(tube["t"], tube["k_hi"], t[tsel])
    return np.minimum(e[tsel] + k_lo, k_hi - e[tsel])


def _clearance_evidence(ev: Evidence, data: FlightData, shape: ph.FlightShape) -> None:
    """Clearance: obstacles everywhere, the floor in airborne phases; collisions, touchdown, truth coverage."""
    truth, meta, n_ph = data.truth, data.metadata, len(shape.phases)
    clear_obs = _obstacle_clearance(data)
    ground_z = _ground_z(data)
    ev.floor, ev.floor_judged = floor_plan(shape, ground_z)
    clear_floor = None
    if ev.floor:
        d_q = float(meta.get("d_q", 0.0))
        clear_floor = np.where(_floor_counts(truth, shape, ground_z), ground_z - truth["p"][:, 2] - d_q, np.inf)
    clear = clear_obs
    if clear_floor is not None:
        clear = clear_floor if clear is None else np.minimum(clear, clear_floor)
    if clear is not None and len(clear) and np.isfinite(clear).any():
        kmin = int(np.argmin(clear))
        ev.dmin, ev.t_dmin = float(clear[kmin]), float(truth["t"][kmin])
        ev.dmin_to = "the floor" if clear_floor is not None and clear_floor[kmin] <= ev.dmin else "an obstacle"
    if truth is not None and "collision" in truth:
        ev.truth_collisions = _episodes(truth["t"], truth["collision"])
    if clear_obs is not None and len(clear_obs):
        k = int(np.argmin(clear_obs))
        ev.obstacle_min = (float(clear_obs[k]), float(truth["t"][k]))
    if clear_floor is not None and len(clear_floor):
        k = int(np.argmin(clear_floor))
        ev.floor_min = (float(clear_floor[k]), float(truth["t"][k]))
    ev.touchdown = _touchdown(data, ground_z) if ground_z is not None and shape.armed else None
    ev.first_data = [float(s["t"][0]) for s in (truth, data.pos) if s is not None and len(s["t"])]
    truth_t = truth["t"] if truth is not None else None
    ev.has_truth = truth_t is not None
    ev.step = float(np.median(np.diff(truth_t))) if truth_t is not None and len(truth_t) > 1 else 0.0
    ev.phase_truth = [0] * n_ph
    ev.phase_clear = [None] * n_ph
    if truth_t is None:
        return
    for k, phase in enumerate(shape.phases):
        sel = ph.in_phase(truth_t, phase, k == n_ph - 1)
        ev.phase_truth[k] = int(sel.sum())
        if clear is not None and sel.any() and np.isfinite(clear[sel]).any():
            ev.phase_clear[k] = (float(clear[sel].min()), bool(clear_obs is not None and clear_obs[sel].min() < 0))


def _floor_counts(truth: dict[str, np.ndarray], shape: ph.FlightShape, ground_z: float) -> np.ndarray:
    """The truth samples where the floor is an obstacle: airborne phases, between the lift-off and the final
    touchdown (resting on the floor before or after is no contact)."""
    n_ph = len(shape.phases)
    mask = np.zeros(len(truth["t"]), bool)
    for k, phase in enumerate(shape.phases):
        if phase.airborne:
            mask |= ph.in_phase(truth["t"], phase, k == n_ph - 1)
    off = np.flatnonzero(truth["p"][:, 2] < ground_z - GROUND_TOLERANCE)
    flying = np.zeros(len(truth["t"]), bool)
    if off.size:
        flying[off[0]:off[-1] + 1] = True
    return mask & flying


def _error_findings(ev: Evidence, failures: list[str], missing: list[str]) -> None:
    if ev.source == "none":
        missing.append("nothing to judge: the log has neither /truth with /reference nor /control/position")
    elif not ev.samples:
        missing.append("no samples to judge against the bound (no phase with a reference and samples)")
    if ev.no_bound:
        missing.append("no bound eps recorded (/control/position eps_lo/eps_hi or metadata)")
    if ev.first_outside is not None:
        failures.append(
            f"left the bound: {100.0 - ev.inside_pct:.3f} % of samples outside, first at {ev.first_outside:.3f} s, "
            f"worst {ev.min_margin:.4f} m on {ev.axis_min_margin} at {ev.t_min_margin:.3f} s"
        )
    if ev.min_tube is not None and ev.min_tube <= 0:
        failures.append(f"left the planned tube: margin {ev.min_tube:.4f} m")
    if ev.violations:
        failures.append(f"controller flagged {ev.violations} bound violations (measured e1)")


def _contact_findings(ev: Evidence, collisions: list[Incident], failures: list[str]) -> None:
    if collisions:
        failures.append(f"{len(collisions)} collision record(s), first at {collisions[0].t:.3f} s")
    if ev.obstacle_min is not None and ev.obstacle_min[0] < 0 and not collisions:
        failures.append(f"vehicle body inside an obstacle: distance {ev.obstacle_min[0]:.4f} m at "
                        f"{ev.obstacle_min[1]:.3f} s")
    if ev.floor_min is not None and ev.floor_min[0] < 0:
        failures.append(f"vehicle body within d_q of the floor while airborne: {ev.floor_min[0]:.4f} m at "
                        f"{ev.floor_min[1]:.3f} s")
    touch = ev.touchdown
    if touch is not None and touch[1] > TOUCHDOWN_SPEED_MAX:
        failures.append(f"hard touchdown: {touch[1]:.2f} m/s at {touch[0]:.3f} s (a crash, over "
                        f"{TOUCHDOWN_SPEED_MAX:g} m/s)")


def _failsafe_findings(data: FlightData, ev: Evidence, failures: list[str],
                       missing: list[str]) -> tuple[Incident, ...]:
    failsafes = tuple(Incident(e.t, e.text) for e in data.events if e.kind is EventKind.FAILSAFE)
    # Before the arming (or, in a segment, before any data) nothing has flown: a failsafe there ends a flight
    # that never began, which is missing evidence, not a broken guarantee.
    arm_t = [e.t for e in data.events if ph.is_arming(e.text)]
    began = min(arm_t) if arm_t else (min(ev.first_data) if ev.first_data else math.inf)
    flown_fs = [f for f in failsafes if f.t >= began]
    if flown_fs:
        failures.append(f"{len(flown_fs)} failsafe(s), first '{flown_fs[0].text}' at {flown_fs[0].t:.3f} s")
    for f in failsafes:
        if f.t < began:
            missing.append(f"the flight never began: '{f.text}' at {f.t:.3f} s")
    return failsafes


def _coverage_findings(ev: Evidence, data: FlightData, shape: ph.FlightShape, missing: list[str]
                       ) -> tuple[list[cv.PhaseCoverage], cv.ControlPeriods | None]:
    """The judged phases' coverage by ground truth (a gap: INCOMPLETE, never FAIL) and the control periods."""
    control = cv.control_periods(ev.periods, [e.text for e in data.events], data.metadata)
    if ev.coverage is None:
        return [], control
    end_period = max(ev.step, control.median if control is not None else 0.0)
    coverage = cv.phase_coverage(ev.coverage, shape.phases, ev.step, end_period)
    missing += [c.problem for c in coverage if c.problem]
    return coverage, control


def _phase_rows(ev: Evidence, shape: ph.FlightShape, collisions: list[Incident], failsafes: tuple[Incident, ...],
                missing: list[str], coverage: list[cv.PhaseCoverage]) -> list[PhaseReport]:
    rows: list[PhaseReport] = []
    gaps = {(c.name, c.t0) for c in coverage if c.problem}
    n_ph = len(shape.phases)
    for k, phase in enumerate(shape.phases):
        last = k == n_ph - 1
        problems: list[str] = []
        n_truth = ev.phase_truth[k] if ev.has_truth else 0
        mx = mg = cl = None
        if ev.phase_e[k] is not None:
            mx, mg = ev.phase_e[k]
            if mg <= 0:
                problems.append("left the bound")
        if ev.phase_clear[k] is not None:
            cl, obstacle = ev.phase_clear[k]
            if cl < 0:
                problems.append("body inside an obstacle" if obstacle else "body within d_q of the floor")
        n_col = sum(1 for c in collisions if phase.t0 <= c.t < phase.t1 or (last and c.t >= phase.t0))
        n_fs = sum(1 for c in failsafes if phase.t0 <= c.t < phase.t1 or (last and c.t >= phase.t0))
        if n_col:
            problems.append(f"{n_col} collision(s)")
        if n_fs:
            problems.append(f"{n_fs} failsafe(s)")
        if (phase.name, float(phase.t0)) in gaps:
            problems.append("gap in ground truth")
        if ev.has_truth and phase.airborne and not n_truth and ev.step > 0 and phase.t1 - phase.t0 > 2.0 * ev.step:
            problems.append("no ground truth")
            missing.append(f"phase {phase.name} ({phase.t0:.2f}-{phase.t1:.2f} s) has no ground-truth samples")
        rows.append(PhaseReport(phase.name, float(phase.t0), float(phase.t1), phase.airborne,
                                n_truth if ev.has_truth else ev.judged_phase[k], ev.judged_phase[k], mx, mg, cl,
                                bool(ev.floor and phase.airborne), tuple(problems)))
    return rows


def _completeness(data: FlightData, shape: ph.FlightShape, missing: list[str]) -> tuple[str, dict | None]:
    """What is missing for a PASS besides the samples; the flight-end line and the recovery mark."""
    end = shape.end
    if end is None:
        missing.append("no flight-end event (the flight did not finish: killed, crashed, or an older log)")
        flight_end = ""
    else:
        flight_end = f"{end.outcome}" + (f" ({end.reason})" if end.reason else "") + f" at {end.t:.3f} s"
        if end.outcome != "complete":
            missing.append(f"the flight ended {end.outcome}" + (f": {end.reason}" if end.reason else ""))
        if end.count > 1:
            missing.append(f"{end.count} flight-end events (one expected): the log holds more than one flight")
    if shape.armed and not (shape.landed and shape.disarmed):
        missing.append("not " + " and ".join(w for w, ok in (("landed", shape.landed), ("disarmed", shape.disarmed))
                                             if not ok) + " after the last arming")
    if shape.armed and not shape.from_events:
        missing.append("no phase events: the flight cannot be judged phase by phase")
    mark = ph.recovered_from_crash(data.other_metadata)
    if mark is not None:
        missing.append(f"the log was rebuilt by `spgc log recover` from a cut-short file ({mark.get('source', '?')})")
    if not data.complete:
        missing.append("the log is truncated (the run did not finish cleanly; see `spgc log recover`)")
    if flight_end and shape.armed:
        flight_end += "; " + ("landed and disarmed" if shape.landed and shape.disarmed else "NOT landed and disarmed")
    elif flight_end and any(s is not None and len(s["t"]) for s in (data.truth, data.pos)):
        flight_end += "; a segment flown in the air (no arming, nothing to land)"
    elif flight_end:
        flight_end += "; nothing flown (no arming and no vehicle data in the log)"
    return flight_end, mark


def report_of(ev: Evidence, data: FlightData, shape: ph.FlightShape, path: str, duration: float) -> SafetyReport:
    """The report and its verdict from the evidence (``data`` for its events, metadata and completeness)."""
    meta = data.metadata
    failures: list[str] = []
    missing: list[str] = []
    judged_names = [p.name for k, p in enumerate(shape.phases) if ev.judged_phase[k]]
    window_source = ("the phases with a reference: " + ", ".join(dict.fromkeys(judged_names))
                     if shape.from_events else "the whole log") if judged_names else "no phase"
    _error_findings(ev, failures, missing)
    collisions = [Incident(c, "collision (ground truth)") for c in ev.truth_collisions]
    collisions += [Incident(e.t, e.text) for e in data.events if e.kind is EventKind.COLLISION]
    collisions.sort(key=lambda c: c.t)
    _contact_findings(ev, collisions, failures)
    failsafes = _failsafe_findings(data, ev, failures, missing)
    safety = tuple(Incident(e.t, e.text) for e in data.events if e.kind is EventKind.SAFETY)
    coverage, control = _coverage_findings(ev, data, shape, missing)
    rows = _phase_rows(ev, shape, collisions, failsafes, missing, coverage)
    flight_end, mark = _completeness(data, shape, missing)
    verdict = "FAIL" if failures else ("INCOMPLETE" if missing else "PASS")
    touch = ev.touchdown
    return SafetyReport(
        path=path,
        ok=verdict == "PASS",
        reasons=tuple(failures + missing),
        source="measured" if ev.source == "none" else ev.source,
        window=ev.window if ev.window is not None else (float(data.t_first), float(data.t_last)),
        window_source=window_source,
        samples=ev.samples,
        axes=ev.axes,
        inside_pct=ev.inside_pct,
        min_margin=ev.min_margin,
        t_min_margin=ev.t_min_margin,
        axis_min_margin=ev.axis_min_margin,
        min_tube_margin=ev.min_tube,
        min_distance=ev.dmin,
        t_min_distance=ev.t_dmin,
        collisions=tuple(collisions),
        failsafes=failsafes,
        safety_events=safety,
        violation_flags=ev.violations,
        complete=data.complete,
        mission=str(meta.get("name") or meta.get("mission_name") or "?"),
        seed=meta.get("seed"),
        revision=str(meta.get("code_revision", "unknown")),
        duration=duration,
        verdict=verdict,
        failures=tuple(failures),
        missing=tuple(missing),
        phases=tuple(rows),
        flight_end=flight_end,
        segment=not shape.armed,
        recovered=mark is not None,
        min_distance_to=ev.dmin_to,
        floor_judged=ev.floor_judged,
        touchdown_speed=None if touch is None else touch[1],
        t_touchdown=None if touch is None else touch[0],
        theorem1=ev.theorem1,
        coverage=tuple(coverage),
        truth_period=ev.step,
        control=control,
        priority=_meta_text(meta, "priority"),
        placement=_meta_text(meta, "placement"),
        log_writer=_writer_text(meta),
    )


def _writer_text(meta: dict) -> str:
    """A writer process of its own wrote the log file (on which CPUs), from the recorder's metadata; "" where the
    recording process wrote it, as every log did before."""
    rec = meta.get("recorder")
    if not isinstance(rec, dict) or rec.get("writer") != "process":
        return ""
    cpus = rec.get("writer_cpus") or []
    where = f", on CPU{'s' if len(cpus) > 1 else ''} {', '.join(map(str, cpus))}" if cpus else ""
    return f"a process of its own{where}"


def _meta_text(meta: dict, key: str) -> str:
    """The one-line ``text`` of a metadata record (priority, placement), "" where the log has none."""
    record = meta.get(key)
    return str(record.get("text", "")) if isinstance(record, dict) else ""
