"""Campaign cases flown one at a time in-process, through spgc_drone.harness.run_closed_loop (full traces,
optional MCAP log per case): the case-by-case runner, and the fallback of the batched one."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from spgc_drone.evaluation.rows import CaseRow, Planned, case_id, case_row, figures_of_run, sim_config
from spgc_drone.evaluation.spec import CampaignSpec, Scenario


def run_planned(spec: CampaignSpec, sc: Scenario, names: list[str], planned: Planned,
                mcap_dir: str | None = None) -> list[CaseRow]:
    """Each named controller on a planned scenario through spgc_drone.harness.run_closed_loop."""
    plan = planned.plan
    assert plan is not None  # the callers (campaign, batch) turn a refused scenario (no plan) into rows themselves
    rows = []
    for c in names:
        try:
            run = _fly_one(spec, sc, c, planned, mcap_dir)
        except Exception as exc:  # a crash of one controller is a result, not the end of the campaign
            rows.append(case_row(spec, sc, c, "error", plan_duration=plan.duration,
                                 message=f"{type(exc).__name__}: {exc}"))
            continue
        rows.append(case_row(spec, sc, c, "flown", figures_of_run(run), planned.duration, plan.duration))
    return rows


def _fly_one(spec: CampaignSpec, sc: Scenario, controller: str, planned: Planned, mcap_dir: str | None):
    from spgc_drone.evaluation.registry import make_controller
    from spgc_drone.harness import flight_end_text, run_closed_loop

    assert planned.plan is not None  # see run_planned
    eps = np.full(3, sc.eps)
    ctrl = make_controller(controller, eps, eps, sc.control_rate_hz)
    cid = case_id(sc.index, controller)
    recorder, on_step = _recorder(mcap_dir, cid, spec, sc, planned.world) if mcap_dir else (None, None)
    try:
        run = run_closed_loop(sim_config(spec, sc), ctrl, planned.plan.reference, planned.duration, eps, eps,
                              world=planned.world, on_step=on_step, control_rate_hz=sc.control_rate_hz)
        if recorder is not None:
            recorder.event(float(run.t[-1]), "info", flight_end_text(run))
    finally:
        if recorder is not None:
            recorder.close()
    return run


def _recorder(mcap_dir: str, cid: str, spec: CampaignSpec, sc: Scenario, world):
    """An MCAP recorder for one case and the harness callback that writes the shared topics into it."""
    from spgc_drone.log.recorder import Recorder

    meta = {"campaign": spec.name, "case_id": cid, "scenario": asdict(sc), "campaign_text": spec.text}
    rec = Recorder.create(mcap_dir, cid, meta)
    rec.scene(0.0, world)
    eps = [sc.eps] * 3

    def on_step(t, meas, step, state):
        o = step.position
        rec.signal("/control/position", t, e1=[float(x) for x in o.e1], violation=bool(o.violation),
                   eps_lo=eps, eps_hi=eps)
        rec.signal("/truth", t, p=state.p.tolist(), v=state.v.tolist(), q=state.q.tolist(), w=state.w.tolist())
        rec.pose(t, state.p, state.q)

    return rec, on_step
