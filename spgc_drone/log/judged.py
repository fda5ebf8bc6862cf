"""The streamed reports' running reductions, written once for the one-pass (report_pass) and the two-pass
(report_stream) readers, so the two cannot drift apart.

Both fold the judged samples block by block, in time order, into the same accumulators; they differ only
in how a sample is named: the one pass by its time, the two passes by its index among the driver's samples
(``key``, increasing within and across blocks). ``time_of`` turns a key back into a time at the end.

The reductions are the ones evidence.flight_evidence computes on whole arrays: first-occurrence minima and
maxima, with NaN winning as numpy's argmin/max have it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from spgc_drone.log import coverage as cv
from spgc_drone.log import evidence as rp

Best = tuple[float, Any]  # (value, key of the sample where it is)


def first_min(best: Best | None, values: np.ndarray, keys: np.ndarray | int) -> Best | None:
    """A running np.argmin (value, key) over samples in order: the first minimum wins, a NaN beats everything
    (the first NaN). ``keys`` names each value (increasing), or is the key of the first when they are
    consecutive integers."""
    if not len(values):
        return best
    j = int(np.argmin(values))
    v = float(values[j])
    if best is None or (not np.isnan(best[0]) and (np.isnan(v) or v < best[0])):
        return v, (keys + j if isinstance(keys, int) else keys[j].item())
    return best


def later_min(a: Best | None, b: Best | None) -> Best | None:
    """Merge two running argmins, ``b`` over later samples than ``a``."""
    if a is None or (b is not None and not np.isnan(a[0]) and (np.isnan(b[0]) or b[0] < a[0])):
        return b
    return a


def groups(phase_idx: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Starts and phase numbers of the runs of one phase in a block (samples are in time order)."""
    starts = np.concatenate([[0], np.flatnonzero(np.diff(phase_idx)) + 1])
    return starts, phase_idx[starts].tolist()


def fold_phase(acc: dict[int, float], phase_idx: np.ndarray, values: np.ndarray, op: Any) -> None:
    """Per phase, a NaN-propagating running max or min (op = np.maximum or np.minimum) of rows of values."""
    if not len(phase_idx):
        return
    starts, phases = groups(phase_idx)
    per = op.reduceat(values, starts, axis=0)
    per = op.reduce(per.reshape(len(starts), -1), axis=1)
    for k, v in zip(phases, per.tolist(), strict=True):
        acc[k] = float(v if k not in acc else op(acc[k], v))


