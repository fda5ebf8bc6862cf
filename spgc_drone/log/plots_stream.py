"""The figures of a long log from one streamed pass: bounded memory whatever the length of the log.

``reduced(run, fields)`` reads the plotted columns chunk by chunk (RunLog.stream) and keeps, per time bucket
(BUCKETS over the log's span, a few per pixel column), the rows where each plotted column has its minimum
and its maximum, and the bucket's first and last row: real samples, so a one-sample spike still shows and
lines join samples that were logged. The true error p - p_d is computed per batch before any reduction
(the reference interpolated at the ground-truth times, each sample once the reference has been read past
it) and reduced the same way. The result answers ``series``/``has`` like the RunLog, so the figure builders
of spgc_drone.log.plots draw it unchanged; logs with fewer than LONG samples in every topic are drawn from
their whole arrays, as before.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from spgc_drone.log.evidence import TOPIC_REFERENCE, TOPIC_TRUTH, _interp
from spgc_drone.log.reader import RunLog

BUCKETS = 2000
LONG = 200_000
ERROR = "/plot/error"  # the reduced true error p - p_d: {"t", "e"}


def is_long(run: RunLog, topics: Any) -> bool:
    return any(run.has(t) and run.topics[t].count > LONG for t in topics)


class _Extremes:
    """One topic's rows reduced to the extreme rows of each time bucket (the last bucket kept open)."""

    def __init__(self, t0: float, width: float) -> None:
        self.t0, self.width = t0, width
        self.done: list[dict[str, np.ndarray]] = []
        self.open: dict[str, np.ndarray] | None = None  # the chosen rows of the bucket still filling

    def add(self, cols: dict[str, np.ndarray]) -> None:
        cols = {k: np.asarray(v) for k, v in cols.items() if np.asarray(v).dtype != object}
        if not len(cols.get("t", ())):
            return
        if self.open is not None:
            cols = {k: np.concatenate([self.open[k], cols[k]]) for k in self.open}
        t = np.asarray(cols["t"], float)
        b = np.floor((t - self.t0) / self.width).astype(np.int64)
        if np.any(np.diff(b) < 0):
            b = np.maximum.accumulate(b)  # times running back stay in the bucket reached
        starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
        ends = np.r_[starts[1:], len(t)]
        pick = np.zeros(len(t), bool)
        pick[starts] = True
        pick[ends - 1] = True
        for k, v in cols.items():
            if k == "t" or v.dtype.kind not in "fiub":
                continue
            flat = v.reshape(len(v), -1).astype(float)
            for c in range(flat.shape[1]):
                x = flat[:, c]
                for op in (np.minimum, np.maximum):
                    ext = op.reduceat(x, starts)
                    hit = x == np.repeat(ext, ends - starts)
                    hit |= np.isnan(x) & np.repeat(np.isnan(ext), ends - starts)
                    first = np.unique(np.searchsorted(starts, np.flatnonzero(hit), side="right") - 1,
                                      return_index=True)[1]
                    pick[np.flatnonzero(hit)[first]] = True
        last = starts[-1]
        keep = np.flatnonzero(pick)
        closed, tail = keep[keep < last], keep[keep >= last]
        if len(closed):
            self.done.append({k: v[closed] for k, v in cols.items()})
        self.open = {k: v[tail] for k, v in cols.items()}

    def result(self) -> dict[str, np.ndarray]:
        parts = self.done + ([self.open] if self.open is not None else [])
        if not parts:
            return {"t": np.zeros(0)}
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


class Reduced:
    """A RunLog stand-in for the figure builders: the reduced series of the fields read (see module doc)."""

    def __init__(self, run: RunLog, series: dict[str, dict[str, np.ndarray]]) -> None:
        self._run = run
        self._series = series

    def __getattr__(self, name: str) -> Any:
        return getattr(self._run, name)

    def has(self, topic: str) -> bool:
        return topic in self._series and len(self._series[topic]["t"]) > 0

    def series(self, topic: str, fields: Any = None) -> dict[str, np.ndarray]:
        if topic not in self._series:
            return self._run.series(topic, fields)
        return self._series[topic]

    def load(self, *args: Any, **kwargs: Any) -> None:
        """Nothing to load: the series are reduced already."""

    def release(self) -> None:
        """Nothing cached to drop."""


