"""The SP-PGC law (16)-(22) on its own: z_dot, the Lyapunov decrease (33), the guard and the validation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.control.position import (
    GainError,
    SPGCController,
    SPGCGainsND,
    lemma1_contraction,
    lemma1_report,
)


def gains(m=3, n=3, **kw):
    base = dict(
        gbar=np.eye(m, n) / 1.5,
        L1=np.full(m, 0.25),
        L2=np.full(m, 8.0),
        eps_lo=np.full(m, 0.05),
        eps_hi=np.full(m, 0.04),
    )
    base.update(kw)
    return SPGCGainsND(**base)


def test_z_dot_matches_finite_differences_along_a_trajectory():
    """z_dot is derived analytically; check it against d/dt of z along a smooth x1(t), p_d(t)."""
    ctrl = SPGCController(gains(K1=np.array([0.5, 1.0, 0.0])))

    def signals(t):
        x1 = np.array([0.02 * np.sin(3 * t), -0.015 * np.cos(2 * t), 0.01 * t]) + np.array([1.0, 2.0, 3.0])
        x2 = np.array([0.06 * np.cos(3 * t), 0.03 * np.sin(2 * t), 0.01])
        pd = np.array([1.0 + 0.1 * t**2, 2.0, 3.0 + 0.01 * np.sin(t)])
        vd = np.array([0.2 * t, 0.0, 0.01 * np.cos(t)])
        ad = np.array([0.2, 0.0, -0.01 * np.sin(t)])
        return x1, x2, pd, vd, ad

    zero = np.zeros(3)
    for t in (0.1, 0.4, 0.9):
        h = 1e-6
        z_plus = ctrl.update(*signals(t + h)[:2], zero, zero, *signals(t + h)[2:]).z
        z_minus = ctrl.update(*signals(t - h)[:2], zero, zero, *signals(t - h)[2:]).z
        out = ctrl.update(*signals(t)[:2], zero, zero, *signals(t)[2:])
        np.testing.assert_allclose(out.z_dot, (z_plus - z_minus) / (2 * h), rtol=1e-5, atol=1e-7)


frac = st.floats(min_value=-0.95, max_value=0.95)
vec = st.floats(min_value=-2.0, max_value=2.0)


@settings(max_examples=200, deadline=None)
@given(st.lists(frac, min_size=3, max_size=3), st.lists(vec, min_size=12, max_size=12))
def test_lyapunov_derivative_is_eq_33_without_estimation_error(fracs, values):
    """With xi = 0 in (11b), V_dot = -e1'L1e1 - e1'P K1 e1 - e2'L2e2 exactly (the proof of Theorem 1)."""
    g = gains(K1=np.array([0.3, 0.0, 1.2]))
    ctrl = SPGCController(g)
    lo, hi = g.eps_lo, g.eps_hi
    e1 = np.array([f * (hi[i] if f >= 0 else lo[i]) for i, f in enumerate(fracs)])
    v = np.array(values)
    pd, vd, ad = v[0:3], v[3:6], v[6:9]
    x2 = vd + v[9:12]
    x2dot_0 = np.array([0.3, -0.2, 0.1])
    out = ctrl.update(pd + e1, x2, x2dot_0, np.zeros(3), pd, vd, ad)
    x2_dot = x2dot_0 + np.asarray(g.gbar) @ out.du  # incremental system (11b) with xi = 0
    e1_dot = x2 - vd
    e2_dot = x2_dot - out.z_dot
    V_dot = e1 @ (out.P * e1_dot) + out.e2 @ e2_dot
    expected = -e1 @ (g.L1 * e1) - e1 @ (out.P * g.K1 * e1) - out.e2 @ (g.L2 * out.e2)
    assert V_dot == pytest.approx(expected, rel=1e-7, abs=1e-9)
    assert V_dot <= 1e-12


