"""`spgc log report` in one pass over the chunks: time ~ read + decompress, memory ~ one batch.

Every piece of evidence is an accumulator updated batch by batch (RunLog.stream: a few MB of chunks decoded
as numpy views, only the report's topics): max|e| and its phase maxima, RMS sums, min margins with their
times, inside counts, the first sample outside, tube and clearance minima, collision starts, the touchdown
rows, Theorem 1's sup per distinct sample time. Nothing per sample outlives its batch.

What a sample's judgement needs from later in the file is waited for, not read twice:

- The error of a ground-truth sample at t needs the reference on both sides of t, the bound and the tube
  held at t, and whether the phase's reference window covers t (a reference sample in the phase at or before
  t, and one at or after). A sample is judged once each of those topics has been read past t, or has no
  chunk left (the chunk index says which chunks hold a topic): the samples waiting are at most a batch.
- The floor counts from the first to the last sample off the floor. The clearance of the samples since the
  last one seen off the floor is kept both ways (with and without the floor) until the next one off the
  floor, or the end, says which.
- The median sample time (the ground truth's, and the controller's for Theorem 1's pairs) is counted per
  distinct value; Theorem 1's sup is kept per distinct sample time and combined at the end.

The evidence is the one the two-pass reader (report_stream) and the whole-array path (evidence.flight_evidence)
compute from the same samples: same selections, first-occurrence minima and maxima with NaN as numpy has them.
Logs this pass cannot reduce exactly (times running backwards, a controller-only log without ground truth,
irregular sample times, fields that change between batches) take the two-pass reader.
"""

from __future__ import annotations

from typing import Any

import numpy as np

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
    later_min,
    law_bound,
)
from spgc_drone.log.reader import RunLog

TRUTH, POS, REF, TUBE = rp.TOPIC_TRUTH, rp.TOPIC_POSITION, rp.TOPIC_REFERENCE, rp.TOPIC_TUBE
TOPICS = (TRUTH, POS, REF, TUBE)


class NotOnePass(Exception):
    """This log cannot be reduced in one pass: read it twice (report_stream)."""


def safety_report_one_pass(run: RunLog) -> rp.SafetyReport:
    """The report of ``run`` in one pass (raises NotOnePass for the logs the module docstring lists)."""
    p = _Pass(run)
    p.read()
    return p.report()


