"""The acceleration loop under the position law: commanded to realised acceleration, measured in-process with the
estimator, INDI, mixer, motors and rigid body in the loop (spgc_drone.evaluation.inner_loop)."""

import pytest

from spgc_drone.control.config import controller_preset
from spgc_drone.evaluation.inner_loop import phase_at, step_response


def test_fast_lateral_step_meets_the_bandwidth_goal():
    r = step_response(controller_preset("fast-loop"), "x")
    assert r.t10 < r.t50 < r.t90
    assert r.t90 <= 0.100
    assert r.overshoot <= 0.10


def test_fast_lateral_step_stays_stable_with_60_ms_motors():
    cfg = controller_preset("fast-loop")
    r = step_response(cfg, "x", motor_tau=0.06, window=1.2)
    assert r.t90 <= 0.150
    assert r.overshoot <= 0.35
    # settled: the mean delay is finite and close to the nominal one (an oscillating loop would not settle)
    assert r.mean_delay == pytest.approx(step_response(cfg, "x", window=1.2).mean_delay, abs=0.03)


def test_the_default_attitude_loop_is_the_slow_one():
    # The default's (and the paper preset's) INDI Kp 220, Kd 26: t90 about 184 ms, -76 deg at 2 Hz.
    r = step_response(controller_preset("default"), "x")
    assert 0.16 <= r.t90 <= 0.21
    gain, phase = phase_at(controller_preset("default"), 2.0)
    assert -85.0 <= phase <= -65.0
    _, phase_fast = phase_at(controller_preset("fast-loop"), 2.0)
    assert phase_fast > phase + 20.0


@pytest.mark.parametrize("preset", ["default", "fast-loop"])
def test_vertical_step_is_the_motor_lag(preset):
    r = step_response(controller_preset(preset), "z")
    assert r.t50 == pytest.approx(0.03 * 0.693, abs=0.006)  # tau ln 2 of the 30 ms motors
    assert r.overshoot <= 0.05