def test_same_class_serves_a_redundant_2x3_plant():
    gbar = np.array([[120.0, 0.0, 0.0], [0.0, 120.0, 80.0]])
    ctrl = SPGCController(gains(2, 3, gbar=gbar, L1=np.full(2, 0.1), L2=np.full(2, 20.0)))
    out = ctrl.update([0.885, 0.0], [0.0, 0.0], [0.0, 0.0], np.zeros(3), [0.88, 0.0], [0, 0], [0, 0])
    assert out.u.shape == (3,) and out.e1.shape == (2,)
    np.testing.assert_allclose(gbar @ out.du, -(out.P * out.e1) - 20.0 * out.e2, rtol=1e-9)


@pytest.mark.parametrize("e", [0.05, 0.2, -0.05, -3.0, 1e6])
def test_outside_the_bound_is_flagged_and_finite(e):
    ctrl = SPGCController(gains())
    out = ctrl.update([e, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    assert out.violation
    assert out.margin[0] <= 0
    for name in ("u", "du", "e2", "z", "z_dot", "P"):
        assert np.all(np.isfinite(getattr(out, name))), name


def test_inside_the_bound_is_not_flagged():
    ctrl = SPGCController(gains())
    out = ctrl.update([0.039, -0.049, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    assert not out.violation and np.all(out.margin > 0)


def test_barrier_off_is_the_plain_incremental_law():
    ctrl = SPGCController(gains(barrier=False))
    out = ctrl.update([0.03, 0, 0], [0.1, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    np.testing.assert_allclose(out.P, 1.0)
    # z = -L1 e1; e2 = x2 - z; du = gbar^+ (z_dot - L2 e2 - e1)
    z = -0.25 * 0.03
    zd = -0.25 * 0.1
    e2 = 0.1 - z
    assert out.du[0] == pytest.approx(1.5 * (zd - 8.0 * e2 - 0.03))


def test_cap_freezes_P_beyond_the_cap_error():
    ctrl = SPGCController(gains(P_max=5.0))
    near = ctrl.update([0.039, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    assert near.P[0] == 5.0
    small = ctrl.update([0.005, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    assert 1.0 < small.P[0] < 5.0


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(L2=np.array([8.0, 1.0, 8.0])), "Theorem 1 needs L2 - I > 0"),
        (dict(eps_lo=np.array([0.05, 0.0, 0.05])), "bounds must be positive"),
        (dict(eps_hi=np.array([0.05, -0.1, 0.05])), "bounds must be positive"),
        (dict(gbar=np.diag([1.0, 1.0, 0.0])), "not of full rank"),
        (dict(L1=np.array([0.25, -1.0, 0.25])), "L1"),
    ],
)
def test_bad_gains_are_refused_with_the_reason(kw, message):
    with pytest.raises(GainError, match=message):
        SPGCController(gains(**kw))


def test_lemma1_for_the_drone_matches_the_worked_values():
    g_nom = np.eye(3) / 1.5
    assert lemma1_contraction(g_nom, np.eye(3) / 1.05) == pytest.approx(0.4286, abs=1e-3)
    assert lemma1_contraction(g_nom, np.eye(3) / 1.5) == pytest.approx(0.0, abs=1e-12)
    assert lemma1_contraction(6.5 * np.eye(3), np.eye(3) / 1.5) == pytest.approx(0.8974, abs=1e-3)
    assert lemma1_report(g_nom, np.eye(3) / 1.95).holds


def test_lemma1_reports_the_null_space_of_a_redundant_arm():
    gbar = np.array([[120.0, 0.0, 0.0], [0.0, 120.0, 80.0]])
    report = lemma1_report(gbar, gbar * 0.9)
    assert report.l == pytest.approx(1.0, abs=1e-9)  # the null-space eigenvalue, always there for n > m
    assert report.l_task == pytest.approx(0.1, abs=1e-9)
    assert report.holds
    assert "task-space" in report.message()
