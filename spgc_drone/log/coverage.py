"""What the judged samples cover: how each judged phase is covered in time by its ground truth, and the periods
the controller ran at. Folded block by block in time order, once for the three readers of a log (the whole
arrays of evidence.py, the one pass of report_pass.py, the two passes of report_stream.py), so they cannot
drift apart; the verdict's rule (GAP_PERIODS) is here too.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from spgc_drone.log import events as ev
from spgc_drone.log import phases as ph


def _runs(phase_idx: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Starts and phase numbers of the runs of one phase in a block (samples are in time order)."""
    starts = np.concatenate([[0], np.flatnonzero(np.diff(phase_idx)) + 1])
    return starts, phase_idx[starts].tolist()


GAP_PERIODS = 2.5
"""A stretch of a judged phase with no judged ground-truth sample for longer than this many nominal periods
leaves the bound unproven there (the verdict is INCOMPLETE, never FAIL). Why a count of periods and not a
margin argument: over a gap g the error moves by up to sup|e_dot| g, and sup|e_dot| inside the gap is bounded
only by the vehicle's acceleration, which the log does not state; the samples T apart are the resolution the
whole claim rests on (it is a claim at the samples), so a gap is accepted only while it is about that
resolution: one lost sample (2 T) is, two in a row (3 T) are not. At the phase's ends the nominal period is
the larger of the truth's and the controller's: a phase begins and ends at a controller sample, so its
reference starts and stops there."""


class Coverage:
    """How the judged samples cover each phase in time, folded block by block in time order: per phase the
    count, the first and last sample time, the largest gap between consecutive samples and the time where it
    starts (the first such gap on ties)."""

    def __init__(self) -> None:
        self.phase: dict[int, list[Any]] = {}  # k -> [n, first, last, max gap, t of the gap's start]
        self.prev: tuple[float, int] | None = None

    def add(self, t: np.ndarray, phase_idx: np.ndarray) -> None:
        """One block of judged sample times (increasing, after every earlier block's) and their phases."""
        if not len(t):
            return
        t = np.asarray(t, float)
        phase_idx = np.asarray(phase_idx)
        starts, phases = _runs(phase_idx)
        ends = np.concatenate([starts[1:], [len(t)]])
        for a, b, k in zip(starts.tolist(), ends.tolist(), phases, strict=True):
            row = self.phase.get(k)
            seg = t[a:b]
            if row is None:
                row = self.phase[k] = [0, float(seg[0]), float(seg[0]), 0.0, float(seg[0])]
            elif self.prev is not None and self.prev[1] == k:
                seg = np.concatenate([[self.prev[0]], seg])
            if len(seg) > 1:
                d = np.diff(seg)
                j = int(np.argmax(d))
                if float(d[j]) > row[3]:
                    row[3], row[4] = float(d[j]), float(seg[j])
            row[0] += b - a
            row[2] = float(t[b - 1])
        self.prev = (float(t[-1]), int(phase_idx[-1]))


@dataclass(frozen=True)
class PhaseCoverage:
    """One judged phase's ground truth in time: what the report says of it and whether it covers the phase."""

    name: str
    t0: float
    t1: float
    present: int
    expected: int  # (t1 - t0) / the nominal period
    max_gap: float  # s, between consecutive judged samples (0 with one sample)
    t_gap: float  # where the largest gap starts
    start_gap: float  # first judged sample - t0
    end_gap: float  # t1 - last judged sample
    problem: str  # "" when covered, else why the bound is unproven there


def phase_coverage(cov: Coverage, phases: Sequence[Any], nominal: float, end_period: float) -> list[PhaseCoverage]:
    """The coverage of each judged phase (``phases``: spgc_drone.log.phases.Phase) by the folded samples, with
    the rule of GAP_PERIODS: ``nominal`` is the ground truth's period, ``end_period`` the one at the ends."""
    out = []
    for k, phase in enumerate(phases):
        row = cov.phase.get(k)
        if row is None:
            continue
        n, first, last, gap, t_gap = row
        t0, t1 = float(phase.t0), float(phase.t1)
        start, end = max(first - t0, 0.0), max(t1 - last, 0.0)
        problems = []
        if nominal > 0:
            name = f"phase {phase.name}"
            if gap > GAP_PERIODS * nominal:
                problems.append(f"{name} has a {gap * 1e3:.0f} ms gap in ground truth at {t_gap:.3f} s (nominal "
                                f"{nominal * 1e3:.3g} ms): the bound is unproven there")
            if start > GAP_PERIODS * end_period:
                problems.append(f"{name} has no ground truth judged for its first {start * 1e3:.0f} ms ({t0:.3f} "
                                f"- {first:.3f} s): the bound is unproven there")
            if end > GAP_PERIODS * end_period:
                problems.append(f"{name} has no ground truth judged for its last {end * 1e3:.0f} ms ({last:.3f} - "
                                f"{t1:.3f} s): the bound is unproven there")
        problem = "; ".join(problems)
        expected = int(round((t1 - t0) / nominal)) if nominal > 0 else n
        out.append(PhaseCoverage(phase.name, t0, t1, int(n), expected, float(gap), float(t_gap), start, end,
                                 problem))
    return out


