"""The arms on the drone's analysis: the barrier's cap derived from the arm's own inner loop (tau = t_s / (1 - rho))."""

from __future__ import annotations

from pathlib import Path

import pytest

from spgc_drone.arm.case import load_arm_case
from spgc_drone.arm.metrics import compute_metrics
from spgc_drone.arm.runner import arm_loop, build_controller, run_case
from spgc_drone.arm.studies import barrier_variant, scaled_gbar, with_push
from spgc_drone.control.loop import first_order_loop, phase_margin, stiffness_damping

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def case(name: str):
    return load_arm_case(MISSIONS / f"{name}.yaml").case


def test_arm_inner_loop_and_its_cap():
    heavy = arm_loop(barrier_variant(case("arm_weld_960g"), "loop-cap"))
    assert 0.99 < heavy.rho < 1.0
    assert 0.1 < heavy.tau < 0.25  # 100-250 ms: the slow task-space contraction of the paper's gbar
    # L1 0.1, L2 20 on that loop has under 30 deg at P = 1 already: no stiffness budget, the cap is P = I.
    G = first_order_loop(heavy.tau, 1000.0)
    assert phase_margin(*stiffness_damping(1.0, 0.1, 20.0, 0.0), G)[0] < 30.0
    assert heavy.P_max == 1.0
    light = arm_loop(barrier_variant(scaled_gbar(case("arm_weld_960g"), 0.5), "loop-cap"))
    assert light.tau < heavy.tau
    assert 10.0 < light.P_max < 200.0
    ctrl = build_controller(barrier_variant(scaled_gbar(case("arm_weld_960g"), 0.5), "loop-cap"))
    assert ctrl.gains.P_max == pytest.approx(light.P_max)


def test_loop_cap_holds_a_push_the_uncapped_barrier_breaks():
    base = case("arm_weld_960g")
    pushed = with_push(base, 1.125, 3.0)
    uncapped = compute_metrics(run_case(barrier_variant(pushed, "barrier"), duration=4.5))
    capped = compute_metrics(run_case(barrier_variant(pushed, "loop-cap"), duration=4.5))
    assert not uncapped.held
    assert capped.held