class _Window:
    """A topic's rows still needed, with their times (copied out of the batches)."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self.t = np.zeros(0)
        self.cols: dict[str, np.ndarray] = {}

    def add(self, t: np.ndarray, cols: dict[str, np.ndarray]) -> None:
        """Append a batch's rows: views of the batch while the window was empty (``detach`` copies what is
        left of them before the next batch overwrites its buffer)."""
        if not len(t):
            return
        if not len(self.t):
            self.t, self.cols = t, {n: cols[n] for n in self.names}
            return
        self.t = np.concatenate([self.t, t])
        self.cols = {n: np.concatenate([self.cols[n], np.asarray(cols[n])]) for n in self.names}

    def detach(self) -> None:
        self.t = np.array(self.t, float)
        self.cols = {n: np.array(v) for n, v in self.cols.items()}

    def keep_from(self, i: int) -> None:
        if i > 0:
            self.t = self.t[i:]
            self.cols = {n: v[i:] for n, v in self.cols.items()}

    def keep_held(self, t: float) -> None:
        """Drop the rows before the last one at or before t (what holding or interpolating at t needs)."""
        self.keep_from(int(np.searchsorted(self.t, t, side="right")) - 1)

    def held(self, t: np.ndarray) -> np.ndarray:
        """As evidence._hold: the last row at or before each t (before the first: the first)."""
        return np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1)


class _Clear:
    """Running clearance reductions over a stretch of ground-truth samples (mergeable in time order)."""

    def __init__(self) -> None:
        self.clear: tuple[float, float] | None = None
        self.to_floor = False
        self.finite = False
        self.phase: dict[int, float] = {}
        self.phase_finite: set[int] = set()
        self.floor_min: tuple[float, float] | None = None

    def add(self, t: np.ndarray, obs: np.ndarray | None, flo: np.ndarray | None, phase_idx: np.ndarray) -> None:
        if not len(t):
            return
        clear = flo if obs is None else (obs if flo is None else np.minimum(obs, flo))
        if flo is not None:
            self.floor_min = first_min(self.floor_min, flo, t)
        if clear is None:
            return
        j = int(np.argmin(clear))
        best = first_min(self.clear, clear, t)
        if best is not self.clear:
            self.clear = best
            self.to_floor = flo is not None and bool(flo[j] <= clear[j])
        finite = np.isfinite(clear)
        self.finite |= bool(finite.any())
        fold_phase(self.phase, phase_idx, clear, np.minimum)
        starts, phases = groups(phase_idx)
        any_finite = np.logical_or.reduceat(finite, starts)
        self.phase_finite |= {k for k, f in zip(phases, any_finite.tolist(), strict=True) if f}

    def merge(self, later: _Clear) -> None:
        best = later_min(self.clear, later.clear)
        if best is not self.clear:
            self.clear, self.to_floor = best, later.to_floor
        self.finite |= later.finite
        for k, v in later.phase.items():
            self.phase[k] = float(v if k not in self.phase else np.minimum(self.phase[k], v))
        self.phase_finite |= later.phase_finite
        self.floor_min = later_min(self.floor_min, later.floor_min)


class _Pass:
    """The state of the one pass (see the module docstring)."""

    def __init__(self, run: RunLog) -> None:
        self.run = run
        self.meta = run.metadata
        self.events = list(run.events)
        shape = ph.flight_shape(self.events, np.inf, -np.inf)  # the phases' starts; the ends come at the end
        self.armed = shape.armed
        self.phase_starts = ph.phase_starts(shape.phases)
        self.n_ph = len(shape.phases)
        self.airborne = np.array([p.airborne for p in shape.phases], bool)
        self.present = {t for t in TOPICS if run.has(t)}
        self.last_chunk = {t: run.last_chunk(t) for t in self.present}
        self.fields: dict[str, set[str]] = {}
        self.shapes: dict[str, dict[str, tuple[int, ...]]] = {}
        self.pos_first: dict[str, np.ndarray] = {}
        self._probe()
        self.last = dict.fromkeys(TOPICS, -np.inf)  # last time read
        self.first: dict[str, float] = {}
        self.raw_last = -np.inf
        self.finished = {t: t not in self.present for t in TOPICS}
        self._setup()

    # -- what the log has ------------------------------------------------------------------------------
    def _probe(self) -> None:
        """Fields, shapes and the controller's first rows, from the first batch that has each topic."""
        wanted = {t: rp.REPORT_FIELDS[t] for t in self.present}
        for batch in self.run.stream(wanted):
            for topic, cols in batch.items():
                if topic in self.fields:
                    continue
                for v in cols.values():
                    if np.asarray(v).dtype == object:
                        raise NotOnePass
                self.fields[topic] = set(cols)
                self.shapes[topic] = {k: np.shape(v)[1:] for k, v in cols.items()}
                if topic == POS and len(cols["t"]):
                    t = np.asarray(cols["t"], float)
                    at = int(np.flatnonzero(t == t[0])[-1])
                    self.pos_first = {k: np.array(cols[k][at]) for k in ("eps_lo", "eps_hi", "e1", "t")
                                      if k in cols and np.ndim(cols[k]) >= 1}
            if len(self.fields) == len(wanted):
                break
        for topic in TOPICS:
            self.fields.setdefault(topic, set())
            self.shapes.setdefault(topic, {})

    def _setup(self) -> None:
        f, sh, meta = self.fields, self.shapes, self.meta
        self.source = rp.error_source("p" in f[TRUTH], "p_d" in f[REF], "e1" in f[POS])
        if self.source == "measured":
            raise NotOnePass  # a phase is judged if it has any reference sample: that needs its end first
        self.m = 0
        if self.source == "truth":
            dshape = sh[TRUTH].get("p")
            if dshape is None or len(dshape) != 1 or not dshape[0]:
                raise NotOnePass
            self.m = int(dshape[0])
        m = self.m
        self.names = rp.axis_names(m, meta.get("kind"))
        world = meta.get("world")
        self.ground_z = (float(np.asarray(world["bounds_hi"], float)[2]) if world and meta.get("kind") != "arm"
                         and "p" in f[TRUTH] and sh[TRUTH].get("p") == (3,) else None)
        self.judge = _Judge(self) if self.source == "truth" else None
        self.clearance = _Clearance(self) if TRUTH in self.present else None
        self.controller = _Controller(self) if POS in self.present else None
        self.judged_phase = [0] * self.n_ph
        self.truth_steps: dict[float, int] = {}
        self.phase_truth = np.zeros(self.n_ph, np.int64)

    def phase_of(self, t: np.ndarray) -> np.ndarray:
        return ph.phase_index(self.phase_starts, t)

    def covered(self, t: np.ndarray, ref: _Window) -> np.ndarray:
        """Samples at t inside their phase's reference window (coverage.reference_window): the reference
        samples at or before t and at or after it, one in the phase and the other in it or the phase next to
        it (the reference is read past t, or has no more samples)."""
        if not len(ref.t) or not len(t):
            return np.zeros(len(t), bool)
        k = self.phase_of(t)
        starts = np.concatenate([[-np.inf, -np.inf], self.phase_starts, [np.inf, np.inf]])
        t_prev, t0, t1, t2 = starts[k], starts[k + 1], starts[k + 2], starts[k + 3]  # phases k-1 .. k+1
        a = np.searchsorted(ref.t, t, side="right") - 1
        b = np.searchsorted(ref.t, t, side="left")
        ta = ref.t[np.clip(a, 0, len(ref.t) - 1)]
        tb = ref.t[np.clip(b, 0, len(ref.t) - 1)]
        return (a >= 0) & (b < len(ref.t)) & (ta >= t_prev) & (tb < t2) & ((ta >= t0) | (tb < t1))

    # -- the pass --------------------------------------------------------------------------------------
    def read(self) -> None:
        for batch in self.run.stream(rp.REPORT_FIELDS):
            chunk = self.run.stream_chunk
            for topic in TOPICS:
                if topic in batch:
                    self._add(topic, batch[topic])
            for topic in self.present:
                self.finished[topic] = self.last_chunk[topic] <= chunk
            self._judge_ready()
            for w in self._windows():
                w.detach()
        self.finished = dict.fromkeys(TOPICS, True)
        self._judge_ready()
        if self.clearance is not None:
            self.clearance.finish()

    def _add(self, topic: str, cols: dict[str, np.ndarray]) -> None:
        if set(cols) != self.fields[topic] or any(np.shape(v)[1:] != self.shapes[topic].get(k)
                                                  for k, v in cols.items()):
            raise NotOnePass  # a batch with other fields or shapes than the first
        t = np.asarray(cols["t"], float)
        if not len(t):
            return
        prev = np.concatenate([[self.last[topic]], t])
        if np.any(prev[1:] < prev[:-1]):
            raise NotOnePass  # out of time order
        self.first.setdefault(topic, float(t[0]))
        if topic == TRUTH:
            self._add_truth(t, prev, cols)
        elif topic == POS:
            if self.controller is not None:
                self.controller.rows.add(t, cols)
            if self.judge is not None and self.judge.bound is not None:
                self.judge.bound.add(t, cols)
        elif topic == REF and (self.judge is not None or self.controller is not None):
            self.ref.add(t, cols)
        elif topic == TUBE and self.judge is not None and self.judge.tube is not None:
            self.judge.tube.add(t, cols)
        self.last[topic] = float(t[-1])
        if len(self.truth_steps) > th.DT_GROUPS_MAX:
            raise NotOnePass

    def _add_truth(self, t: np.ndarray, prev: np.ndarray, cols: dict[str, np.ndarray]) -> None:
        keep = prev[1:] > prev[:-1]  # /truth samples count once per time
        if not keep.all():
            cols = {k: np.asarray(v)[keep] for k, v in cols.items()}
        tu = cols["t"] = t[keep]
        before = [self.last[TRUTH]] if self.last[TRUTH] > -np.inf else []
        th.count_steps(self.truth_steps, np.diff(np.concatenate([before, tu])))
        self.phase_truth += np.bincount(self.phase_of(tu), minlength=self.n_ph)[: self.n_ph]
        if self.clearance is not None:
            self.clearance.feed(tu, cols)
        if self.judge is not None:
            self.judge.drv.add(tu, cols)

    @property
    def ref(self) -> _Window:
        if not hasattr(self, "_ref"):
            self._ref = _Window(("p_d",) if "p_d" in self.fields[REF] else ())
        return self._ref

    def _windows(self) -> list[_Window]:
        out = [self.ref]
        if self.judge is not None:
            out += [w for w in (self.judge.drv, self.judge.bound, self.judge.tube) if w is not None]
        if self.controller is not None:
            out.append(self.controller.rows)
        return out

    def _safe(self, topics: tuple[str, ...]) -> float:
        """Samples before this time have every row of ``topics`` they need already read."""
        return min((self.last[t] for t in topics if not self.finished[t]), default=np.inf)

    def _judge_ready(self) -> None:
        if self.judge is not None:
            self.judge.ready(self._safe(self.judge.deps))
        if self.controller is not None:
            self.controller.ready(self._safe((REF,)))
        thr = [np.inf]
        if self.judge is not None:
            thr.append(self.judge.drv.t[0] if len(self.judge.drv.t) else self.last[TRUTH])
        if self.controller is not None:
            c = self.controller.rows
            thr.append(c.t[0] if len(c.t) else self.last[POS])
        self.ref.keep_held(min(thr))

    # -- the evidence ------------------------------------------------------------------------------------
    def report(self) -> rp.SafetyReport:
        span = [self.first[t] for t in (POS, REF, TRUTH) if t in self.first]
        span += [self.last[t] for t in (POS, REF, TRUTH) if t in self.first] + [e.t for e in self.events]
        t_first, t_last = (min(span), max(span)) if span else (self.run.start_time, self.run.end_time)
        data = rp.FlightData(None, None, None, None, self.events, self.meta, self.run.other_metadata,
                             self.run.complete, t_first, t_last)
        shape = ph.flight_shape(self.events, t_first, t_last)
        n_ph = self.n_ph
        judge = self.judge
        ev = rp.Evidence(self.source, self.names, self.judged_phase, judge.n if judge is not None else 0, None)
        ev.phase_e = [None] * n_ph
        ev.phase_truth = [0] * n_ph
        ev.phase_clear = [None] * n_ph
        if judge is not None and judge.n:
            judge.evidence(ev, self.controller)
        if self.controller is not None:
            ev.violations = self.controller.violations
            ev.periods = self.controller.periods
            if self.controller.theorem is not None:
                where = ", ".join(dict.fromkeys(p.name for k, p in enumerate(shape.phases) if self.judged_phase[k]))
                self.controller.theorem.where = where
                ev.theorem1 = self.controller.theorem.result()
        _, ev.floor_judged = rp.floor_plan(shape, self.ground_z)
        if self.clearance is not None:
            self.clearance.evidence(ev)
            ev.phase_truth = [int(x) for x in self.phase_truth]
            ev.step = th.median_of_counts(self.truth_steps)
        ev.first_data = [self.first[t] for t in (TRUTH, POS) if t in self.first]
        return rp.report_of(ev, data, shape, str(self.run.path), self.run.duration)


