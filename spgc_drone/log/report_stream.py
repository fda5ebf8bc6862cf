"""`spgc log report` chunk by chunk: the report of any length of log in bounded memory.

Two streamed passes over the chunks (spgc_drone.log.reader.RunLog.stream: one batch of a few MB decoded at a
time, nothing cached). The first reads the sample times of /truth, /control/position, /reference and /tube
(8 bytes a sample: the only per-sample memory kept) and the height of the truth, which fix everything that
needs the whole flight: the phases' reference windows, which samples are judged, where the vehicle is off the
floor, the median sample times. The second folds the samples block by block into running reductions (max|e|
per axis and per phase, RMS, min margin and its time, inside counts, clearance minima, collisions, touchdown,
Theorem 1's running sup). A judged sample waits only until the reference and bound samples around it have
been read (topics are interleaved in the file, so that is a batch at most).

The evidence is the one the full-array path (report.flight_evidence) computes from the same samples: same
selections, first-occurrence minima and maxima with NaN as numpy has them. Logs whose sample times run
backwards (numpy's whole-array sort would reorder them) take the full-array path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spgc_drone.log import coverage as cv
from spgc_drone.log import evidence as rp
from spgc_drone.log import phases as ph
from spgc_drone.log import theorem as th
from spgc_drone.log.judged import (
    Bound,
    ControllerFold,
    JudgedFold,
    Obstacles,
    first_min,
    fold_phase,
    groups,
    held,
    law_bound,
)
from spgc_drone.log.reader import RunLog

TRUTH, POS, REF, TUBE = rp.TOPIC_TRUTH, rp.TOPIC_POSITION, rp.TOPIC_REFERENCE, rp.TOPIC_TUBE
_TIME_FIELDS = {TRUTH: ("p",), POS: ("eps_lo", "eps_hi", "e1"), REF: ("p_d",), TUBE: ("k_lo",)}


_PENDING_MAX = 1 << 20  # times held back waiting for the truth's before a topic keeps its own


class _FullArrays(Exception):
    """This log cannot be reduced in time order: judge it on full arrays."""


def safety_report_streamed(run: RunLog) -> rp.SafetyReport:
    try:
        plan = _first_pass(run)
        ev = _second_pass(run, plan)
    except _FullArrays:
        run.release()
        return rp.judge_flight(rp.load_flight(run), str(run.path), run.duration)
    return rp.report_of(ev, plan.data, plan.shape, str(run.path), run.duration)


# -- pass 1: the times --------------------------------------------------------------------------------------

class _Times:
    """One topic's sample times (copied out of the batches) and the trailing shape of some fields."""

    def __init__(self) -> None:
        self.parts: list[np.ndarray] = []
        self.like: _Times | None = None  # the truth's times, while this topic's are the same
        self.n = 0  # of them, how many this topic has matched
        self.pending = np.zeros(0)  # this topic's times the truth has not reached yet
        self.last = -np.inf
        self.shapes: dict[str, tuple[int, ...]] = {}
        self.first_rows: dict[str, np.ndarray] = {}  # the fields at the last sample of the first time

    def add(self, cols: dict[str, np.ndarray], unique: bool = False) -> np.ndarray:
        t = np.asarray(cols["t"], float)
        for name, v in cols.items():
            if np.asarray(v).dtype == object:
                raise _FullArrays
            self.shapes.setdefault(name, np.shape(v)[1:] if np.ndim(v) >= 1 else ())
        prev = np.concatenate([[self.last], t])
        if len(t) and np.any(prev[1:] < prev[:-1]):
            raise _FullArrays  # out of time order
        keep = prev[1:] > prev[:-1] if unique else np.ones(len(t), bool)
        if len(t):
            first = self.parts[0][0] if self.parts else t[0]
            at = np.flatnonzero(t == first)
            if at.size:
                self.first_rows = {n: np.array(v[at[-1]]) for n, v in cols.items() if np.ndim(v) >= 1}
            self.last = float(t[-1])
        self.parts.append(t[keep].copy())
        return keep

    def add_times(self, t: np.ndarray) -> None:
        """Times only, for a topic logged at the truth's steps: held once, as the truth's, while they agree."""
        t = np.asarray(t, float)
        if len(t) and (t[0] < self.last or np.any(t[1:] < t[:-1])):
            raise _FullArrays  # out of time order
        if len(t):
            self.last = float(t[-1])
        like = self.like
        if like is None:
            self.parts.append(t.copy())
            return
        self.pending = np.concatenate([self.pending, t])
        self._match()

    def _match(self) -> None:
        """Compare the pending times with the truth's that have been read since."""
        like, pend = self.like, self.pending
        assert like is not None  # called only while this topic follows the truth
        k = min(like.count - self.n, len(pend))
        if k and not np.array_equal(like.slice(self.n, self.n + k), pend[:k]) or len(pend) - k > _PENDING_MAX:
            self._own(pend)
            return
        self.n += k
        self.pending = pend[k:]

    def _own(self, pend: np.ndarray) -> None:
        """Stop following the truth: the times so far become this topic's own."""
        like = self.like
        assert like is not None  # called only while this topic follows the truth
        self.parts = [like.slice(0, self.n), pend] if self.n else [pend]
        self.like = None

    def follow(self, like: _Times) -> None:
        self.like, self.n, self.pending = like, 0, np.zeros(0)

    @property
    def count(self) -> int:
        return sum(len(p) for p in self.parts)

    def slice(self, a: int, b: int) -> np.ndarray:
        out, base = [], 0
        for p in self.parts:
            lo, hi = max(a - base, 0), min(b - base, len(p))
            if lo < hi:
                out.append(p[lo:hi])
            base += len(p)
        return np.concatenate(out) if out else np.zeros(0)

    def result(self, truth: np.ndarray | None = None) -> np.ndarray:
        """All the times (``truth``: the truth's result, shared when this topic followed it to the end)."""
        if self.like is not None:
            self._match()
        if self.like is not None:
            if not len(self.pending) and self.n == self.like.count and truth is not None:
                return truth
            self._own(self.pending)
        return np.concatenate(self.parts) if self.parts else np.zeros(0)


