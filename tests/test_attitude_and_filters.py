"""Attitude target, its feed-forward rates, INDI, the filters and the differentiators."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.control.attitude import QuadAllocation, thrust_vector_to_attitude
from spgc_drone.control.config import NominalVehicle
from spgc_drone.control.differentiators import BackwardDifference, LevantDifferentiator, StateVariableFilter
from spgc_drone.control.estimator import IncrementalEstimator
from spgc_drone.control.filters import Butterworth2
from spgc_drone.control.rotation import quat_conj, quat_mul, quat_to_rot, rot_to_quat, yaw_of

unit = st.floats(min_value=-1.0, max_value=1.0)


@settings(max_examples=200, deadline=None)
@given(st.lists(unit, min_size=4, max_size=4).filter(lambda q: sum(x * x for x in q) > 0.01))
def test_quaternion_and_rotation_round_trip(q):
    n = math.sqrt(sum(x * x for x in q))
    q = [x / n for x in q]
    back = np.array(rot_to_quat(quat_to_rot(q)))
    # q and -q are the same rotation; compare up to that sign.
    assert min(np.max(np.abs(back - q)), np.max(np.abs(back + q))) < 1e-9
    R = np.array(quat_to_rot(q))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(quat_mul(q, quat_conj(q)), [1, 0, 0, 0], atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(unit, unit, st.floats(min_value=-20.0, max_value=-2.0), st.floats(min_value=-3.0, max_value=3.0))
def test_attitude_target_points_thrust_along_u_with_the_heading(ux, uy, uz, yaw):
    u = (3 * ux, 3 * uy, uz)
    q, _ = thrust_vector_to_attitude(u, yaw)
    R = np.array(quat_to_rot(q))
    thrust_dir = -R[:, 2]
    np.testing.assert_allclose(thrust_dir, np.array(u) / np.linalg.norm(u), atol=1e-9)
    # The body x axis is the heading projected on the plane orthogonal to the thrust: y_b is orthogonal to it.
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    assert abs(R[:, 1] @ heading) < 1e-9
    assert R[:, 0] @ heading > 0
    if abs(ux) < 1e-3 and abs(uy) < 1e-3:
        assert abs(math.remainder(yaw_of(q) - yaw, 2 * math.pi)) < 1e-6


def test_feed_forward_rates_match_finite_differences_of_the_target():
    """omega_ff is d/dt of the attitude target for a moving u: R^T R_dot = [omega]x (p, q only)."""

    def u_of(t):
        return np.array([2.0 * math.sin(1.3 * t), -1.5 * math.cos(0.7 * t), -14.0 + math.sin(t)])

    def u_dot(t):
        return np.array([2.6 * math.cos(1.3 * t), 1.05 * math.sin(0.7 * t), math.cos(t)])

    for t in (0.2, 1.1, 2.5):
        h = 1e-6
        q0, w = thrust_vector_to_attitude(u_of(t), 0.0, u_dot(t))
        qp, _ = thrust_vector_to_attitude(u_of(t + h), 0.0)
        qm, _ = thrust_vector_to_attitude(u_of(t - h), 0.0)
        R = np.array(quat_to_rot(q0))
        Rdot = (np.array(quat_to_rot(qp)) - np.array(quat_to_rot(qm))) / (2 * h)
        W = R.T @ Rdot
        z_b_dot = Rdot[:, 2]
        # The thrust axis turns with exactly (p, q); yaw rate is left to the heading loop.
        np.testing.assert_allclose(W[2, 1], w[0], atol=1e-5)  # p = W[2,1]
        np.testing.assert_allclose(W[0, 2], w[1], atol=1e-5)  # q = W[0,2]
        np.testing.assert_allclose(z_b_dot, R @ np.array([w[1], -w[0], 0.0]), atol=1e-5)


def test_allocation_normalisation_round_trip():
    alloc = QuadAllocation(NominalVehicle())
    T = [3.0, 4.0, 3.5, 4.2]
    tau, thrust = alloc.wrench(T)
    (r, p, y), tn = alloc.normalise(tau, thrust)
    assert tn == pytest.approx(thrust / (4 * 8.0))
    assert r == pytest.approx(tau[0] / alloc.torque_scale[0])
    assert y == pytest.approx(tau[2] / (2 * 0.016 * 8.0))


def test_butterworth_has_unit_dc_gain_and_minus_3db_at_cutoff():
    f = Butterworth2(25.0, 1000.0, 1)
    f.reset([2.0])
    assert f.update([2.0])[0] == pytest.approx(2.0)
    f = Butterworth2(25.0, 1000.0, 1)
    t = np.arange(4000) / 1000.0
    y = np.array([f.update([math.sin(2 * math.pi * 25.0 * tk)])[0] for tk in t])
    amp = np.max(np.abs(y[2000:]))
    assert amp == pytest.approx(1 / math.sqrt(2), rel=0.02)


def test_estimator_filters_both_signals_alike():
    est = IncrementalEstimator(3, 3, 1000.0, 25.0)
    a = [0.0, 0.0, 1.0]
    for _ in range(5):
        x0, u0 = est.update(a, a)
    assert x0 == pytest.approx(u0)


@pytest.mark.parametrize("diff", [BackwardDifference(), LevantDifferentiator(lipschitz=50.0),
                                  StateVariableFilter(cutoff_hz=15.0)], ids=["backward", "levant", "svf"])
def test_differentiators_recover_the_derivatives_of_a_smooth_signal(diff):
    dt = 1e-3
    t = np.arange(0, 4.0, dt)
    x = np.sin(2 * t)
    out = [diff.update([xi], dt) for xi in x]
    xd = np.array([o[1][0] for o in out])
    xdd = np.array([o[2][0] for o in out])
    late = t > 2.0
    # The state-variable filter lags by about 3 / w_c; compare it with its delayed truth.
    lag = 3.0 / (2 * math.pi * 15.0) if isinstance(diff, StateVariableFilter) else 0.0
    assert np.max(np.abs(xd[late] - 2 * np.cos(2 * (t[late] - lag)))) < 0.12
    assert np.max(np.abs(xdd[late] + 4 * np.sin(2 * (t[late] - lag)))) < 0.6


def test_levant_and_svf_are_far_less_noise_sensitive_than_raw_differences():
    rng = np.random.default_rng(0)
    dt = 1e-3
    t = np.arange(0, 3.0, dt)
    x = np.sin(2 * t) + rng.normal(0, 1e-4, t.size)
    errors = {}
    for name, d in (("raw", BackwardDifference()), ("levant", LevantDifferentiator(20.0)),
                    ("svf", StateVariableFilter(10.0))):
        out = [d.update([xi], dt) for xi in x]
        xdd = np.array([o[2][0] for o in out])[t > 1.5]
        errors[name] = float(np.std(xdd + 4 * np.sin(2 * t[t > 1.5])))
    assert errors["levant"] < errors["raw"] / 10
    assert errors["svf"] < errors["raw"] / 10
