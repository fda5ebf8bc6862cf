"""The controller takes its sample times from the timestamps: filters and INDI at any stream rate and jitter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.signal import butter, lfilter, lfilter_zi, lsim

from spgc_drone.control.config import controller_preset
from spgc_drone.control.filters import PREWARPED_TRAPEZOID_MAX, Butterworth2
from spgc_drone.control.quad import Reference, SPGCQuadController, VehicleMeasurement, sample_interval


@pytest.mark.parametrize("rate", [1000.0, 250.0, 100.0])
def test_at_a_steady_rate_it_is_the_bilinear_butterworth_designed_for_that_rate(rate):
    f = Butterworth2(25.0, 1000.0, 1)  # designed for 1 kHz, stepped at the stream's rate
    x = np.random.default_rng(1).normal(size=3000) + 2.0
    f.reset([x[0]])
    y = np.array([f.update([xi], 1.0 / rate)[0] for xi in x])
    b, a = butter(2, 25.0, fs=rate)  # scipy's bilinear with prewarping
    want, _ = lfilter(b, a, x, zi=lfilter_zi(b, a) * x[0])
    assert np.max(np.abs(y - want)) < 1e-10


@pytest.mark.parametrize("period", [0.004, 0.010])
def test_on_a_jittered_stream_it_follows_the_continuous_filter(period):
    rng = np.random.default_rng(2)
    dt = period + rng.uniform(-0.002, 0.002, 700)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    x = np.sin(2 * math.pi * 3.0 * t) + 0.5 * np.sin(2 * math.pi * 11.0 * t)
    f = Butterworth2(25.0, 1000.0, 1)
    f.reset([x[0]])
    y = np.array([x[0]] + [f.update([xi], d)[0] for xi, d in zip(x[1:], dt, strict=True)])
    w = 2 * math.pi * 25.0
    fine = np.arange(0.0, t[-1], 2e-4)  # the analog filter on the piecewise-linear input, finely sampled
    analog = ([[0.0, 1.0], [-w * w, -math.sqrt(2) * w]], [[0.0], [w * w]], [[1.0, 0.0]], [[0.0]])
    _, y_fine, _ = lsim(analog, np.interp(fine, t, x), fine, X0=[x[0], 0.0])
    want = np.interp(t, fine, y_fine)
    t, y, x = t[t < fine[-1]], y[t < fine[-1]], x[t < fine[-1]]
    want = want[: len(t)]
    # Designed for 1 kHz but stepped at 1 kHz on this stream, it would be a different filter altogether.
    g = Butterworth2(25.0, 1000.0, 1)
    g.reset([x[0]])
    wrong = np.array([x[0]] + [g.update([xi])[0] for xi in x[1:]])
    wrong = wrong[: len(t)]
    err, err_wrong = np.max(np.abs(y - want)[200:]), np.max(np.abs(wrong - want)[200:])
    assert err < 0.1 * err_wrong and err < (0.04 if period < 0.005 else 0.2)  # of a 1.5 amplitude
    assert np.max(np.abs(wrong - want)[200:]) > 5 * np.max(np.abs(y - want)[200:])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(1e-4, 0.5), min_size=1, max_size=40), st.floats(-20.0, 20.0))
def test_a_steady_signal_stays_steady_whatever_the_intervals(dts, level):
    f = Butterworth2(25.0, 1000.0, 2)
    f.reset([level, -level])
    for dt in dts:
        y = f.update([level, -level], dt)
    assert y[0] == pytest.approx(level, abs=1e-9) and y[1] == pytest.approx(-level, abs=1e-9)


# A stall: a gap beyond the prewarped trapezoid's reach at 25 Hz (15.3 ms). Shorter gaps are a stream's own
# rate, where the bilinear transform's sampled step response overshoots more the closer the cutoff is to Nyquist
# (17 % at 15 ms, a 66 Hz stream): 0.015 s gaps drawn here made this test fail at random.
STALL_GAP = 2.0 * PREWARPED_TRAPEZOID_MAX / (2.0 * math.pi * 25.0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(STALL_GAP * 1.001, 2.0), min_size=1, max_size=20))
@example(gaps=[STALL_GAP * 1.001] * 20)
def test_a_stalled_stream_settles_instead_of_ringing(gaps):
    f = Butterworth2(25.0, 1000.0, 1)
    f.reset([0.0])
    for gap in gaps:
        y = f.update([1.0], gap)[0]
        assert -1e-9 <= y <= 1.0 + 0.05  # no overshoot beyond the analog filter's 4 %, no sign flip
    assert f.update([1.0], 1.0)[0] == pytest.approx(1.0, abs=5e-3)


def test_sample_interval_comes_from_the_timestamps():
    assert sample_interval(1.004, 1.0, 1e-3) == 0.004
    assert sample_interval(1.0, None, 1e-3) == 1e-3  # the first sample
    assert sample_interval(1.0, 1.0, 1e-3) == 1e-3  # a repeated timestamp: the nominal period


def _stream(period: float, n: int, jitter: float, seed: int):
    rng = np.random.default_rng(seed)
    t = 10.0
    for _ in range(n):
        t += period + (rng.uniform(-jitter, jitter) if jitter else 0.0)
        t = round(t * 1e6) / 1e6
        s = math.sin(7.0 * t)
        yield VehicleMeasurement(
            t=t, p=(0.01 * s, -0.02 * s, -1.0 + 0.005 * s), v=(0.07 * math.cos(7 * t), 0.0, 0.0),
            q=(math.cos(0.05 * s), math.sin(0.05 * s), 0.0, 0.0), gyro=(0.3 * math.cos(7 * t), 0.1 * s, 0.0),
            accel=(0.2 * s, 0.0, -9.81 + 0.3 * s), rotor_speed=(680 + 20 * s, 680 - 20 * s, 675.0, 690.0),
        )


@pytest.mark.parametrize("preset", ["default", "paper", "no-barrier"])
def test_the_nominal_rate_no_longer_matters_once_samples_carry_timestamps(preset):
    cfg = controller_preset(preset)
    ref = Reference(p=(0.0, 0.0, -1.0), v=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0), j=(0.0, 0.0, 0.0))
    for period in (0.004, 0.010):
        told = SPGCQuadController(cfg, [0.05] * 3, [0.05] * 3, 1.0 / period)
        nominal_1k = SPGCQuadController(cfg, [0.05] * 3, [0.05] * 3, 1000.0)
        for m in _stream(period, 300, 0.0, 0):
            a, b = told.update(m, ref), nominal_1k.update(m, ref)
            assert np.allclose(a.attitude.tau, b.attitude.tau, rtol=1e-9, atol=1e-12)
            assert np.allclose(a.u_applied, b.u_applied, rtol=1e-9, atol=1e-12)
    # With jitter the increments see each actual interval: alpha_f matches the gyro's true derivative.
    c = SPGCQuadController(cfg, [0.05] * 3, [0.05] * 3, 1000.0)
    errs = []
    for m in _stream(0.004, 400, 0.002, 1):
        step = c.update(m, ref)
        errs.append(step.attitude.alpha_f[0] - (-2.1 * math.sin(7 * m.t)))
    assert np.max(np.abs(errs[100:])) < 0.25  # 2.1 rad/s^2 amplitude; 1 kHz differencing would give ~4x


def test_the_sampled_timeline_filled_block_by_block_is_the_reference_on_its_grid():
    from pathlib import Path

    from spgc_drone.companion.timeline import SampledTimeline
    from spgc_drone.mission import load_mission
    from spgc_drone.planning import plan_mission
    from spgc_drone.planning.whole_flight import plan_flight

    mission = load_mission(Path(__file__).resolve().parents[1] / "missions" / "hover.yaml")
    fp = plan_flight(plan_mission(mission), ground_z=0.0, hold_time=mission.duration_hold)
    sampled = SampledTimeline(fp.reference, 1000.0, fp.tube, fp.tracking_start, fp.tracking_end)
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(-0.5, fp.duration + 0.5, 400))  # jittered times, before and past the plan too
    grid = np.clip(np.round(t * 1000.0), 0, sampled._n - 1) / 1000.0
    want = fp.reference.evaluate(grid)
    for k in range(4):
        got = np.array([sampled.at(ti)[k] for ti in t])
        assert np.array_equal(got, want[k])
    inside = (t >= fp.tracking_start) & (t <= fp.tracking_end)
    k_grid = np.round((t[inside] - fp.tracking_start) * 1000.0) / 1000.0
    lo, hi = fp.tube(fp.tracking_start + k_grid)
    got = np.array([sampled.tube_at(ti) for ti in t[inside]])
    assert np.allclose(got[:, 0], lo, atol=1e-12) and np.allclose(got[:, 1], hi, atol=1e-12)
    assert all(sampled.tube_at(ti) is None for ti in t[t < fp.tracking_start - 0.01])


def test_the_px4_baseline_runs_its_loops_on_the_samples_clock_not_its_nominal_rate():
    from spgc_drone.control.config import NominalVehicle
    from spgc_drone.evaluation.baseline import PX4Baseline

    ref = Reference(p=(0.0, 0.0, -1.0), v=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0), j=(0.0, 0.0, 0.0))
    at_rest = VehicleMeasurement(t=10.0, p=ref.p, v=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0), gyro=(0.0, 0.0, 0.0),
                                 accel=(0.0, 0.0, -9.81), rotor_speed=(680.0,) * 4)
    for period in (0.004, 0.010):
        told = PX4Baseline(NominalVehicle(), [0.05] * 3, [0.05] * 3, 1.0 / period)
        nominal_1k = PX4Baseline(NominalVehicle(), [0.05] * 3, [0.05] * 3, 1000.0)
        samples = [at_rest, *_stream(period, 200, 0.0, 0)]  # from rest: the first interval integrates nothing
        for m in samples:
            a, b = told.update(m, ref), nominal_1k.update(m, ref)
            assert np.allclose(a.command.torque, b.command.torque, rtol=1e-9, atol=1e-12)
            assert a.command.thrust == pytest.approx(b.command.thrust, rel=1e-9, abs=1e-12)