def count_periods(counts: dict[int, int], t: np.ndarray, use: np.ndarray, prev: tuple[float, bool] | None
                  ) -> tuple[float, bool] | None:
    """Fold the controller's periods into ``counts`` (microseconds -> how many): the time between consecutive
    /control/position samples both in command (``use``), after ``prev`` (the last sample of the block before).
    Returns the new last sample."""
    if not len(t):
        return prev
    t = np.asarray(t, float)
    use = np.asarray(use, bool)
    if prev is not None:
        t, use = np.concatenate([[prev[0]], t]), np.concatenate([[prev[1]], use])
    ok = use[1:] & use[:-1]
    if ok.any():
        us = np.rint(np.diff(t)[ok] * 1e6).astype(np.int64)
        if (us == us[0]).all():  # a steady loop (lockstep): no sort
            counts[int(us[0])] = counts.get(int(us[0]), 0) + len(us)
            return float(t[-1]), bool(use[-1])
        vals, cnt = np.unique(us, return_counts=True)
        for v, c in zip(vals.tolist(), cnt.tolist(), strict=True):
            counts[v] = counts.get(v, 0) + c
    return float(t[-1]), bool(use[-1])


def period_stats(counts: Mapping[int, int]) -> tuple[int, float, float, float] | None:
    """(pairs, median, p99, max) in seconds of the counted periods (nearest-rank percentiles), None if none."""
    if not counts:
        return None
    vals = np.array(sorted(counts), np.int64)
    cum = np.cumsum([counts[v] for v in vals.tolist()])
    n = int(cum[-1])

    def rank(q: float) -> float:
        return float(vals[int(np.searchsorted(cum, max(1, math.ceil(q * n)), side="left"))]) * 1e-6

    return n, rank(0.5), rank(0.99), float(vals[-1]) * 1e-6


def reference_window(ref_t: np.ndarray, first: int, last: int, k: int, phase_starts: np.ndarray
                     ) -> tuple[float, float]:
    """Phase k's reference window, where its truth samples are judged: from its first reference sample
    (index ``first``) to its last (``last``), each widened to the neighbouring reference sample when that one
    is in the phase next to it. The reference runs on across a phase change (the whole flight is one plan),
    and a phase changes at a controller sample: truth samples between the two reference samples around the
    change are bracketed by consecutive reference samples as they are inside a phase, so they are judged too
    (at a controller period slower than the truth's, each phase's first and last few would be left out)."""
    r0, r1 = float(ref_t[first]), float(ref_t[last])
    if first > 0 and int(ph.phase_index(phase_starts, ref_t[first - 1])) == k - 1:
        r0 = float(ref_t[first - 1])
    if last + 1 < len(ref_t) and int(ph.phase_index(phase_starts, ref_t[last + 1])) == k + 1:
        r1 = float(ref_t[last + 1])
    return r0, r1


_TELEMETRY = re.compile(rf"^{ev.TELEMETRY}: (\d+) measurement samples received, (\d+) used by the controller"
                        rf"(?:; {ev.TELEMETRY_FLOWN} (\d+) received, (\d+) used)?")
PERIOD_TOLERANCE = 0.01
"""The controller ran at the law's period T when its median period is within this fraction of T and no
period reached 1.5 T (no measurement skipped, none late by half a period)."""


def telemetry_counts(texts: Sequence[str]) -> tuple[int, int, bool] | None:
    """(received, used, in the phases flown under SP-PGC) from the companion's telemetry event (events.TELEMETRY;
    the last one): the counts of those phases where it gives them, else (a log written before it did) the whole
    flight's; None if the log has none."""
    found = None
    for text in texts:
        m = _TELEMETRY.match(text)
        if m:
            flown = m.group(3) is not None
            found = (int(m.group(3 if flown else 1)), int(m.group(4 if flown else 2)), flown)
    return found


def law_period(meta: Mapping[str, Any]) -> float | None:
    """T: the period the controller's law was built for (the control rate the companion logged; a log written
    before it did: the simulator's rate in the metadata, or the arm case's), s."""
    rate = meta.get("control_rate_hz")
    if isinstance(rate, (int, float)) and rate > 0:
        return 1.0 / float(rate)
    params = meta.get("parameters")
    rate = None
    for section in ("sim", "arm_case"):
        sec = params.get(section) if isinstance(params, dict) else None
        rate = sec.get("rate_hz") if isinstance(sec, dict) and rate is None else rate
    return 1.0 / float(rate) if isinstance(rate, (int, float)) and rate > 0 else None