class _Judge:
    """The true error against the bound and the tube, ground-truth sample by sample (keyed by its time)."""

    def __init__(self, p: _Pass) -> None:
        self.p = p
        m, f, sh = p.m, p.fields, p.shapes
        self.drv = _Window(("p",))
        self.source = Bound(f[POS], sh[POS], p.meta, m)
        self.bound = _Window(("eps_lo", "eps_hi")) if self.source.from_pos else None
        self.tube = (_Window(("k_lo", "k_hi")) if TUBE in p.present and {"k_lo", "k_hi"} <= f[TUBE]
                     and sh[TUBE].get("k_lo") == (m,) else None)
        self.deps = (REF,) + ((POS,) if self.bound is not None else ()) + ((TUBE,) if self.tube is not None else ())
        self.fold = JudgedFold(m)

    @property
    def n(self) -> int:
        return self.fold.n

    def ready(self, safe: float) -> None:
        """Judge the waiting samples before ``safe``."""
        drv = self.drv
        b = len(drv.t) if safe == np.inf else int(np.searchsorted(drv.t, safe, side="left"))
        if not b:
            return
        t, p = drv.t[:b], drv.cols["p"][:b]
        sel = self.p.covered(t, self.p.ref)
        if sel.any():
            k = self.p.phase_of(t[sel])
            for ph_k, c in zip(*np.unique(k, return_counts=True), strict=True):
                self.p.judged_phase[int(ph_k)] += int(c)
            self._judge(t[sel], p[sel])
        drv.keep_from(b)
        nxt = drv.t[0] if len(drv.t) else self.p.last[TRUTH]
        for w in (self.bound, self.tube):
            if w is not None:
                w.keep_held(nxt)

    def _judge(self, t: np.ndarray, p: np.ndarray) -> None:
        ref = self.p.ref
        e = np.asarray(p - rp._interp(ref.t, ref.cols["p_d"], t), float)
        if self.bound is not None:
            j = self.bound.held(t)
            lo, hi = self.bound.cols["eps_lo"][j], self.bound.cols["eps_hi"][j]
        else:
            lo, hi = self.source.fixed(e)
        self.fold.add(t, t, self.p.phase_of(t), e, lo, hi)
        tube = self.tube
        if tube is None or TUBE not in self.p.first:
            return
        tsel = (t >= self.p.first[TUBE]) & (t <= self.p.last[TUBE])
        if tsel.any():
            j = tube.held(t[tsel])
            self.fold.add_tube(e[tsel], tube.cols["k_lo"][j], tube.cols["k_hi"][j])

    def evidence(self, ev: rp.Evidence, controller: _Controller | None) -> None:
        e1_max = (controller.e1_max if controller is not None and controller.e1 and controller.any_use else None)
        self.fold.evidence(ev, self.p.names, self.p.n_ph, self.source.none, e1_max, float)