@dataclass
class _Plan:
    data: rp.FlightData
    shape: ph.FlightShape
    fields: dict[str, set[str]]  # the report's fields each topic has
    shapes: dict[str, dict[str, tuple[int, ...]]]
    tt: np.ndarray | None  # unique ground-truth times
    pos_t: np.ndarray | None
    ref_t: np.ndarray | None
    tube_t: np.ndarray | None
    off: tuple[int, int] | None  # first and last unique truth sample off the floor
    raw_span: list[float]
    pos_first: dict[str, np.ndarray]
    ground_z: float | None = None
    source: str = "none"
    m: int = 0
    names: list[str] = field(default_factory=list)
    judged: np.ndarray | None = None  # per driver sample (truth, or position for measured e1): judged on e
    judged_phase: list[int] = field(default_factory=list)
    pos_use: np.ndarray | None = None
    phase_starts: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _ground_z_of(meta: dict[str, Any], truth_fields: set[str], p_shape: tuple[int, ...] | None) -> float | None:
    world = meta.get("world")
    if not world or meta.get("kind") == "arm" or "p" not in truth_fields or p_shape != (3,):
        return None
    return float(np.asarray(world["bounds_hi"], float)[2])


def _probe(run: RunLog, times: dict[str, _Times], fields: dict[str, set[str]]) -> None:
    """The fields, shapes and first rows of the controller, reference and tube topics, from the first batch
    that has them (the first pass then reads only their times)."""
    wanted = {topic: rp.REPORT_FIELDS[topic] for topic in (POS, REF, TUBE) if run.has(topic)}
    first: dict[str, dict[str, np.ndarray]] = {}
    for batch in run.stream(wanted):  # usually the first batch has them all
        first.update({topic: {k: np.array(v) for k, v in cols.items()}  # the buffer is reused: copy
                      for topic, cols in batch.items() if topic not in first})
        if len(first) == len(wanted):
            break
    for topic, cols in first.items():
        fields[topic] |= set(cols)
        probe = _Times()
        probe.add({k: cols[k] for k in (*_TIME_FIELDS[topic], "t") if k in cols})
        times[topic].shapes, times[topic].first_rows = probe.shapes, probe.first_rows


