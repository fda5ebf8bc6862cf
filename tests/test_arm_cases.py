"""The arm cases end to end: shared SP-PGC core, bounds held, transient figures, pushes, noise, comparison.

Runs are shortened (a few simulated seconds at 1 kHz) to keep the suite fast; `spgc arm missions/arm_*.yaml`
runs the full ones and prints the closing table.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from spgc_drone.arm.case import Differentiation, SensingSpec, load_arm_case
from spgc_drone.arm.metrics import compute_metrics
from spgc_drone.arm.runner import build_controller, run_case
from spgc_drone.arm.studies import late_max_error, scaled_gbar, with_push, without_drift
from spgc_drone.control.position import SPGCController

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def case(name: str):
    return load_arm_case(MISSIONS / f"{name}.yaml").case


# Task 2 runs its full 20 s (its circle is the one nearest the reach limit as the tool wears); the others 4 s.
@pytest.mark.parametrize(("task", "duration"), [(1, 4.0), (2, None), (3, 4.0), (4, 4.0)])
def test_2dof_task_holds_bound_and_tracks_after_transient(task, duration):
    run = run_case(case(f"arm_task{task}"), duration=duration)
    met = compute_metrics(run)
    assert run.t[-1] == pytest.approx(duration or 20.0)
    assert met.completed and met.finite
    assert met.held, met.stop_reason
    assert np.all(met.max_abs_e < 0.3)
    assert met.margin > 0.1  # the max is the initial error (up to 0.183 m on Task 2)
    assert np.all(met.max_after < 0.02)
    assert np.all(met.rms_after < 0.01)
    assert met.tau_max < 100.0


def test_2dof_reach_of_1m_links_fails_as_the_preset_note_says():
    run = run_case(replace(case("arm_task2"), preset="vertical_2dof_1m"), duration=1.5)
    assert not compute_metrics(run).held


@pytest.mark.parametrize("load", ["0g", "960g"])
def test_3dof_weld_circle_within_two_millimetres(load):
    run = run_case(case(f"arm_weld_{load}"), duration=4.0)
    met = compute_metrics(run)
    assert met.held
    assert np.all(met.max_abs_e < 0.002)
    assert np.all(met.rms_after < 0.001)
    assert met.tau_max < 1.0


def test_runner_uses_the_shared_core_and_replays_exactly():
    c = case("arm_weld_480g")
    ctrl = build_controller(c)
    assert type(ctrl) is SPGCController
    run = run_case(c, duration=0.2)
    replay = build_controller(c)
    tau_prev = np.zeros(3)
    for k in range(len(run.t)):
        out = replay.update(run.p_meas[k], run.x2[k], run.x2dot_0[k], tau_prev, run.p_d[k], run.v_d[k],
                            run.a_d[k])
        assert np.allclose(out.u, run.u[k], rtol=0, atol=1e-12)
        tau_prev = out.u


def test_push_1nm_holds_and_2nm_breaks_with_paper_gbar_but_holds_with_half():
    base = case("arm_weld_960g")
    held = compute_metrics(run_case(with_push(base, 1.0, 2.0), duration=3.3))
    broke = compute_metrics(run_case(with_push(base, 2.0, 2.0), duration=3.3))
    half = compute_metrics(run_case(with_push(scaled_gbar(base, 0.5), 2.0, 2.0), duration=3.3))
    assert held.held and held.margin > 0.0
    assert not broke.held
    assert half.held and half.margin > 0.001


def test_noise_with_state_variable_filter_holds_without_torque_chatter():
    c = with_push(case("arm_weld_960g_noise_push2"), 2.0, 2.0)
    svf = compute_metrics(run_case(c, seed=3, duration=3.3))
    raw_case = replace(c, sensing=SensingSpec(position_noise=1e-4, differentiator=Differentiation.BACKWARD))
    raw = compute_metrics(run_case(raw_case, seed=3, duration=3.3))
    assert svf.held and svf.margin > 0.001
    assert svf.finite and svf.tau_max < 5.0
    assert svf.dtau_rms < 0.05  # N m per sample
    assert raw.dtau_rms > 10 * svf.dtau_rms  # raw differences make the torque chatter


def test_lemma1_redundant_arm_reports_task_space_radius():
    run = run_case(case("arm_weld_0g"), duration=0.5)
    assert np.all(run.lemma_l2 >= 1.0 - 1e-9)  # I_3 - gbar^+ g has an eigenvalue 1 (null space of g)
    assert np.all(run.lemma_task < 1.0)


def test_comparison_controller_is_hurt_by_the_drifting_tool():
    c = case("arm_task1_jtpd")
    drift = run_case(c, duration=6.0)
    fixed = run_case(without_drift(c), duration=6.0)
    spgc = run_case(case("arm_task1"), duration=6.0)
    assert late_max_error(fixed, 4.0) < 0.001
    assert late_max_error(drift, 4.0) > 0.008  # the nominal tool is wrong by ~1 cm after 5 s
    assert late_max_error(spgc, 4.0) < late_max_error(drift, 4.0)
    assert compute_metrics(spgc).held
