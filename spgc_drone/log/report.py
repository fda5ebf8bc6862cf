"""The safety and performance report of a run: did the vehicle stay inside its bound, by what margin.

``safety_report(run_log) -> SafetyReport``; ``.ok`` gates CI (``spgc log report`` exits 1 when False).

The error judged is the true one, ``/truth.p - /reference.p_d`` (reference interpolated to the truth
times), against the bound ``-eps_lo < e < eps_hi`` from ``/control/position`` (held between samples) or the
metadata. Without ground truth (a real vehicle) the controller's measured ``e1`` is judged instead, and
the report says so. The window is the tracking phase, between the events ``tracking start`` and
``tracking end`` (spgc_drone.log.events), else the whole run. Collisions, failsafes and the minimum
distance to obstacles count over the whole run: a crash on landing is still a crash.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from spgc_drone.log.events import EventKind
from spgc_drone.log.reader import RunLog

TOPIC_POSITION = "/control/position"
TOPIC_REFERENCE = "/reference"
TOPIC_TRUTH = "/truth"
TOPIC_TUBE = "/tube"
# what the report reads: a 2-hour log's report holds these columns only
REPORT_FIELDS = {
    TOPIC_TRUTH: ("p", "min_distance", "collision"),
    TOPIC_POSITION: ("e1", "eps_lo", "eps_hi", "violation"),
    TOPIC_REFERENCE: ("p_d",),
    TOPIC_TUBE: ("k_lo", "k_hi"),
}


@dataclass(frozen=True)
class AxisReport:
    axis: str
    eps_lo: float  # tightest bound seen in the window, each side (positive numbers)
    eps_hi: float
    max_abs_e: float
    rms_e: float
    min_margin: float  # min over the window of min(e + eps_lo, eps_hi - e); negative = outside
    t_min_margin: float
    inside_pct: float
    max_abs_e1: float | None  # the controller's measured e1, for comparison with the true error
    min_tube_margin: float | None


@dataclass(frozen=True)
class Incident:
    t: float
    text: str


@dataclass(frozen=True)
class SafetyReport:
    path: str
    ok: bool
    reasons: tuple[str, ...]
    source: str  # "truth" or "measured"
    window: tuple[float, float]
    window_source: str  # "tracking events" or "whole run"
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

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def text(self) -> str:
        L = []
        L.append(f"SP-PGC run report: {self.path}")
        L.append(
            f"mission {self.mission}  seed {self.seed}  revision {self.revision}  log {self.duration:.2f} s"
            + ("" if self.complete else "  (TRUNCATED log)")
        )
        L.append(
            f"window {self.window[0]:.3f}-{self.window[1]:.3f} s ({self.window_source}); error from "
            + (
                "ground truth (/truth.p - /reference.p_d)"
                if self.source == "truth"
                else "the controller's measured e1 (no ground truth in this log)"
            )
            + f", {self.samples} samples"
        )
        if self.axes:
            L.append("")
            L.append(
                f"{'axis':<5} {'bound [-lo, +hi]':>18} {'max|e|':>9} {'RMS':>9} {'min margin (at s)':>21} "
                f"{'inside %':>9} {'max|e1|':>9} {'tube mrg':>9}"
            )
            for a in self.axes:
                e1 = f"{a.max_abs_e1:9.4f}" if a.max_abs_e1 is not None else f"{'-':>9}"
                tube = f"{a.min_tube_margin:9.4f}" if a.min_tube_margin is not None else f"{'-':>9}"
                L.append(
                    f"{a.axis:<5} {f'[-{a.eps_lo:.4f}, +{a.eps_hi:.4f}]':>18} {a.max_abs_e:9.4f} "
                    f"{a.rms_e:9.4f} {f'{a.min_margin:.4f} ({a.t_min_margin:.3f})':>21} {a.inside_pct:9.3f} "
                    f"{e1} {tube}"
                )
            L.append("")
            L.append(
                f"inside the bound on every axis: {self.inside_pct:.3f} % of samples; tightest margin "
                f"{self.min_margin:.4f} m on {self.axis_min_margin} at {self.t_min_margin:.3f} s"
            )
        if self.min_tube_margin is not None:
            L.append(f"tube (planner's free space minus d_q): min margin {self.min_tube_margin:.4f} m")
        if self.min_distance is not None:
            L.append(
                f"obstacles: min distance of the vehicle body {self.min_distance:.4f} m at "
                f"{self.t_min_distance:.3f} s (ground truth)"
            )
        L.append("collisions: " + (", ".join(f"{c.text} at {c.t:.3f} s" for c in self.collisions) or "none"))
        L.append("failsafes: " + (", ".join(f"{c.text} at {c.t:.3f} s" for c in self.failsafes) or "none"))
        L.append(
            "safety events: "
            + (", ".join(f"{c.text} at {c.t:.3f} s" for c in self.safety_events) or "none")
            + f"; controller violation flags: {self.violation_flags}"
        )
        if self.ok:
            L.append(
                f"VERDICT: PASS - strictly inside the bound at all {self.samples} samples of the window "
                f"({'ground truth' if self.source == 'truth' else 'measured e1'}), no collision, no failsafe"
            )
        else:
            L.append("VERDICT: FAIL - " + "; ".join(self.reasons))
        return "\n".join(L)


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


def _bounds(run: RunLog, t: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray] | None:
    if run.has(TOPIC_POSITION):
        pos = run.series(TOPIC_POSITION)
        if "eps_lo" in pos and "eps_hi" in pos and pos["eps_lo"].ndim == 2 and pos["eps_lo"].shape[1] == m:
            return _hold(pos["t"], pos["eps_lo"], t), _hold(pos["t"], pos["eps_hi"], t)
    meta = run.metadata
    if "eps_lo" in meta and "eps_hi" in meta:
        lo = np.broadcast_to(np.asarray(meta["eps_lo"], float), (m,))
        hi = np.broadcast_to(np.asarray(meta["eps_hi"], float), (m,))
        return np.tile(lo, (len(t), 1)), np.tile(hi, (len(t), 1))
    return None


def _min_distance(run: RunLog, truth: dict[str, np.ndarray] | None) -> tuple[float | None, float | None]:
    if truth is None or not len(truth["t"]):
        return None, None
    if "min_distance" in truth:
        d = np.asarray(truth["min_distance"], float).reshape(len(truth["t"]), -1).min(axis=1)
    else:
        from spgc_drone.log.metadata import world_from_dict

        world = world_from_dict(run.world) if run.world else None
        p = truth.get("p")
        if world is None or p is None or p.shape[1] != 3:
            return None, None
        d = world.signed_distance(p) - float(run.metadata.get("d_q", 0.0))
    k = int(np.argmin(d))
    return float(d[k]), float(truth["t"][k])


def safety_report(run: RunLog) -> SafetyReport:
    """Judge one run (see module docstring)."""
    reasons: list[str] = []
    meta = run.metadata
    w0, w1, wsrc = tracking_window(run)
    run.load(REPORT_FIELDS)  # one pass over the chunks, only the fields judged (others load on first use)
    truth = run.series(TOPIC_TRUTH) if run.has(TOPIC_TRUTH) else None
    pos = run.series(TOPIC_POSITION) if run.has(TOPIC_POSITION) else None
    ref = run.series(TOPIC_REFERENCE) if run.has(TOPIC_REFERENCE) else None

    source = "truth"
    t = e = None
    if truth is not None and ref is not None and "p" in truth and "p_d" in ref and len(ref["t"]):
        tt = truth["t"]
        sel = (tt >= max(w0, ref["t"][0])) & (tt <= min(w1, ref["t"][-1]))
        t = tt[sel]
        e = truth["p"][sel] - _interp(ref["t"], ref["p_d"], t)
    elif pos is not None and "e1" in pos:
        source = "measured"
        sel = (pos["t"] >= w0) & (pos["t"] <= w1)
        t, e = pos["t"][sel], pos["e1"][sel]
    else:
        reasons.append("nothing to judge: the log has neither /truth with /reference nor /control/position")

    axes: list[AxisReport] = []
    inside_pct = 0.0
    min_margin, t_min, axis_min = float("nan"), float("nan"), "-"
    min_tube = None
    m = e.shape[1] if e is not None and e.ndim == 2 else 0
    names = axis_names(m, meta.get("kind"))
    if e is not None and len(t) == 0:
        reasons.append("no samples inside the tracking window")
    elif e is not None:
        bounds = _bounds(run, t, m)
        if bounds is None:
            reasons.append("no bound eps recorded (/control/position eps_lo/eps_hi or metadata)")
            lo = hi = np.full_like(e, np.inf)
        else:
            lo, hi = bounds
        margin = np.minimum(e + lo, hi - e)
        inside = (e > -lo) & (e < hi)
        tube_margin = None
        if run.has(TOPIC_TUBE):
            tube = run.series(TOPIC_TUBE)
            if tube.get("k_lo") is not None and tube["k_lo"].ndim == 2 and tube["k_lo"].shape[1] == m:
                tube_margin = np.minimum(e + _hold(tube["t"], tube["k_lo"], t), _hold(tube["t"], tube["k_hi"], t) - e)
                min_tube = float(tube_margin.min())
        e1_abs = None
        if pos is not None and "e1" in pos and pos["e1"].ndim == 2 and pos["e1"].shape[1] == m:
            psel = (pos["t"] >= w0) & (pos["t"] <= w1)
            if psel.any():
                e1_abs = np.abs(pos["e1"][psel]).max(axis=0)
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
        all_inside = inside.all(axis=1)
        inside_pct = float(100.0 * all_inside.mean())
        flat = int(np.argmin(margin))
        jrow, kcol = divmod(flat, m)
        min_margin, t_min, axis_min = float(margin[jrow, kcol]), float(t[jrow]), names[kcol]
        if not all_inside.all():
            first = float(t[np.argmax(~all_inside)])
            reasons.append(
                f"left the bound: {100.0 - inside_pct:.3f} % of samples outside, first at {first:.3f} s, "
                f"worst {min_margin:.4f} m on {axis_min} at {t_min:.3f} s"
            )
        if min_tube is not None and min_tube <= 0:
            reasons.append(f"left the planned tube: margin {min_tube:.4f} m")

    violations = 0
    if pos is not None and "violation" in pos:
        psel = (pos["t"] >= w0) & (pos["t"] <= w1)
        violations = int(np.count_nonzero(pos["violation"][psel]))
        if violations:
            reasons.append(f"controller flagged {violations} bound violations (measured e1)")

    collisions = [
        Incident(c, "collision (ground truth)")
        for c in (_episodes(truth["t"], truth["collision"]) if truth is not None and "collision" in truth else [])
    ]
    collisions += [Incident(ev.t, ev.text) for ev in run.events if ev.kind is EventKind.COLLISION]
    collisions.sort(key=lambda c: c.t)
    if collisions:
        reasons.append(f"{len(collisions)} collision record(s), first at {collisions[0].t:.3f} s")
    dmin, tdmin = _min_distance(run, truth)
    if dmin is not None and dmin < 0 and not collisions:
        reasons.append(f"vehicle body inside an obstacle: distance {dmin:.4f} m at {tdmin:.3f} s")
    failsafes = tuple(Incident(ev.t, ev.text) for ev in run.events if ev.kind is EventKind.FAILSAFE)
    if failsafes:
        reasons.append(f"{len(failsafes)} failsafe(s), first '{failsafes[0].text}' at {failsafes[0].t:.3f} s")
    safety = tuple(Incident(ev.t, ev.text) for ev in run.events if ev.kind is EventKind.SAFETY)
    if not run.complete:
        reasons.append("the log is truncated (the run did not finish cleanly; see `spgc log recover`)")

    return SafetyReport(
        path=str(run.path),
        ok=not reasons,
        reasons=tuple(reasons),
        source=source,
        window=(float(w0), float(w1)),
        window_source=wsrc,
        samples=0 if t is None else len(t),
        axes=tuple(axes),
        inside_pct=inside_pct,
        min_margin=min_margin,
        t_min_margin=t_min,
        axis_min_margin=axis_min,
        min_tube_margin=min_tube,
        min_distance=dmin,
        t_min_distance=tdmin,
        collisions=tuple(collisions),
        failsafes=failsafes,
        safety_events=safety,
        violation_flags=violations,
        complete=run.complete,
        mission=str(meta.get("name") or meta.get("mission_name") or "?"),
        seed=meta.get("seed"),
        revision=str(meta.get("code_revision", "unknown")),
        duration=run.duration,
    )


@dataclass(frozen=True)
class Comparison:
    reports: tuple[SafetyReport, ...]
    labels: tuple[str, ...]

    def text(self) -> str:
        rows: list[tuple[str, list[str]]] = [
            ("verdict", ["PASS" if r.ok else "FAIL" for r in self.reports]),
            ("samples", [str(r.samples) for r in self.reports]),
            ("inside bound %", [f"{r.inside_pct:.3f}" for r in self.reports]),
            ("min margin m", [f"{r.min_margin:.4f} ({r.axis_min_margin})" for r in self.reports]),
        ]
        n_axes = max((len(r.axes) for r in self.reports), default=0)
        for k in range(n_axes):
            name = next(r.axes[k].axis for r in self.reports if len(r.axes) > k)
            rows.append(
                (
                    f"max|e| {name} m",
                    [f"{r.axes[k].max_abs_e:.4f}" if len(r.axes) > k else "-" for r in self.reports],
                )
            )
            rows.append(
                (
                    f"RMS {name} m",
                    [f"{r.axes[k].rms_e:.4f}" if len(r.axes) > k else "-" for r in self.reports],
                )
            )
        rows.append(
            (
                "min distance m",
                [f"{r.min_distance:.4f}" if r.min_distance is not None else "-" for r in self.reports],
            )
        )
        rows.append(("collisions", [str(len(r.collisions)) for r in self.reports]))
        rows.append(("failsafes", [str(len(r.failsafes)) for r in self.reports]))
        width = max(14, *(len(lb) for lb in self.labels))
        out = [f"{'':<16}" + "".join(f"{lb:>{width + 2}}" for lb in self.labels)]
        for name, cells in rows:
            out.append(f"{name:<16}" + "".join(f"{c:>{width + 2}}" for c in cells))
        return "\n".join(out)

    def to_dict(self) -> dict[str, Any]:
        return {label: r.to_dict() for label, r in zip(self.labels, self.reports, strict=True)}


def compare_runs(runs: list[RunLog], labels: list[str] | None = None) -> Comparison:
    reports = tuple(safety_report(r) for r in runs)
    if labels is None:
        labels = [r.metadata.get("label") or r.path.stem[-24:] for r in runs]
    return Comparison(reports, tuple(labels))
