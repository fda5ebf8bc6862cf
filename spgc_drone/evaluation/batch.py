"""Many short closed-loop cases at once: the in-process harness vectorised over the cases.

``run_batch(cases)`` flies each BatchCase as spgc_drone.harness.run_closed_loop would fly it alone (same
start trimmed on the reference, same measure -> control -> mix -> step timing, same divergence stop, same
sensor noise per seed) with SP-PGC, but steps every vehicle of a batch with one numpy call per operation
(sim.physics.batch, spgc_drone.control.batch). It keeps per-case summary figures (true errors from ground
truth) instead of traces: BatchResult mirrors harness.RunResult's properties and the campaign row's figures.

Cases are grouped by physics rate and split into batches of ``batch_size``; the controller configuration and
the control rate are shared by the whole call (one call per controller preset).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sim.params import SimConfig
from spgc_drone.control.config import ControllerConfig
from spgc_drone.harness import DIVERGED_ERROR, control_hold

BatchFactory = Callable[[np.ndarray, np.ndarray, float, int], object]
"""Builds a controller for n vehicles: (eps_lo (n, 3), eps_hi (n, 3), rate_hz, n) -> ``update(meas, ref)``
giving (n, k) ``torque``, ``thrust_norm``, ``violation``, ``saturated`` (BatchStep, evaluation.plugin.BatchCommand)."""


@dataclass(frozen=True)
class BatchCase:
    """One case: the true plant, a reference (``evaluate(t) -> (p, v, a, j)``), its duration and bounds."""

    sim: SimConfig
    reference: object
    duration: float
    eps_lo: ArrayLike
    eps_hi: ArrayLike
    world: object | None = None
    settle_from: float | None = None  # count the samples outside the bound from this time on (tail_outside)
    lost_error: float = DIVERGED_ERROR


@dataclass(frozen=True)
class BatchResult:
    """Summary of one case, from ground truth; the same figures as harness.RunResult and a campaign row."""

    samples: int
    max_abs_e: np.ndarray  # (3,) m
    rms_e: np.ndarray  # (3,) per-axis RMS, m
    rms_norm: float  # sqrt(mean |e|^2), the campaign row's rms_e
    margin: np.ndarray  # (3,) smallest distance of e to either bound (negative: broken)
    violation_samples: int  # samples with e outside the bound on some axis (ground truth)
    violations: int  # control samples the controller flagged (its measured e1 outside the bound)
    saturated: int
    collided: bool
    min_distance: float
    diverged: bool
    tail_outside: int = 0  # samples outside the bound at or after the case's settle_from

    @property
    def inside(self) -> bool:
        return bool(np.all(self.margin > 0)) and not self.diverged


def run_batch(
    cases: Sequence[BatchCase],
    config: ControllerConfig | None = None,
    control_rate_hz: float | None = None,
    batch_size: int = 256,
    chunk: int = 1000,
    controller: BatchFactory | None = None,
) -> list[BatchResult]:
    """Fly every case with SP-PGC ``config`` (default preset if None), or with the batched controller that
    ``controller(eps_lo (N, 3), eps_hi (N, 3), rate_hz, n)`` builds (e.g. a registry entry's build_batch);
    results in case order."""
    cases = list(cases)
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    by_rate: dict[float, list[int]] = {}
    for i, c in enumerate(cases):
        by_rate.setdefault(float(c.sim.rate_hz), []).append(i)
    results: list[BatchResult | None] = [None] * len(cases)
    for idx in by_rate.values():
        for b in range(0, len(idx), batch_size):
            part = idx[b : b + batch_size]
            for i, r in zip(
                part, _run_one_batch([cases[i] for i in part], config, control_rate_hz, chunk, controller),
                strict=True,
            ):
                results[i] = r
    return results  # type: ignore[return-value]


def _bounds(x: ArrayLike, what: str, i: int) -> np.ndarray:
    a = np.broadcast_to(np.asarray(x, float), (3,)).copy()
    if not np.all(a > 0):
        raise ValueError(f"case {i}: {what} must be positive per axis, got {a.tolist()}")
    return a


def _run_one_batch(
    cases: list[BatchCase],
    config: ControllerConfig | None,
    control_rate_hz: float | None,
    chunk: int,
    controller: BatchFactory | None = None,
) -> list[BatchResult]:
    from sim.physics.batch import BatchMixer, BatchQuadrotor
    from spgc_drone.control.batch import BatchReference, BatchSPGCQuadController
    from spgc_drone.control.config import default_config

    config = config or default_config()
    n_cases = len(cases)
    rate = cases[0].sim.rate_hz
    dt = 1.0 / rate
    hold = control_hold(rate, control_rate_hz)
    steps = np.array([int(round(c.duration * c.sim.rate_hz)) for c in cases])
    n_max = int(steps.max())
    lo = np.stack([_bounds(c.eps_lo, "eps_lo", i) for i, c in enumerate(cases)])
    hi = np.stack([_bounds(c.eps_hi, "eps_hi", i) for i, c in enumerate(cases)])
    times = np.arange(n_max) * dt  # the harness's sample times, sliced per chunk
    starts = np.stack([np.asarray(c.reference.evaluate(times[:1])[0], float)[0] for c in cases])
    quad = BatchQuadrotor([c.sim for c in cases], starts, worlds=[c.world for c in cases], on_ground=False)
    mixer = BatchMixer([c.sim for c in cases])
    if controller is None:
        ctrl = BatchSPGCQuadController(config, lo, hi, control_rate_hz or rate, n=n_cases)
    else:
        ctrl = controller(lo, hi, control_rate_hz or rate, n_cases)

    active = steps > 0
    diverged = np.zeros(n_cases, bool)
    samples = np.zeros(n_cases, int)
    max_abs = np.zeros((n_cases, 3))
    sum_sq = np.zeros((n_cases, 3))
    margin = np.full((n_cases, 3), math.inf)
    outside_count = np.zeros(n_cases, int)
    violations = np.zeros(n_cases, int)
    saturated = np.zeros(n_cases, int)
    tail_outside = np.zeros(n_cases, int)
    settle = np.array([math.inf if c.settle_from is None else float(c.settle_from) for c in cases])
    lost = np.array([float(c.lost_error) for c in cases])
    rotors = None
    ref = None
    with np.errstate(all="ignore"):  # frozen (diverged) vehicles may carry inf/NaN through the arrays
        for k in range(n_max):
            c = k % chunk
            if c == 0:
                t_chunk = times[k : k + chunk]
                evals = [c_.reference.evaluate(t_chunk) for c_ in cases]
                P, V, A, J = (np.stack([np.asarray(e[j], float) for e in evals]) for j in range(4))
            act = active & (k < steps)
            if not act.any():
                break
            pk = P[:, c]
            if hold == 1 or k % hold == 0:
                meas = quad.measure()
                ref = BatchReference(p=pk, v=V[:, c], a=A[:, c], j=J[:, c])
                st = ctrl.update(meas, ref)
                violations += st.violation & act
                saturated += st.saturated & act
                rotors = mixer.from_normalized(st.torque, st.thrust_norm)
            e = quad.position.T - pk
            ae = np.abs(e)
            a2 = act[:, None]
            samples += act
            max_abs = np.where(a2 & (ae > max_abs), ae, max_abs)
            sum_sq = np.where(a2, sum_sq + e * e, sum_sq)
            margin = np.where(a2, np.minimum(margin, np.minimum(hi - e, e + lo)), margin)
            out_k = act & np.any((e >= hi) | (e <= -lo), axis=1)
            outside_count += out_k
            tail_outside += out_k & (times[k] >= settle)
            err = ae.max(axis=1)
            div = act & ~(err <= lost)  # also catches NaN
            diverged |= div
            active &= ~div
            quad.step(rotors, act & ~div)
    quad.sync_monitors()
    md = quad.min_distance
    collided = quad.collided
    out = []
    for i in range(n_cases):
        s = max(int(samples[i]), 1)
        ms = sum_sq[i] / s
        out.append(
            BatchResult(
                samples=int(samples[i]),
                max_abs_e=max_abs[i].copy(),
                rms_e=np.sqrt(ms),
                rms_norm=float(np.sqrt(ms.sum())),
                margin=margin[i].copy(),
                violation_samples=int(outside_count[i]),
                violations=int(violations[i]),
                saturated=int(saturated[i]),
                collided=bool(collided[i]),
                min_distance=float(md[i]),
                diverged=bool(diverged[i]),
                tail_outside=int(tail_outside[i]),
            )
        )
    return out


# -- campaigns ---------------------------------------------------------------------------------------------

def figures_of_batch(r: BatchResult):
    """The campaign row's figures (evaluation.rows.Figures) of one batched case."""
    from spgc_drone.evaluation.rows import Figures

    return Figures(samples=r.samples, max_abs_e=tuple(float(x) for x in r.max_abs_e), rms_e=r.rms_norm,
                   margin=float(r.margin.min()), violation_samples=r.violation_samples, inside=r.inside,
                   collided=r.collided, min_distance=r.min_distance, diverged=r.diverged, saturated=r.saturated)


def campaign_rows(spec, scs, controllers=None, batch_size: int = 256) -> list:
    """The campaign rows (evaluation.rows.CaseRow) of scenarios ``scs`` for ``controllers`` (default: all of
    the campaign's), as run_scenario would give them, in case order.

    Controllers with a batched form (registry.batchable) are flown batched, grouped by controller and
    control rate; any other is flown case by case through run_scenario. Every world is planned once here.
    """
    from spgc_drone.evaluation.registry import batchable

    names = list(spec.controllers if controllers is None else controllers)
    return scenario_rows(spec, [(sc, tuple(names)) for sc in scs], batch_size,
                         batched=lambda c: batchable(c))


def scenario_rows(spec, items, batch_size: int = 256, batched=None) -> list:
    """Rows of ``items`` [(scenario, controllers still to fly)]: batched where ``batched(name)`` (default:
    registry.batchable), else case by case; each world planned once. Rows in case order."""
    from spgc_drone.evaluation.registry import batchable
    from spgc_drone.evaluation.rows import case_row, plan_scenario
    from spgc_drone.evaluation.single import run_planned

    batched = batched or batchable
    rows: list = []
    groups: dict[tuple[str, float], list] = {}  # (controller, control rate) -> [(scenario, planned)]
    for sc, names in items:
        planned = plan_scenario(spec, sc)
        if planned.plan is None:
            rows.extend(case_row(spec, sc, c, "refused", message=planned.refusal) for c in names)
            continue
        scalar = [c for c in names if not batched(c)]
        if scalar:
            rows.extend(run_planned(spec, sc, scalar, planned))
        for c in names:
            if batched(c):
                groups.setdefault((c, float(sc.control_rate_hz)), []).append((sc, planned))
    for (c, rate), group in groups.items():
        rows.extend(_fly_group(spec, c, rate, group, batch_size))
    return sorted(rows, key=lambda r: r.case)


def _fly_group(spec, controller: str, rate: float, group: list, batch_size: int) -> list:
    """One controller at one control rate on many planned scenarios: run_batch, then a row each."""
    from spgc_drone.evaluation.registry import make_batch_controller
    from spgc_drone.evaluation.rows import case_row, sim_config

    cases = [BatchCase(sim_config(spec, sc), pl.plan.reference, pl.duration, np.full(3, sc.eps),
                       np.full(3, sc.eps), pl.world) for sc, pl in group]

    def build(lo, hi, rate_hz, n):
        return make_batch_controller(controller, lo, hi, rate_hz, n)

    try:
        results = run_batch(cases, control_rate_hz=rate, batch_size=batch_size, controller=build)
    except Exception as exc:  # as case by case: a controller's crash is a result, not the end of the campaign
        msg = f"{type(exc).__name__}: {exc}"
        return [case_row(spec, sc, controller, "error", plan_duration=pl.plan.duration, message=msg)
                for sc, pl in group]
    return [case_row(spec, sc, controller, "flown", figures_of_batch(r), pl.duration, pl.plan.duration)
            for (sc, pl), r in zip(group, results, strict=True)]
