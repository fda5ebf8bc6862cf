"""The controller registry: four controllers, one argument apart, on the same in-process loop."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.params import SimConfig
from spgc_drone.cases import acceptance_cases
from spgc_drone.evaluation.registry import CONTROLLERS, make_controller
from spgc_drone.evaluation.se3 import desired_attitude, vee
from spgc_drone.harness import control_hold, run_closed_loop

EPS = np.full(3, 0.05)
CIRCLE = acceptance_cases()[0].reference


def test_old_evaluation_api_still_imports():
    from spgc_drone.evaluation import ablation_table, run_case, summary

    assert callable(run_case) and callable(summary) and callable(ablation_table)


def test_unknown_controller_names_the_choices():
    with pytest.raises(ValueError, match="se3"):
        make_controller("lqr", EPS, EPS, 1000.0)


@pytest.mark.parametrize("name", ["spgc", "spgc-no-barrier", "px4", "se3"])
def test_every_controller_flies_the_circle_start_without_losing_control(name):
    run = run_closed_loop(SimConfig(), make_controller(name, EPS, EPS, 1000.0), CIRCLE, 3.0, EPS, EPS)
    assert not run.diverged
    assert len(run.t) == 3000
    assert np.all(run.max_abs_e < 0.5), run.max_abs_e  # each tracks; only SP-PGC is held to eps below
    if name.startswith("spgc"):
        assert run.inside and run.violations == 0


def test_registry_holds_the_four_baselines_of_issue_8():
    assert {"spgc", "spgc-no-barrier", "px4", "se3"} <= set(CONTROLLERS)


def test_control_rate_hold_one_is_the_default_loop():
    a = run_closed_loop(SimConfig(), make_controller("spgc", EPS, EPS, 1000.0), CIRCLE, 1.0, EPS, EPS)
    b = run_closed_loop(SimConfig(), make_controller("spgc", EPS, EPS, 1000.0), CIRCLE, 1.0, EPS, EPS,
                        control_rate_hz=1000.0)
    assert np.array_equal(a.p, b.p)


def test_zero_order_hold_at_200_hz_differs_and_still_flies():
    ref = run_closed_loop(SimConfig(), make_controller("spgc", EPS, EPS, 1000.0), CIRCLE, 3.0, EPS, EPS)
    calls = []
    run = run_closed_loop(SimConfig(), make_controller("spgc", EPS, EPS, 200.0), CIRCLE, 3.0, EPS, EPS,
                          on_step=lambda t, *a: calls.append(t), control_rate_hz=200.0)
    assert len(calls) == 600 and len(run.t) == 3000
    assert not np.array_equal(run.p, ref.p) and not run.diverged


def test_control_rate_must_divide_the_physics_rate():
    assert control_hold(1000.0, 250.0) == 4
    with pytest.raises(ValueError, match="does not divide"):
        control_hold(1000.0, 300.0)
    with pytest.raises(ValueError, match="physics rate"):
        control_hold(1000.0, 2000.0)


vec = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=60, deadline=None)
@given(vec, vec, st.floats(-3.0, 3.0))
def test_se3_desired_rate_matches_finite_difference_of_desired_attitude(a, a_dot, yaw):
    """hat(W_d) = R_d' dR_d/dt along A(t) = A + t A_dot: central differences of R_d agree with W_d."""
    A = np.array([a[0], a[1], -15.0 + a[2]])  # thrust mostly up, as in flight
    R_d, W_d = desired_attitude(A, a_dot, yaw)
    h = 1e-6
    Rp, _ = desired_attitude(A + h * a_dot, a_dot, yaw)
    Rm, _ = desired_attitude(A - h * a_dot, a_dot, yaw)
    W_fd = vee(R_d.T @ (Rp - Rm) / (2 * h))
    assert np.allclose(R_d.T @ R_d, np.eye(3), atol=1e-12)
    assert np.allclose(R_d[:, 2], -A / np.linalg.norm(A))
    assert np.allclose(W_d, W_fd, atol=1e-6)