class _Clearance:
    """Obstacles everywhere, the floor in airborne phases from the first to the last sample off the floor;
    ground-truth collisions; the final touchdown."""

    def __init__(self, p: _Pass) -> None:
        self.p = p
        self.obstacles = Obstacles(p.meta, p.fields[TRUTH], p.shapes[TRUTH])
        self.d_q = self.obstacles.d_q
        self.floor, self.floor_judged = rp.floor_plan(ph.flight_shape(p.events, np.inf, -np.inf), p.ground_z)
        self.done = _Clear()  # samples up to the last one off the floor so far
        self.with_floor = _Clear()  # the samples since, if another one off the floor comes
        self.without_floor = _Clear()  # the same samples, if none does
        self.off_first: float | None = None
        self.obstacle: tuple[float, float] | None = None
        self.phase_obstacle: dict[int, float] = {}
        self.prev_row: tuple[float, np.ndarray] | None = None  # (t, p) of the last sample read
        self.touch: dict[str, Any] | None = None  # the last sample off the floor, the one before, the next time

    def feed(self, t: np.ndarray, cols: dict[str, np.ndarray]) -> None:
        """One batch of ground-truth samples, one per time."""
        n = len(t)
        if not n:
            return
        p = np.asarray(cols["p"]) if "p" in cols else None
        phase_idx = self.p.phase_of(t)
        obs = self.obstacles.distance(cols.get("min_distance"), p)
        if obs is not None:
            self.obstacle = first_min(self.obstacle, obs, t)
            fold_phase(self.phase_obstacle, phase_idx, obs, np.minimum)
        if "collision" in cols:
            self.obstacles.add_collisions(cols["collision"], t)
        self._floor(t, p, cols, obs, phase_idx)
        if p is not None:
            self.prev_row = (float(t[-1]), np.array(p[-1]))

    def _floor(self, t: np.ndarray, p: np.ndarray | None, cols: dict[str, np.ndarray], obs: np.ndarray | None,
               phase_idx: np.ndarray) -> None:
        gz = self.p.ground_z
        off = np.zeros(0, np.int64)
        if gz is not None and p is not None:
            off = np.flatnonzero(p[:, 2] < gz - rp.GROUND_TOLERANCE)
        if self.touch is not None and self.touch["next"] is None:
            self.touch["next"] = float(t[0])
        if off.size and p is not None:
            self._touch_rows(t, p, cols, int(off[-1]))
            if self.off_first is None:
                self.off_first = float(t[off[0]])
        if not self.floor:
            self.done.add(t, obs, None, phase_idx)
            return
        assert p is not None and gz is not None  # the floor counts only with a ground height (the truth's p)
        raw = gz - p[:, 2] - self.d_q
        mask = self.airborne_after_first(t, phase_idx)
        flo = np.where(mask, raw, np.inf)
        inf = np.full(len(t), np.inf)
        if off.size:
            j = int(off[-1]) + 1
            self.done.merge(self.with_floor)
            self.done.add(t[:j], None if obs is None else obs[:j], flo[:j], phase_idx[:j])
            self.with_floor, self.without_floor = _Clear(), _Clear()
            t, flo, inf, phase_idx = t[j:], flo[j:], inf[j:], phase_idx[j:]
            obs = None if obs is None else obs[j:]
        self.with_floor.add(t, obs, flo, phase_idx)
        self.without_floor.add(t, obs, inf, phase_idx)

    def airborne_after_first(self, t: np.ndarray, phase_idx: np.ndarray) -> np.ndarray:
        after = t >= self.off_first if self.off_first is not None else np.zeros(len(t), bool)
        return self.p.airborne[phase_idx] & after

    def _touch_rows(self, t: np.ndarray, p: np.ndarray, cols: dict[str, np.ndarray], j: int) -> None:
        v = np.asarray(cols["v"])[j] if "v" in cols else None
        before: tuple[float, np.ndarray] | None = self.prev_row
        if j > 0:
            before = (float(t[j - 1]), np.array(p[j - 1]))
        self.touch = {"t": float(t[j]), "p": np.array(p[j]), "v": None if v is None else np.array(v),
                      "before": before, "next": float(t[j + 1]) if j + 1 < len(t) else None}

    def finish(self) -> None:
        self.done.merge(self.without_floor)

    def touchdown(self) -> tuple[float, float] | None:
        """As evidence._touchdown: (t, speed) of the final touchdown, the vehicle on the floor until the end."""
        if self.p.ground_z is None or not self.p.armed or self.touch is None or self.touch["next"] is None:
            return None
        td = self.touch
        if td["v"] is not None:
            speed = float(np.linalg.norm(td["v"]))
        elif td["before"] is not None:
            t0, p0 = td["before"]
            speed = float(np.linalg.norm(td["p"] - p0) / max(td["t"] - t0, 1e-9))
        else:
            speed = float("nan")
        return td["next"], speed

    def evidence(self, ev: rp.Evidence) -> None:
        c = self.done
        ev.floor, ev.floor_judged = self.floor, self.floor_judged
        if c.clear is not None and c.finite:
            ev.dmin, ev.t_dmin = c.clear
            ev.dmin_to = "the floor" if c.to_floor else "an obstacle"
        ev.truth_collisions = self.obstacles.collisions
        ev.obstacle_min = self.obstacle
        ev.floor_min = c.floor_min
        ev.touchdown = self.touchdown()
        ev.phase_clear = [(c.phase[k], bool(k in self.phase_obstacle and self.phase_obstacle[k] < 0))
                          if k in c.phase_finite else None for k in range(self.p.n_ph)]
        ev.has_truth = True


