"""Studies over arm cases: the largest push a gain set holds, and variants of a case (no drift, ...)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sim.arm.params import ToolParams, TorquePush
from spgc_drone.arm.case import ArmCase
from spgc_drone.arm.metrics import ArmMetrics, compute_metrics
from spgc_drone.arm.runner import run_case


def scaled_gbar(case: ArmCase, factor: float) -> ArmCase:
    """The case with gbar multiplied by ``factor`` (the prototype's smallest change for the push: 0.5)."""
    g = case.gains
    gbar = tuple(tuple(factor * v for v in row) for row in g.gbar)
    return replace(case, gains=replace(g, gbar=gbar))


def barrier_variant(case: ArmCase, variant: str) -> ArmCase:
    """The case's gains with the paper's uncapped barrier ("barrier"), the loop-derived cap ("loop-cap", a
    30 deg phase margin) or P = I ("no-barrier")."""
    g = case.gains
    if variant == "barrier":
        return replace(case, gains=replace(g, barrier=True, cap_margin_deg=None))
    if variant == "loop-cap":
        return replace(case, gains=replace(g, barrier=True, cap_margin_deg=30.0))
    if variant == "no-barrier":
        return replace(case, gains=replace(g, barrier=False, cap_margin_deg=None))
    raise ValueError(f"unknown barrier variant {variant!r}; expected barrier, loop-cap or no-barrier")


def without_drift(case: ArmCase) -> ArmCase:
    """The case with the tool frozen at its initial length and grasp angle."""
    return replace(case, tool=ToolParams(case.tool.length0, case.tool.angle0, 0.0, 0.0))


def with_push(case: ArmCase, torque_joint1: float, t_start: float, duration: float = 0.3) -> ArmCase:
    n = len(case.gains.gbar[0])
    torque = (torque_joint1,) + (0.0,) * (n - 1)
    return replace(case, pushes=(TorquePush(t_start, duration, torque),))


@dataclass(frozen=True)
class PushLimit:
    """Largest push magnitude (N m on joint 1) that held the bound, and the smallest that broke it."""

    held: float
    broke: float | None
    trials: tuple[tuple[float, ArmMetrics], ...]


def push_limit(case: ArmCase, t_push: float = 3.0, duration: float = 0.3, settle: float = 1.2,
               lo: float = 0.0, hi: float = 4.0, resolution: float = 0.125, seed: int = 0) -> PushLimit:
    """Bisect the push magnitude on joint 1 between lo (assumed held) and hi, to ``resolution`` N m.

    The push starts at t_push (after the transient) and the run ends ``settle`` s after it; the largest held
    magnitude is reported. Pushes are applied in the positive joint direction only.
    """
    trials: list[tuple[float, ArmMetrics]] = []
    end = t_push + duration + settle

    def holds(mag: float) -> bool:
        met = compute_metrics(run_case(with_push(case, mag, t_push, duration), seed=seed, duration=end))
        trials.append((mag, met))
        return met.held

    if holds(hi):
        return PushLimit(hi, None, tuple(trials))
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if holds(mid):
            lo = mid
        else:
            hi = mid
    return PushLimit(lo, hi, tuple(sorted(trials, key=lambda x: x[0])))


def late_max_error(run, t_from: float) -> float:
    """max |e1| over t >= t_from (both axes), NaN if the run ended before."""
    sel = run.t >= t_from
    return float(np.max(np.abs(run.e1[sel]))) if np.any(sel) else float("nan")