def _first_pass(run: RunLog) -> _Plan:
    times = {topic: _Times() for topic in _TIME_FIELDS}
    fields: dict[str, set[str]] = {topic: set() for topic in _TIME_FIELDS}
    meta = run.metadata
    _probe(run, times, fields)
    for topic in (POS, REF, TUBE):
        if run.has(TRUTH):
            times[topic].follow(times[TRUTH])
    off_first = off_last = -1
    n_truth = 0
    raw_span: list[float] = []
    gz_probe: float | None = None
    wanted = {TRUTH: rp.REPORT_FIELDS[TRUTH], POS: ("t",), REF: ("t",), TUBE: ("t",)}
    for batch in run.stream(wanted):
        for topic, cols in batch.items():
            if topic != TRUTH:
                times[topic].add_times(cols["t"])
                continue
            fields[topic] |= set(cols)
            keep = times[topic].add({k: cols[k] for k in (*_TIME_FIELDS[topic], "t") if k in cols}, unique=True)
            if not len(cols["t"]):
                continue
            raw_span += [float(cols["t"][0]), float(cols["t"][-1])]
            if gz_probe is None:
                gz = _ground_z_of(meta, fields[TRUTH], np.shape(cols.get("p", np.zeros(0)))[1:])
                gz_probe = np.nan if gz is None else gz
            if "p" in cols and not np.isnan(gz_probe):
                off = np.flatnonzero(np.asarray(cols["p"])[keep, 2] < gz_probe - rp.GROUND_TOLERANCE)
                if off.size:
                    off_first = n_truth + int(off[0]) if off_first < 0 else off_first
                    off_last = n_truth + int(off[-1])
            n_truth += int(keep.sum())
    present = {topic for topic in _TIME_FIELDS if run.has(topic)}
    ts: dict[str, np.ndarray | None] = {TRUTH: times[TRUTH].result() if TRUTH in present else None}
    for topic in (POS, REF, TUBE):  # topics logged at the truth's steps share its times: 8 bytes a step
        ts[topic] = times[topic].result(ts[TRUTH]) if topic in present else None
    for topic in _TIME_FIELDS:
        times[topic].parts.clear()
    events = list(run.events)
    span = [float(s[k]) for s in (ts[POS], ts[REF]) if s is not None and len(s) for k in (0, -1)]
    span += raw_span[:1] + raw_span[-1:] + [e.t for e in events]
    t_first, t_last = (min(span), max(span)) if span else (run.start_time, run.end_time)
    data = rp.FlightData(None, None, None, None, events, meta, run.other_metadata, run.complete, t_first, t_last)
    plan = _Plan(data, ph.flight_shape(events, t_first, t_last), fields,
                 {topic: times[topic].shapes for topic in _TIME_FIELDS}, ts[TRUTH], ts[POS], ts[REF], ts[TUBE],
                 (off_first, off_last) if off_first >= 0 else None, raw_span, times[POS].first_rows)
    _select(plan, present)
    return plan


def _select(plan: _Plan, present: set[str]) -> None:
    """The selections of report.flight_evidence, from the times: which samples are judged, in which phase."""
    has = {topic: (topic in present) for topic in _TIME_FIELDS}
    truth_p = has[TRUTH] and "p" in plan.fields[TRUTH]
    plan.ground_z = _ground_z_of(plan.data.metadata, plan.fields[TRUTH], plan.shapes[TRUTH].get("p"))
    plan.source = rp.error_source(truth_p, has[REF] and "p_d" in plan.fields[REF],
                                  has[POS] and "e1" in plan.fields[POS])
    phases = plan.shape.phases
    plan.phase_starts = ph.phase_starts(phases)
    driver = plan.tt if plan.source == "truth" else plan.pos_t
    dshape = plan.shapes[TRUTH].get("p") if plan.source == "truth" else plan.shapes[POS].get("e1")
    if plan.source != "none" and (dshape is None or len(dshape) != 1):
        raise _FullArrays  # an error that is not (N, m)
    plan.m = int(dshape[0]) if plan.source != "none" and dshape is not None else 0
    plan.names = rp.axis_names(plan.m, plan.data.metadata.get("kind"))
    picked, plan.pos_use = cv.judged_samples(phases, plan.source, driver, plan.ref_t, plan.pos_t)
    plan.judged_phase = [int(p.size) for p in picked]
    plan.judged = None
    if driver is not None:
        plan.judged = np.zeros(len(driver), bool)
        for p in picked:
            plan.judged[p] = True
    if not plan.m and plan.judged is not None and plan.judged.any():
        raise _FullArrays


