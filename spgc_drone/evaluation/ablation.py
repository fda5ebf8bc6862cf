"""Run the controller acceptance and stress cases in-process and tabulate them (``spgc demo``, ``spgc ablation``)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from spgc_drone.cases import Case
from spgc_drone.control.config import ControllerConfig
from spgc_drone.control.quad import SPGCQuadController
from spgc_drone.harness import RunResult, run_closed_loop

EPS = np.full(3, 0.05)


def run_case(case: Case, config: ControllerConfig, eps_lo=EPS, eps_hi=EPS) -> RunResult:
    """One case with one controller configuration, in-process at the case's rate."""
    rate = case.control_rate_hz or case.sim.rate_hz
    ctrl = SPGCQuadController(config, eps_lo, eps_hi, rate)
    return run_closed_loop(case.sim, ctrl, case.reference, case.duration, eps_lo, eps_hi,
                           control_rate_hz=case.control_rate_hz, diverged_error=case.lost_error)


def settled(run: RunResult, t_from: float | None) -> bool:
    """Whether the true error stays strictly inside the bound from ``t_from`` on (None: over the whole run)."""
    if run.diverged:
        return False
    sel = run.t >= (t_from or 0.0)
    e = run.e[sel]
    return bool(np.all((e < run.eps_hi) & (e > -run.eps_lo)))


def family_cell(run: RunResult, case: Case) -> str:
    """A family-table cell: worst-axis max |e| in mm; '!' broke the bound, '*' not back inside eps (and
    staying there) from 3 s after the disturbance ended, LOC lost control."""
    if run.diverged:
        return "LOC"
    worst = float(np.max(run.max_abs_e)) * 1000.0
    mark = "" if run.inside else " !"
    if case.settle_from is not None and not run.inside and not settled(run, case.settle_from):
        mark += "*"
    return f"{worst:.1f}{mark}"


def cell(run: RunResult) -> str:
    """A table cell: worst-axis max |e| in mm, or LOC (loss of control), '!' when it broke the bound."""
    if run.diverged:
        return "LOC"
    worst = float(np.max(run.max_abs_e)) * 1000.0
    return f"{worst:.1f}{'' if run.inside else ' !'}"


def summary(run: RunResult) -> str:
    """A few lines a user reads after a run: per-axis max |e|, RMS and margin against eps."""
    axes = "xyz"
    lines = [f"{'axis':>4} {'max|e| mm':>10} {'rms mm':>8} {'bound mm':>9} {'margin mm':>10}"]
    for i in range(len(run.max_abs_e)):
        lines.append(
            f"{axes[i]:>4} {run.max_abs_e[i] * 1e3:10.2f} {run.rms_e[i] * 1e3:8.2f} "
            f"{min(run.eps_lo[i], run.eps_hi[i]) * 1e3:9.1f} {run.margin[i] * 1e3:10.2f}"
        )
    verdict = "KEPT" if run.inside else "BROKEN"
    lines.append(
        f"guarantee {verdict}: {len(run.t)} samples, bound violations {run.violations}, "
        f"thrust-limited samples {run.saturated}, lost control: {'yes' if run.diverged else 'no'}"
    )
    return "\n".join(lines)


def ablation_table(cases: Iterable[Case], configs: dict[str, ControllerConfig], progress=None) -> str:
    """Cases x configurations, worst-axis max |e| in mm (eps = 50 mm); '!' marks a broken bound."""
    cases = list(cases)
    names = list(configs)
    width = max(len(c.name) for c in cases) + 2
    header = f"{'case':<{width}}" + "".join(f"{n:>16}" for n in names)
    lines = [header, "-" * len(header)]
    for case in cases:
        cells = []
        for name in names:
            cells.append(family_cell(run_case(case, configs[name]), case))
            if progress:
                progress(case.name, name)
        lines.append(f"{case.name:<{width}}" + "".join(f"{c:>16}" for c in cells))
    return "\n".join(lines)