@dataclass(frozen=True)
class ControlPeriods:
    """The controller's samples and periods in the phases with a reference, against the law's period T."""

    received: int | None  # measurement samples that reached the companion in the phases flown under SP-PGC
    used: int | None  # of those, the ones the controller ran on
    steps: int  # periods between consecutive /control/position samples in command
    median: float
    p99: float
    max: float
    T: float | None
    held: bool | None  # ran at T (see PERIOD_TOLERANCE); None without T
    whole_flight: bool = False  # received and used count the whole flight (a log written before it said)

    def line(self) -> str:
        counts = ""
        if self.received is not None and self.used is not None:
            skipped = self.received - self.used
            scope = "of the flight's measurement samples" if self.whole_flight else \
                f"of the measurement samples {ev.TELEMETRY_FLOWN}"
            counts = (f"; {scope} that reached the companion, {self.used} of {self.received} used, "
                      + (f"{skipped} skipped (the controller ran on the newest)" if skipped else "none skipped"))
        else:
            counts = "; measurement samples received: not logged"
        ms = 1e3
        if self.held and self.T is not None and self.max <= self.T * (1 + PERIOD_TOLERANCE):
            return (f"control period: {self.median * ms:.3f} ms at all {self.steps} steps in command, the law's "
                    f"period T{counts}")
        text = (f"control period: median {self.median * ms:.3f} ms, p99 {self.p99 * ms:.3f} ms, max "
                f"{self.max * ms:.3f} ms over {self.steps} steps in command{counts}")
        if self.T is None:
            return text + "; the law's period T is not in the metadata"
        verdict = ("at the law's period" if self.held else
                   "not the law's period: Theorem 1 is a discrete-time result at period T, it does not cover "
                   "this flight's periods")
        return text + (f"; T = {self.T * ms:.3f} ms, median {self.median / self.T:.2f} T, max "
                       f"{self.max / self.T:.2f} T: {verdict}")


def control_periods(counts: Mapping[int, int], texts: Sequence[str], meta: Mapping[str, Any]
                    ) -> ControlPeriods | None:
    """The control-period line's evidence (``counts`` from count_periods, ``texts`` the log's event texts)."""
    stats = period_stats(counts)
    if stats is None:
        return None
    n, med, p99, mx = stats
    tele = telemetry_counts(texts)
    T = law_period(meta)
    held = None
    if T is not None:
        held = abs(med - T) <= PERIOD_TOLERANCE * T and mx < 1.5 * T
        if tele is not None and tele[0] != tele[1]:
            held = False
    return ControlPeriods(tele[0] if tele else None, tele[1] if tele else None, n, med, p99, mx, T, held,
                          whole_flight=tele is not None and not tele[2])


def judged_samples(phases: Sequence[ph.Phase], source: str, driver: np.ndarray | None, ref_t: np.ndarray | None,
                   pos_t: np.ndarray | None) -> tuple[list[np.ndarray], np.ndarray | None]:
    """Which samples the error is judged at, for every reader of a log: per phase the indices into ``driver``
    (the ground truth's times for the source "truth", the controller's for "measured"), and which
    /control/position samples count (``pos_use``, None without ``pos_t``).

    With ground truth, a phase is judged where it has a reference, inside its reference_window; from the
    measured e1, in every phase with a reference, or in every phase when the log has no reference at all."""
    picked: list[np.ndarray] = []
    pos_use = np.zeros(len(pos_t), bool) if pos_t is not None else None
    starts = ph.phase_starts(phases)
    no_ref = ref_t is None
    for k, phase in enumerate(phases):
        last = k == len(phases) - 1
        r = None
        if ref_t is not None and len(ref_t):
            rsel = np.flatnonzero(ph.in_phase(ref_t, phase, last))
            if rsel.size:
                r = reference_window(ref_t, int(rsel[0]), int(rsel[-1]), k, starts)
                if pos_use is not None and pos_t is not None:
                    pos_use |= (pos_t >= r[0]) & (pos_t <= r[1]) & ph.in_phase(pos_t, phase, last)
        sel = None
        if driver is not None and source == "truth" and r is not None:
            sel = ph.in_phase(driver, phase, last) & (driver >= r[0]) & (driver <= r[1])
        elif driver is not None and source == "measured" and (r is not None or no_ref):
            sel = ph.in_phase(driver, phase, last)
        picked.append(np.flatnonzero(sel) if sel is not None else np.zeros(0, np.int64))
    if source == "measured" and no_ref and pos_use is not None:
        pos_use[:] = True
    return picked, pos_use