def held(t_src: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The rows evidence._hold takes: the last sample at or before each t (before the first: the first)."""
    return np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, len(t_src) - 1)


class Bound:
    """Where the judged samples' bound comes from: /control/position's eps_lo and eps_hi rows (held at each
    sample), else the metadata's, else none (every sample inside, ``no_bound`` said in the report)."""

    def __init__(self, pos_fields: set[str], pos_shapes: Mapping[str, tuple[int, ...]],
                 meta: Mapping[str, Any], m: int) -> None:
        self.from_pos = ({"eps_lo", "eps_hi"} <= pos_fields and pos_shapes.get("eps_lo") == (m,)
                         and pos_shapes.get("eps_hi") == (m,))
        self.meta: tuple[np.ndarray, np.ndarray] | None = None
        if not self.from_pos and "eps_lo" in meta and "eps_hi" in meta:
            self.meta = (np.broadcast_to(np.asarray(meta["eps_lo"], float), (m,)),
                         np.broadcast_to(np.asarray(meta["eps_hi"], float), (m,)))
        self.none = not self.from_pos and self.meta is None

    def fixed(self, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) per sample of ``e`` when the bound is not read from the controller's rows."""
        if self.meta is not None:
            return np.tile(self.meta[0], (len(e), 1)), np.tile(self.meta[1], (len(e), 1))
        inf = np.full_like(e, np.inf)
        return inf, inf


class JudgedFold:
    """The error of the judged samples against their bound and the tube, folded block by block: bound
    minima, max|e|, RMS sums, min margin per axis and overall with its sample, inside counts, the first
    sample outside, per-phase max|e| and min margin, the judged window, the tube's min margin."""

    def __init__(self, m: int) -> None:
        self.m = m
        self.n = 0
        self.lo_min = np.full(m, np.inf)
        self.hi_min = np.full(m, np.inf)
        self.max_abs = np.full(m, -np.inf)
        self.sumsq = np.zeros(m)
        self.axis_min: list[Best | None] = [None] * m
        self.inside = np.zeros(m, np.int64)
        self.all_inside = 0
        self.first_out: Any = None
        self.flat_min: tuple[float, Any, int] | None = None  # (margin, key, axis)
        self.tube_min = np.full(m, np.inf)
        self.tube_any = False
        self.phase_max: dict[int, float] = {}
        self.phase_min: dict[int, float] = {}
        self.window: tuple[float, float] | None = None  # times of the first and last judged sample
        self.coverage = cv.Coverage()

    def add(self, keys: np.ndarray, t: np.ndarray, phase_idx: np.ndarray, e: np.ndarray, lo: np.ndarray,
            hi: np.ndarray) -> None:
        """Fold one block of judged samples (keys and times increasing, after every earlier block's)."""
        if not len(t):
            return
        m = self.m
        margin = np.minimum(e + lo, hi - e)
        inside = (e > -lo) & (e < hi)
        self.lo_min = np.minimum(self.lo_min, lo.min(axis=0))
        self.hi_min = np.minimum(self.hi_min, hi.min(axis=0))
        abs_e = np.abs(e)
        self.max_abs = np.maximum(self.max_abs, abs_e.max(axis=0))
        self.sumsq += np.sum(e ** 2, axis=0)
        for k in range(m):
            self.axis_min[k] = first_min(self.axis_min[k], margin[:, k], keys)
        self.inside += inside.sum(axis=0)
        every = inside.all(axis=1)
        self.all_inside += int(every.sum())
        if self.first_out is None and not every.all():
            self.first_out = keys[np.argmax(~every)].item()
        flat = margin.ravel()
        jf = int(np.argmin(flat))
        v = float(flat[jf])
        best = self.flat_min
        if best is None or (not np.isnan(best[0]) and (np.isnan(v) or v < best[0])):
            self.flat_min = (v, keys[jf // m].item(), jf % m)
        fold_phase(self.phase_max, phase_idx, abs_e, np.maximum)
        fold_phase(self.phase_min, phase_idx, margin, np.minimum)
        self.window = (self.window[0] if self.window else float(t[0]), float(t[-1]))
        self.coverage.add(t, phase_idx)
        self.n += len(t)

    def add_tube(self, e: np.ndarray, k_lo: np.ndarray, k_hi: np.ndarray) -> None:
        """Judged samples inside the tube's time span, with the tube held at each."""
        if not len(e):
            return
        tm = np.minimum(e + k_lo, k_hi - e)
        self.tube_min = np.minimum(self.tube_min, tm.min(axis=0))
        self.tube_any = True

    def evidence(self, ev: rp.Evidence, names: list[str], n_phases: int, no_bound: bool,
                 e1_max: np.ndarray | None, time_of: Callable[[Any], float]) -> None:
        """Fill the judged fields of ``ev`` (needs n > 0); ``time_of`` maps a key to its sample's time."""
        axes = []
        for k in range(self.m):
            axis_min = self.axis_min[k]
            assert axis_min is not None  # every judged block sets it, and there was one (n > 0)
            axes.append(rp.AxisReport(
                axis=names[k], eps_lo=float(self.lo_min[k]), eps_hi=float(self.hi_min[k]),
                max_abs_e=float(self.max_abs[k]), rms_e=float(np.sqrt(self.sumsq[k] / self.n)),
                min_margin=axis_min[0], t_min_margin=time_of(axis_min[1]),
                inside_pct=float(100.0 * (self.inside[k] / self.n)),
                max_abs_e1=float(e1_max[k]) if e1_max is not None else None,
                min_tube_margin=float(self.tube_min[k]) if self.tube_any else None))
        ev.no_bound = no_bound
        ev.axes = tuple(axes)
        ev.inside_pct = float(100.0 * (self.all_inside / self.n))
        assert self.flat_min is not None and self.window is not None
        ev.min_margin, key, k_min = self.flat_min
        ev.t_min_margin, ev.axis_min_margin = time_of(key), names[k_min]
        ev.first_outside = time_of(self.first_out) if self.first_out is not None else None
        ev.min_tube = float(self.tube_min.min()) if self.tube_any else None
        ev.phase_e = [(self.phase_max[k], self.phase_min[k]) if k in self.phase_max else None
                      for k in range(n_phases)]
        ev.window = self.window
        if ev.source == "truth":
            ev.coverage = self.coverage


def law_bound(first: Mapping[str, np.ndarray], pos_shapes: Mapping[str, tuple[int, ...]], meta: Mapping[str, Any],
              m: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The bound Theorem 1 is checked against: the controller's first logged eps rows, else the metadata's."""
    if "eps_lo" in first and "eps_hi" in first and pos_shapes.get("eps_lo") == (m,):
        return np.asarray(first["eps_lo"]), np.asarray(first["eps_hi"])
    if "eps_lo" in meta and "eps_hi" in meta:
        return (np.broadcast_to(np.asarray(meta["eps_lo"], float), (m,)),
                np.broadcast_to(np.asarray(meta["eps_hi"], float), (m,)))
    return None


class Obstacles:
    """The body's distance to the obstacles, ground-truth sample by sample: /truth's min_distance where it is
    logged, else the world's signed distance at p (the floor apart: it is judged on its own) minus d_q.
    Collisions are the starts of /truth's collision flag, across blocks."""

    def __init__(self, meta: Mapping[str, Any], truth_fields: set[str],
                 truth_shapes: Mapping[str, tuple[int, ...]]) -> None:
        self.d_q = float(meta.get("d_q", 0.0))
        self.min_distance = "min_distance" in truth_fields
        self.world = None
        if not self.min_distance and "p" in truth_fields and truth_shapes.get("p") == (3,):
            world = rp._world(dict(meta))
            if world is not None:
                from sim.physics.collision import without_floor

                self.world = without_floor(world)
        self.collisions: list[float] = []
        self.prev_collision = False

    def distance(self, min_distance: np.ndarray | None, p: np.ndarray | None) -> np.ndarray | None:
        """Per sample (rows of the block, ``min_distance`` and ``p`` as logged), or None if nothing tells."""
        if self.min_distance and min_distance is not None:
            return np.asarray(min_distance, float).reshape(len(min_distance), -1).min(axis=1)
        if self.world is not None and p is not None:
            return self.world.signed_distance(p) - self.d_q
        return None

    def add_collisions(self, flags: np.ndarray, t: np.ndarray) -> None:
        """The times where the collision flag turns on, in this block (after the previous one)."""
        if not len(flags):
            return
        fl = np.asarray(flags, bool)
        starts = np.flatnonzero(fl & ~np.concatenate([[self.prev_collision], fl[:-1]]))
        self.collisions += t[starts].tolist()
        self.prev_collision = bool(fl[-1])


class ControllerFold:
    """/control/position's samples where the law was in command (``use``): max|e1| per axis, violation flags."""

    def __init__(self, pos_fields: set[str], pos_shapes: Mapping[str, tuple[int, ...]], m: int) -> None:
        self.e1 = "e1" in pos_fields and pos_shapes.get("e1") == (m,)
        self.e1_max = np.full(m, -np.inf)
        self.any_use = False
        self.violation = "violation" in pos_fields
        self.violations = 0
        self.periods: dict[int, int] = {}  # the periods between samples in command (coverage.count_periods)
        self._last: tuple[float, bool] | None = None

    def add_used(self, cols: Mapping[str, np.ndarray], use: np.ndarray) -> None:
        self.any_use |= bool(use.any())
        self._last = cv.count_periods(self.periods, cols["t"], use, self._last)
        if self.violation:
            self.violations += int(np.count_nonzero(np.asarray(cols["violation"])[use]))
        if self.e1 and use.any():
            self.e1_max = np.maximum(self.e1_max, np.abs(np.asarray(cols["e1"])[use]).max(axis=0))