def reduced(run: RunLog, fields: dict[str, tuple[str, ...]], error: bool = False) -> Reduced:
    """One streamed pass over ``fields`` (topic -> columns); with ``error``, the true error as ERROR too."""
    span = max(run.end_time - run.start_time, 1e-9)
    width = span / BUCKETS
    ext = {t: _Extremes(run.start_time, width) for t in fields if run.has(t)}
    err = _Error(run, _Extremes(run.start_time, width)) if error else None
    for batch in run.stream({t: f for t, f in fields.items() if run.has(t)}):
        for topic, cols in batch.items():
            ext[topic].add(cols)
        if err is not None:
            err.add(batch, run.stream_chunk)
    if err is not None:
        err.finish()
    out = {t: e.result() for t, e in ext.items()}
    if err is not None and err.ok:
        out[ERROR] = err.out.result()
    return Reduced(run, out)


class _Error:
    """p - p_d at the ground-truth times within the reference's span, batch by batch."""

    def __init__(self, run: RunLog, out: _Extremes) -> None:
        self.out = out
        self.ok = run.has(TOPIC_TRUTH) and run.has(TOPIC_REFERENCE)
        self.ref_last_chunk = run.last_chunk(TOPIC_REFERENCE) if self.ok else -1
        self.ref_t = np.zeros(0)
        self.ref_p = np.zeros((0, 0))
        self.ref_first: float | None = None
        self.truth_t = np.zeros(0)
        self.truth_p = np.zeros((0, 0))

    def add(self, batch: dict[str, dict[str, np.ndarray]], chunk: int) -> None:
        if not self.ok:
            return
        ref, truth = batch.get(TOPIC_REFERENCE), batch.get(TOPIC_TRUTH)
        if ref is not None and "p_d" in ref and len(ref["t"]):
            self.ref_first = float(ref["t"][0]) if self.ref_first is None else self.ref_first
            self.ref_t = np.concatenate([self.ref_t, ref["t"]]) if len(self.ref_t) else np.array(ref["t"], float)
            pd = np.asarray(ref["p_d"], float)
            self.ref_p = np.concatenate([self.ref_p, pd]) if len(self.ref_p) else np.array(pd)
        if truth is not None and "p" in truth and len(truth["t"]):
            tp = np.asarray(truth["p"], float)
            self.truth_t = np.concatenate([self.truth_t, truth["t"]]) if len(self.truth_t) else np.array(truth["t"])
            self.truth_p = np.concatenate([self.truth_p, tp]) if len(self.truth_p) else np.array(tp)
        if self.ref_first is None and truth is not None and "p" in truth:  # before the reference: not drawn
            self.truth_t, self.truth_p = np.array(truth["t"], float), np.array(truth["p"], float)
        self._ready(np.inf if chunk >= self.ref_last_chunk else (self.ref_t[-1] if len(self.ref_t) else -np.inf))

    def _ready(self, safe: float) -> None:
        if not len(self.truth_t) or not len(self.ref_t) or self.ref_first is None:
            return
        b = len(self.truth_t) if safe == np.inf else int(np.searchsorted(self.truth_t, safe, side="left"))
        t, p = self.truth_t[:b], self.truth_p[:b]
        sel = (t >= self.ref_first) & (t <= self.ref_t[-1])
        if sel.any():
            self.out.add({"t": t[sel], "e": p[sel] - _interp(self.ref_t, self.ref_p, t[sel])})
        self.truth_t, self.truth_p = self.truth_t[b:], self.truth_p[b:]
        nxt = self.truth_t[0] if len(self.truth_t) else (t[-1] if len(t) else -np.inf)
        cut = max(int(np.searchsorted(self.ref_t, nxt, side="right")) - 1, 0)
        self.ref_t, self.ref_p = self.ref_t[cut:], self.ref_p[cut:]

    def finish(self) -> None:
        if self.ok:
            self._ready(np.inf)
        self.ok = self.ok and self.ref_first is not None
