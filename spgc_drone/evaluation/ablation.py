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
    ctrl = SPGCQuadController(config, eps_lo, eps_hi, case.sim.rate_hz)
    return run_closed_loop(case.sim, ctrl, case.reference, case.duration, eps_lo, eps_hi)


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
            cells.append(cell(run_case(case, configs[name])))
            if progress:
                progress(case.name, name)
        lines.append(f"{case.name:<{width}}" + "".join(f"{c:>16}" for c in cells))
    return "\n".join(lines)