class _Controller(ControllerFold):
    """/control/position where the law was in command: max|e1|, violation flags, Theorem 1."""

    def __init__(self, p: _Pass) -> None:
        self.p = p
        f, m = p.fields[POS], p.m
        super().__init__(f, p.shapes[POS], m)
        self.theorem: th.Theorem1Grouped | None = None
        if m:
            eps = law_bound(p.pos_first, p.shapes[POS], p.meta, m)
            self.theorem = th.Theorem1Grouped(rp.theorem_law(p.meta, eps), set(th.POSITION_FIELDS) <= f,
                                              p.names, "")
        checks = self.theorem is not None and self.theorem.fields_ok and not isinstance(self.theorem.law, str)
        self.rows = _Window(tuple(n for n in (*(th.POSITION_FIELDS if checks else ("e1",)), "violation") if n in f))

    def ready(self, safe: float) -> None:
        rows = self.rows
        b = len(rows.t) if safe == np.inf else int(np.searchsorted(rows.t, safe, side="left"))
        if not b:
            return
        cols = {n: v[:b] for n, v in rows.cols.items()}
        cols["t"] = rows.t[:b]
        use = self.p.covered(rows.t[:b], self.p.ref) if REF in self.p.present else np.zeros(b, bool)
        self.add_used(cols, use)
        if self.theorem is not None:
            self.theorem.add(cols, use)
            if self.theorem.too_many:
                raise NotOnePass
        rows.keep_from(b)
