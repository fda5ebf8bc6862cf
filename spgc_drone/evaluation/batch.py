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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sim.params import SimConfig
from spgc_drone.control.config import ControllerConfig
from spgc_drone.harness import DIVERGED_ERROR, control_hold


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
) -> list[BatchResult]:
    """Fly every case with SP-PGC ``config`` (default preset if None); results in case order."""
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
                part, _run_one_batch([cases[i] for i in part], config, control_rate_hz, chunk), strict=True
            ):
                results[i] = r
    return results  # type: ignore[return-value]


def _bounds(x: ArrayLike, what: str, i: int) -> np.ndarray:
    a = np.broadcast_to(np.asarray(x, float), (3,)).copy()
    if not np.all(a > 0):
        raise ValueError(f"case {i}: {what} must be positive per axis, got {a.tolist()}")
    return a


def _run_one_batch(
    cases: list[BatchCase], config: ControllerConfig | None, control_rate_hz: float | None, chunk: int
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
    ctrl = BatchSPGCQuadController(config, lo, hi, control_rate_hz or rate, n=n_cases)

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

BATCHABLE = {"spgc": "default", "spgc-no-barrier": "no-barrier", "spgc-paper": "paper"}
"""Campaign controller names that run_batch can fly (the SP-PGC presets), and their presets."""


def campaign_rows(spec, scs, controllers=None, batch_size: int = 256) -> list:
    """The campaign rows (evaluation.campaign.CaseRow) of scenarios ``scs``, as run_scenario would give them.

    SP-PGC controllers (BATCHABLE) are flown batched, grouped by control rate; any other controller is
    flown case by case through run_scenario. Every world is planned once here. Rows in case order.
    """
    from spgc_drone.control.config import controller_preset
    from spgc_drone.evaluation.campaign import CaseRow, _base, _empty, run_scenario, sim_config, world_of
    from spgc_drone.planning import Limits, PlanError, plan

    names = list(spec.controllers if controllers is None else controllers)
    index = {c: i for i, c in enumerate(spec.controllers)}
    batched = [c for c in names if c in BATCHABLE]
    scalar = [c for c in names if c not in BATCHABLE]
    rows: list = []
    flown = []  # (scenario, world, plan, duration)
    lim = spec.limits
    for sc in scs:
        if scalar:
            rows.extend(run_scenario(spec, sc, scalar))
        if not batched:
            continue
        world = world_of(spec, sc)
        eps = np.full(3, sc.eps)
        try:
            p = plan(
                world,
                spec.world.start,
                spec.world.goal,
                eps,
                eps,
                spec.d_q,
                Limits(lim.v_max, lim.a_max, lim.j_max),
            )
        except PlanError as exc:
            rows.extend(
                CaseRow(**_base(spec, sc, index[c], c), **_empty("refused", f"{exc.failure.value}: {exc}"))
                for c in batched
            )
            continue
        duration = p.duration if spec.duration is None else min(spec.duration, p.duration)
        flown.append((sc, world, p, duration))
    for c in batched:
        by_rate: dict[float, list] = {}
        for item in flown:
            by_rate.setdefault(float(item[0].control_rate_hz), []).append(item)
        for rate, items in by_rate.items():
            cases = [
                BatchCase(sim_config(spec, sc), p.reference, d, np.full(3, sc.eps), np.full(3, sc.eps), w)
                for sc, w, p, d in items
            ]
            results = run_batch(
                cases, controller_preset(BATCHABLE[c]), control_rate_hz=rate, batch_size=batch_size
            )
            for (sc, _, p, d), r in zip(items, results, strict=True):
                rows.append(
                    CaseRow(
                        **_base(spec, sc, index[c], c),
                        status="flown",
                        duration=float(d),
                        plan_duration=float(p.duration),
                        samples=r.samples,
                        max_e_x=float(r.max_abs_e[0]),
                        max_e_y=float(r.max_abs_e[1]),
                        max_e_z=float(r.max_abs_e[2]),
                        max_e=float(r.max_abs_e.max()),
                        rms_e=r.rms_norm,
                        margin=float(r.margin.min()),
                        violation_samples=r.violation_samples,
                        inside=r.inside,
                        collided=r.collided,
                        min_distance=r.min_distance,
                        diverged=r.diverged,
                        saturated=r.saturated,
                        message="",
                    )
                )
    return sorted(rows, key=lambda r: r.case)