def _phase_of(plan: _Plan, t: np.ndarray) -> np.ndarray:
    return ph.phase_index(plan.phase_starts, t)


# -- running reductions ---------------------------------------------------------------------------------------

class _Rows:
    """A topic's rows from global index ``start`` on: what the samples still to judge need (ref, bound, tube)."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self.start = 0
        self.cols: dict[str, np.ndarray] = {}

    @property
    def end(self) -> int:
        return self.start + (len(next(iter(self.cols.values()))) if self.cols else 0)

    def add(self, cols: dict[str, np.ndarray], keep: np.ndarray | None = None) -> None:
        for name in self.names:
            v = np.asarray(cols[name])
            v = v[keep] if keep is not None else v
            self.cols[name] = np.concatenate([self.cols[name], v]) if name in self.cols else np.array(v)

    def drop_before(self, i: int) -> None:
        cut = min(max(i - self.start, 0), self.end - self.start)
        if cut:
            self.cols = {n: v[cut:].copy() for n, v in self.cols.items()}
            self.start += cut

    def rows(self, a: int, b: int) -> dict[str, np.ndarray]:
        return {n: v[a - self.start : b - self.start] for n, v in self.cols.items()}


class _Judge:
    """The error against the bound and the tube, sample by sample of the driver (truth, or measured e1)."""

    def __init__(self, plan: _Plan) -> None:
        self.plan = plan
        meta = plan.data.metadata
        m = plan.m
        self.truth = plan.source == "truth"
        drv_t = plan.tt if self.truth else plan.pos_t
        # _second_pass makes a _Judge only for judged samples, and _select judges only a driver with times
        assert drv_t is not None and plan.judged is not None
        self.drv_t: np.ndarray = drv_t
        self.judged: np.ndarray = plan.judged
        self.drv = _Rows(("p",) if self.truth else ("e1",))
        self.ref = _Rows(("p_d",)) if self.truth else None
        self.source = Bound(plan.fields[POS], plan.shapes[POS], meta, m)
        self.bound = _Rows(("eps_lo", "eps_hi")) if self.source.from_pos else None
        tt = plan.tube_t
        self.tube = None
        if (tt is not None and len(tt) and {"k_lo", "k_hi"} <= plan.fields[TUBE]
                and plan.shapes[TUBE].get("k_lo") == (m,)):
            self.tube = _Rows(("k_lo", "k_hi"))
        self.done = 0  # driver samples judged so far
        self.fold = JudgedFold(m)

    @property
    def n(self) -> int:
        return self.fold.n

    def feed(self, batch: dict[str, dict[str, np.ndarray]], truth_keep: np.ndarray | None) -> None:
        drv_topic = TRUTH if self.truth else POS
        if drv_topic in batch:
            self.drv.add(batch[drv_topic], truth_keep if self.truth else None)
        for rows, topic in ((self.ref, REF), (self.bound, POS), (self.tube, TUBE)):
            if rows is not None and topic in batch:
                rows.add(batch[topic])
        self._judge_until(self._ready())

    def finish(self) -> None:
        self._judge_until(self.drv.end)

    def _sources(self) -> list[tuple[_Rows, np.ndarray, bool]]:
        """The reference, bound and tube rows kept, with their topic's times (and whether the reference is
        needed on both sides)."""
        out = []
        for rows, src_t, both in ((self.ref, self.plan.ref_t, True), (self.bound, self.plan.pos_t, False),
                                  (self.tube, self.plan.tube_t, False)):
            if rows is not None:
                # rows are kept only for a topic that was logged: the truth source needs /reference's p_d,
                # a bound from /control/position its fields, the tube its times
                assert src_t is not None
                out.append((rows, src_t, both))
        return out

    def _ready(self) -> int:
        """Driver samples whose reference (both sides), bound and tube samples have all been read."""
        limit = self.drv.end
        t = self.drv_t
        for rows, src_t, both in self._sources():
            if rows.end >= len(src_t):
                continue
            if rows.end == 0:
                return self.done
            bound = src_t[rows.end - 1] if both else src_t[rows.end]
            limit = min(limit, int(np.searchsorted(t, bound, side="left")))
        return max(limit, self.done)

    def _judge_until(self, b: int) -> None:
        a = self.done
        if b <= a:
            return
        sel = np.flatnonzero(self.judged[a:b]) + a
        if sel.size:
            self._judge(sel)
        self.done = b
        self.drv.drop_before(b)
        if b < len(self.drv_t):
            nxt = self.drv_t[b]
            for rows, src_t, _ in self._sources():
                rows.drop_before(int(np.searchsorted(src_t, nxt, side="right")) - 1)

    def _window(self, rows: _Rows, src_t: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        return src_t[rows.start : rows.end], rows.rows(rows.start, rows.end)

    def _judge(self, idx: np.ndarray) -> None:
        t = self.drv_t[idx]
        if self.truth:
            assert self.ref is not None and self.plan.ref_t is not None  # the truth source has /reference's p_d
            rt, ref = self._window(self.ref, self.plan.ref_t)
            e = self.drv.rows(self.drv.start, self.drv.end)["p"][idx - self.drv.start] - rp._interp(rt, ref["p_d"], t)
        else:
            e = self.drv.rows(self.drv.start, self.drv.end)["e1"][idx - self.drv.start]
        e = np.asarray(e, float)
        if self.bound is not None:
            assert self.plan.pos_t is not None  # a bound from /control/position: that topic was logged
            bt, bound = self._window(self.bound, self.plan.pos_t)
            j = held(bt, t)
            lo, hi = bound["eps_lo"][j], bound["eps_hi"][j]
        else:
            lo, hi = self.source.fixed(e)
        self.fold.add(idx, t, _phase_of(self.plan, t), e, lo, hi)
        self._tube(t, e)

    def _tube(self, t: np.ndarray, e: np.ndarray) -> None:
        if self.tube is None:
            return
        tube_t = self.plan.tube_t
        assert tube_t is not None  # self.tube is made only with the tube's times
        tsel = (t >= tube_t[0]) & (t <= tube_t[-1])
        if not tsel.any():
            return
        wt, rows = self._window(self.tube, tube_t)
        j = held(wt, t[tsel])
        self.fold.add_tube(e[tsel], rows["k_lo"][j], rows["k_hi"][j])

    def time_at(self, j: int) -> float:
        """The time of driver sample j."""
        return float(self.drv_t[j])


class _Clearance:
    """Obstacles everywhere, the floor in airborne phases; ground-truth collisions; the final touchdown."""

    def __init__(self, plan: _Plan) -> None:
        self.plan = plan
        self.obstacles = Obstacles(plan.data.metadata, plan.fields[TRUTH], plan.shapes[TRUTH])
        self.d_q = self.obstacles.d_q
        self.floor, self.floor_judged = rp.floor_plan(plan.shape, plan.ground_z)
        self.airborne = np.array([p.airborne for p in plan.shape.phases], bool)
        self.n = 0
        self.clear: tuple[float, int] | None = None
        self.clear_finite = False
        self.clear_to_floor = False
        self.obstacle: tuple[float, int] | None = None
        self.floor_min: tuple[float, int] | None = None
        self.phase_clear: dict[int, float] = {}
        self.phase_finite: set[int] = set()
        self.phase_obstacle: dict[int, float] = {}
        self.touch_rows: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}

    def feed(self, cols: dict[str, np.ndarray], keep: np.ndarray) -> None:
        n = int(keep.sum())
        if not n:
            return
        base = self.n
        assert self.plan.tt is not None  # a _Clearance is made only for a log with ground truth
        t = self.plan.tt[base : base + n]
        p = np.asarray(cols["p"])[keep] if "p" in cols else None
        phase_idx = _phase_of(self.plan, t)
        md = cols.get("min_distance")
        obs = self.obstacles.distance(None if md is None else np.asarray(md)[keep], p)
        flo = self._floor(p, phase_idx, base, n)
        clear = flo if obs is None else (obs if flo is None else np.minimum(obs, flo))
        if clear is not None:
            self._fold_clear(clear, flo, phase_idx, base)
        if obs is not None:
            self.obstacle = first_min(self.obstacle, obs, base)
            fold_phase(self.phase_obstacle, phase_idx, obs, np.minimum)
        if flo is not None:
            self.floor_min = first_min(self.floor_min, flo, base)
        if "collision" in cols:
            self.obstacles.add_collisions(np.asarray(cols["collision"])[keep], t)
        self._touch_rows(cols, keep, p, base, n)
        self.n += n

    def _floor(self, p: np.ndarray | None, phase_idx: np.ndarray, base: int, n: int) -> np.ndarray | None:
        if not self.floor:
            return None
        idx = np.arange(base, base + n)
        # the floor counts only with a ground height, which needs the truth's p (_ground_z_of)
        assert p is not None and self.plan.ground_z is not None
        off = self.plan.off
        mask = self.airborne[phase_idx] & (off is not None) & (idx >= (off or (0, 0))[0]) & (idx <= (off or (0, 0))[1])
        return np.where(mask, self.plan.ground_z - p[:, 2] - self.d_q, np.inf)

    def _fold_clear(self, clear: np.ndarray, flo: np.ndarray | None, phase_idx: np.ndarray, base: int) -> None:
        best = first_min(self.clear, clear, base)
        if best is not None and best is not self.clear:
            self.clear = best
            self.clear_to_floor = flo is not None and bool(flo[best[1] - base] <= best[0])
        finite = np.isfinite(clear)
        self.clear_finite |= bool(finite.any())
        fold_phase(self.phase_clear, phase_idx, clear, np.minimum)
        starts, phases = groups(phase_idx)
        any_finite = np.logical_or.reduceat(finite, starts)
        self.phase_finite |= {k for k, f in zip(phases, any_finite.tolist(), strict=True) if f}

    def _touch_rows(self, cols: dict[str, np.ndarray], keep: np.ndarray, p: np.ndarray | None, base: int,
                    n: int) -> None:
        """Keep the rows the touchdown needs: the last sample off the floor and the one before it."""
        off = self.plan.off
        if off is None or p is None:
            return
        v = np.asarray(cols["v"])[keep] if "v" in cols else None
        for k in (off[1] - 1, off[1]):
            if base <= k < base + n:
                self.touch_rows[k] = (np.array(p[k - base]), None if v is None else np.array(v[k - base]))

    def touchdown(self) -> tuple[float, float] | None:
        """As report._touchdown: (t, speed) of the final touchdown, the vehicle on the floor until the log ends."""
        plan = self.plan
        if plan.ground_z is None or not plan.shape.armed or plan.tt is None or not len(plan.tt):
            return None
        off = plan.off
        if off is None or off[1] == len(plan.tt) - 1:  # never off the floor / still off at the end
            return None
        k = off[1]
        p_k, v_k = self.touch_rows[k]
        if v_k is not None:
            speed = float(np.linalg.norm(v_k))
        elif k > 0:
            t = plan.tt
            speed = float(np.linalg.norm(p_k - self.touch_rows[k - 1][0]) / max(t[k] - t[k - 1], 1e-9))
        else:
            speed = float("nan")
        return float(plan.tt[k + 1]), speed


class _Controller(ControllerFold):
    """/control/position where the law was in command: max|e1|, violation flags, Theorem 1."""

    def __init__(self, plan: _Plan) -> None:
        self.plan = plan
        f, m = plan.fields[POS], plan.m
        super().__init__(f, plan.shapes[POS], m)
        self.n = 0
        self.theorem = None
        if m:
            eps = law_bound(plan.pos_first, plan.shapes[POS], plan.data.metadata, m)
            judged = [p.name for k, p in enumerate(plan.shape.phases) if plan.judged_phase[k]]
            t = plan.pos_t
            dt = np.diff(t) if t is not None and len(t) > 1 else np.zeros(0)
            step = float(np.median(dt[dt > 0], overwrite_input=True)) if np.any(dt > 0) else 0.0
            self.theorem = th.Theorem1Running(rp.theorem_law(plan.data.metadata, eps),
                                              set(th.POSITION_FIELDS) <= f, step, plan.names,
                                              ", ".join(dict.fromkeys(judged)))

    def feed(self, cols: dict[str, np.ndarray]) -> None:
        n = len(cols["t"])
        assert self.plan.pos_use is not None  # a _Controller is made only when /control/position has times
        use = self.plan.pos_use[self.n : self.n + n]
        self.add_used(cols, use)
        if self.theorem is not None:
            self.theorem.add(cols, use)
        self.n += n


# -- pass 2: the values ---------------------------------------------------------------------------------------

def _second_pass(run: RunLog, plan: _Plan) -> rp.Evidence:
    judge = _Judge(plan) if plan.source != "none" and plan.judged is not None and plan.judged.any() else None
    clearance = _Clearance(plan) if plan.tt is not None else None
    controller = _Controller(plan) if plan.pos_t is not None else None
    last_t = -np.inf
    for batch in run.stream(rp.REPORT_FIELDS):
        keep = None
        if TRUTH in batch:
            t = np.asarray(batch[TRUTH]["t"], float)
            prev = np.concatenate([[last_t], t])
            keep = prev[1:] > prev[:-1]
            last_t = float(t[-1]) if len(t) else last_t
            if clearance is not None:
                clearance.feed(batch[TRUTH], keep)
        if controller is not None and POS in batch:
            controller.feed(batch[POS])
        if judge is not None:
            judge.feed(batch, keep)
    if judge is not None:
        judge.finish()
    return _evidence(plan, judge, clearance, controller)


def _judged_evidence(ev: rp.Evidence, plan: _Plan, judge: _Judge, controller: _Controller | None) -> None:
    e1_max = (controller.e1_max if controller is not None and controller.e1 and plan.pos_use is not None
              and bool(plan.pos_use.any()) else None)
    judge.fold.evidence(ev, plan.names, len(plan.shape.phases), judge.source.none, e1_max, judge.time_at)


def _clearance_evidence(ev: rp.Evidence, plan: _Plan, c: _Clearance) -> None:
    tt = plan.tt
    assert tt is not None  # a _Clearance is made only for a log with ground truth
    ev.floor, ev.floor_judged = c.floor, c.floor_judged
    if c.clear is not None and c.clear_finite:
        ev.dmin, ev.t_dmin = c.clear[0], float(tt[c.clear[1]])
        ev.dmin_to = "the floor" if c.clear_to_floor else "an obstacle"
    ev.truth_collisions = c.obstacles.collisions
    ev.obstacle_min = (c.obstacle[0], float(tt[c.obstacle[1]])) if c.obstacle is not None else None
    ev.floor_min = (c.floor_min[0], float(tt[c.floor_min[1]])) if c.floor_min is not None else None
    ev.touchdown = c.touchdown()
    n_ph = len(plan.shape.phases)
    counts = np.bincount(_phase_of(plan, tt), minlength=n_ph)
    ev.phase_truth = [int(x) for x in counts[:n_ph]]
    ev.phase_clear = [(c.phase_clear[k], bool(k in c.phase_obstacle and c.phase_obstacle[k] < 0))
                      if k in c.phase_finite else None for k in range(n_ph)]
    ev.has_truth = True
    ev.step = float(np.median(np.diff(tt), overwrite_input=True)) if len(tt) > 1 else 0.0


def _evidence(plan: _Plan, judge: _Judge | None, clearance: _Clearance | None,
              controller: _Controller | None) -> rp.Evidence:
    n_ph = len(plan.shape.phases)
    ev = rp.Evidence(plan.source, plan.names, plan.judged_phase, judge.n if judge is not None else 0, None)
    ev.phase_e = [None] * n_ph
    ev.phase_truth = [0] * n_ph
    ev.phase_clear = [None] * n_ph
    if judge is not None and judge.n:
        _judged_evidence(ev, plan, judge, controller)
    if controller is not None:
        ev.violations = controller.violations
        ev.periods = controller.periods
        if controller.theorem is not None:
            ev.theorem1 = controller.theorem.result()
    _, ev.floor_judged = rp.floor_plan(plan.shape, plan.ground_z)
    if clearance is not None:
        _clearance_evidence(ev, plan, clearance)
    ev.first_data = [float(s[0]) for s in (plan.raw_span[:1], plan.pos_t) if s is not None and len(s)]
    return ev
