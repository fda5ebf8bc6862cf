"""What an arm run shows: per-axis max error against eps, margin, RMS after the transient, torque figures."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spgc_drone.arm.runner import ArmRun

TRANSIENT_S = 2.0
"""RMS and 'max after' are taken over t > 2 s, after the initial transient (as the paper's figures judge it)."""


@dataclass(frozen=True)
class ArmMetrics:
    """Metrics on the TRUE tool tip (not the noisy measurement), over the whole run including t = 0."""

    max_abs_e: np.ndarray  # (2,)
    margin: float  # min over axes of eps_i - max |e_i| (signed, per the tighter side of each bound)
    held: bool  # -eps_lo < e < eps_hi at every sample and the run completed
    completed: bool
    finite: bool
    max_after: np.ndarray
    rms_after: np.ndarray
    tau_max: float  # max |tau| over the run (N m)
    dtau_rms: float  # RMS of the per-sample torque increment (chatter)
    first_violation: float | None
    lemma_l2_range: tuple[float, float]
    lemma_task_range: tuple[float, float]
    stop_reason: str

    def row(self, name: str) -> str:
        held = "held" if self.held else f"NOT held ({self.stop_reason})"
        return (f"{name:<30} {self.max_abs_e[0] * 1e3:9.2f} {self.max_abs_e[1] * 1e3:9.2f} "
                f"{self.margin * 1e3:+9.2f} {self.rms_after[0] * 1e3:7.2f} / {self.rms_after[1] * 1e3:<7.2f} "
                f"{self.max_after.max() * 1e3:8.2f} {self.tau_max:8.2f}  {held}")


HEADER = (f"{'case':<30} {'max|ex|mm':>9} {'max|ey|mm':>9} {'margin mm':>9} {'RMS x / y (t>2s) mm':>17} "
          f"{'max>2s mm':>8} {'max|tau|':>8}  result")


def _range(a: np.ndarray) -> tuple[float, float]:
    return (float(np.nanmin(a)), float(np.nanmax(a))) if a.size else (float("nan"), float("nan"))


def compute_metrics(run: ArmRun) -> ArmMetrics:
    e = run.e1
    finite = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(run.u)))
    eps_lo = np.asarray(run.case.gains.eps_lo, float)
    eps_hi = np.asarray(run.case.gains.eps_hi, float)
    ee = np.nan_to_num(e, nan=np.inf)
    max_abs = np.max(np.abs(ee), axis=0)
    margin = float(np.min(np.minimum(eps_hi - np.max(ee, axis=0), np.min(ee, axis=0) + eps_lo)))
    after = run.t > TRANSIENT_S
    if np.any(after):
        max_after = np.max(np.abs(ee[after]), axis=0)
        rms_after = np.sqrt(np.mean(ee[after] ** 2, axis=0))
    else:
        max_after = rms_after = np.full(2, np.nan)
    viol = np.flatnonzero(run.violation)
    completed = run.stopped_at is None
    u = np.nan_to_num(run.u, nan=np.inf)
    return ArmMetrics(
        max_abs_e=max_abs, margin=margin, held=bool(completed and viol.size == 0 and finite),
        completed=completed, finite=finite, max_after=max_after, rms_after=rms_after,
        tau_max=float(np.max(np.abs(u))), dtau_rms=float(np.sqrt(np.mean(np.diff(u, axis=0) ** 2)))
        if len(u) > 1 else 0.0,
        first_violation=float(run.t[viol[0]]) if viol.size else None,
        lemma_l2_range=_range(run.lemma_l2), lemma_task_range=_range(run.lemma_task),
        stop_reason=run.stop_reason if not completed else ("bound violated" if viol.size else "completed"),
    )


def lemma_summary(run: ArmRun, met: ArmMetrics) -> str:
    """Lemma 1 along the run with the plant's true g = J M^-1, and which quantity decides.

    The paper's sufficient condition is l = |I_n - gbar^+ g| < 1. The residual that enters the task-space
    dynamics is g xi, which evolves by (I_m - g gbar^+) per sample; its spectral radius rho is what predicts
    tracking (used here, for square and redundant arms alike). For n = m both matrices have the same
    eigenvalues, so the paper's l can exceed 1 while rho < 1; for n > m, I_n - gbar^+ g has an eigenvalue 1
    on the null space of g, so l < 1 is impossible whatever gbar.
    """
    n = run.u.shape[1]
    l_lo, l_hi = met.lemma_l2_range
    r_lo, r_hi = met.lemma_task_range
    paper = "holds" if l_hi < 1.0 else ("can never hold (n > m)" if n > 2 else "fails at times")
    verdict = "below 1 throughout" if r_hi < 1.0 else "reaches 1 or more (expect loss of tracking)"
    return (f"Lemma 1 with g = J M^-1: paper's l = |I_n - gbar^+ g|_2 in [{l_lo:.3f}, {l_hi:.3f}] ({paper}); "
            f"used rho(I_m - g gbar^+) in [{r_lo:.3f}, {r_hi:.3f}]: {verdict}")
