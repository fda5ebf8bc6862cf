"""The safety and performance report of a run: did the vehicle stay inside its bound, over the whole flight.

``safety_report(run_log) -> SafetyReport``; ``.verdict`` is PASS, FAIL or INCOMPLETE and ``.ok`` is True for
PASS only (``spgc log report`` exits 0 / 1 / 5).

What is judged, phase by phase (spgc_drone.log.phases: one row per ``phase: a -> b`` of the flight):

- In every phase: collisions (ground-truth flags and collision events), failsafes, and the clearance of the
  vehicle body (ground-truth ``min_distance``, else the world's signed distance minus d_q).
- In airborne phases, from the lift-off to the final touchdown, the floor is an obstacle too: the body's
  height above it minus d_q counts in the clearance. In the ground phases (on the floor, the take-off climb,
  the landing descent), and while resting on the floor before the lift-off or after the final touchdown, the
  floor is what the vehicle leaves or reaches: there touchdown is not a collision. A touchdown is judged by
  its speed instead: the final touchdown (the vehicle on the floor until the log ends) faster than
  TOUCHDOWN_SPEED_MAX is a crash. A segment flown in the air (no arming in the log) counts the floor everywhere.
- In phases with a reference (the controller in command), also the error against the bound: the true
  ``/truth.p - /reference.p_d`` (reference interpolated to the truth times) against ``-eps_lo < e < eps_hi``
  from ``/control/position`` (held between samples) or the metadata; without ground truth (a real vehicle),
  the controller's measured ``e1``, and the report says so. ``/truth`` samples are counted once per time.

The verdict covers the whole flight. FAIL: evidence that the guarantee was broken (left the bound or the tube,
a collision, the body inside an obstacle or the floor, a failsafe, a hard touchdown). Otherwise PASS only on a
complete flight: a ``flight end: complete`` event, landed and disarmed after the last arming (a log with no
arming is a segment flown in the air and needs neither), the log neither truncated nor rebuilt by ``spgc log
recover`` from a cut-short file, and every airborne phase covered by ground truth: in each judged phase no
gap between judged truth samples, nor at its start or end, over spgc_drone.log.coverage.GAP_PERIODS periods.
Anything missing makes it INCOMPLETE, with what is missing.

The report also says whether Theorem 1's hypothesis held (spgc_drone.log.theorem): an estimate of the
estimation error sup|gbar xi| against what the proof needs for the gains flown. It is evidence about the proof,
not about the flight, and does not change the verdict. So does the control-period line: the controller's
period against the law's T, and how many of the measurement samples that reached the companion it used.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from spgc_drone.log import report_pass, report_stream
from spgc_drone.log.evidence import AxisReport, PhaseReport, SafetyReport
from spgc_drone.log.reader import RunLog

__all__ = ["AxisReport", "Comparison", "PhaseReport", "SafetyReport", "compare_runs", "run_labels", "safety_report"]


def safety_report(run: RunLog) -> SafetyReport:
    """Judge one run (see module docstring) in one pass over the chunks: memory is running reductions and a
    batch, whatever the length of the log (spgc_drone.log.report_pass; the logs it cannot reduce in one pass
    are read twice, spgc_drone.log.report_stream)."""
    try:
        return report_pass.safety_report_one_pass(run)
    except report_pass.NotOnePass:
        return report_stream.safety_report_streamed(run)


@dataclass(frozen=True)
class Comparison:
    reports: tuple[SafetyReport, ...]
    labels: tuple[str, ...]

    def text(self) -> str:
        rows: list[tuple[str, list[str]]] = [
            ("verdict", [r.verdict for r in self.reports]),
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


def run_labels(metadata: Sequence[Mapping[str, Any]], stems: Sequence[str]) -> list[str]:
    """Column names for runs side by side (their metadata and file stems): a run's ``label`` if it has one, else
    its mission's name, with the controller, then the start time (UTC), then its place added only where names
    would repeat."""
    parts = []
    for m, stem in zip(metadata, stems, strict=True):
        started = str(m.get("wall_start_utc") or "")
        parts.append((str(m.get("name") or stem), str(m.get("controller_name") or ""),
                      started[11:19] if len(started) >= 19 else ""))
    labels = [p[0] for p in parts]
    for extra in (1, 2):
        if len(set(labels)) < len(labels):
            labels = [f"{lab} {p[extra]}" if p[extra] and labels.count(lab) > 1 else lab
                      for lab, p in zip(labels, parts, strict=True)]
    if len(set(labels)) < len(labels):
        labels = [f"{lab} ({i + 1})" if labels.count(lab) > 1 else lab for i, lab in enumerate(labels)]
    return [str(m.get("label") or lab) for m, lab in zip(metadata, labels, strict=True)]


def compare_runs(runs: list[RunLog], labels: list[str] | None = None) -> Comparison:
    reports = tuple(safety_report(r) for r in runs)
    if labels is None:
        labels = run_labels([r.metadata for r in runs], [r.path.stem for r in runs])
    return Comparison(reports, tuple(labels))
