"""One call that runs an arm mission end to end (``spgc arm``, and ``spgc fly`` on kind: arm missions)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from spgc_drone.arm.case import ArmControllerKind, ArmMissionFile, load_arm_case
from spgc_drone.arm.metrics import ArmMetrics, compute_metrics, lemma_summary
from spgc_drone.arm.region import certify_region
from spgc_drone.arm.runner import ArmRun, build_reference, run_case


@dataclass
class ArmMissionResult:
    """What a run of an arm mission produced; ``run`` and ``metrics`` are None if it was refused."""

    mission: ArmMissionFile
    certified: bool
    certificate_text: str
    run: ArmRun | None = None
    metrics: ArmMetrics | None = None
    log_path: Path | None = None
    figures: tuple[Path, ...] = ()

    @property
    def ok(self) -> bool:
        return self.certified and self.metrics is not None and self.metrics.held


def run_arm_mission(path: str | Path, *, duration: float | None = None, seed: int | None = None,
                    log_dir: str | Path | None = "logs", plot_dir: str | Path | None = None,
                    say: Callable[[str], None] = print) -> ArmMissionResult:
    """Load, certify the working region (refuse if it fails), run, log to MCAP (unless log_dir is None), plot.

    Raises MissionError / ArmCaseError for a bad file.
    """
    mf = load_arm_case(path)
    case = mf.case
    if mf.world is None:
        text = "no world in the mission: the working region is not certified"
        certified = True
    else:
        cert = certify_region(build_reference(case), mf.world, case.gains.eps_lo, case.gains.eps_hi,
                              case.duration)
        text, certified = cert.message, cert.ok
    say(f"{mf.name}: {text}")
    result = ArmMissionResult(mf, certified, text)
    if not certified:
        say(f"{mf.name}: refused before the run")
        return result
    run = run_case(case, seed=mf.seed if seed is None else seed, duration=duration)
    met = compute_metrics(run)
    result.run, result.metrics = run, met
    if case.controller is ArmControllerKind.SPGC:
        say(f"{mf.name}: {lemma_summary(run, met)}")
    if log_dir is not None:
        from spgc_drone.arm.log import write_run_log

        result.log_path = write_run_log(run, mf, log_dir, met)
        say(f"{mf.name}: log {result.log_path}")
    if plot_dir is not None:
        from spgc_drone.arm.figures import plot_arm

        result.figures = tuple(plot_arm(plot_dir, mf.name, run.t, run.p, run.p_d, run.e1, case.gains.eps_lo,
                                        case.gains.eps_hi, mf.world))
        say(f"{mf.name}: figures {', '.join(str(f) for f in result.figures)}")
    return result
