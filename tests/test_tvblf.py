"""The time-varying barrier (control/tvblf.py): its derivative terms, its properties, and that a constant bound
flies today's law bit for bit."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.params import SimConfig
from spgc_drone.control import blf, tvblf
from spgc_drone.control.config import controller_preset
from spgc_drone.control.position import law_terms
from spgc_drone.control.quad import SPGCQuadController
from spgc_drone.geometry import ARRAY
from spgc_drone.harness import run_closed_loop
from spgc_drone.planning.circle import CircleReference

H = 1e-6


def _fd(f, x, h=H):
    return (f(x + h) - f(x - h)) / (2 * h)


CASES = [(0.01, 0.05, 0.04), (-0.03, 0.05, 0.04), (0.2, 0.3, 0.5), (-0.07, 0.08, 0.12), (0.0371, 0.04, 0.06)]


@pytest.mark.parametrize("e,lo,hi", CASES)
def test_partials_of_V1_and_P_match_finite_differences(e, lo, hi):
    dlo, dhi = tvblf.blf_partials(e, lo, hi)
    assert dlo == pytest.approx(_fd(lambda x: blf.blf_value(e, x, hi), lo), rel=1e-6)
    assert dhi == pytest.approx(_fd(lambda x: blf.blf_value(e, lo, x), hi), rel=1e-6)
    P_lo, P_hi = tvblf.gain_partials(e, lo, hi)
    assert P_lo == pytest.approx(_fd(lambda x: blf.barrier_gain(e, x, hi), lo), rel=1e-6, abs=1e-6)
    assert P_hi == pytest.approx(_fd(lambda x: blf.barrier_gain(e, lo, x), hi), rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("e,lo,hi", CASES)
def test_theta_coefficients_and_their_partials_match_finite_differences(e, lo, hi):
    A, B, A_e, A_lo, A_hi, B_e, B_lo, B_hi = tvblf.theta_coefficients(e, lo, hi)
    # Theta's coefficients are V1's bound partials over e P: that is what makes V1_dot = e P (e_dot + Theta)
    dlo, dhi = tvblf.blf_partials(e, lo, hi)
    P = blf.barrier_gain(e, lo, hi)
    if e != 0.0:
        assert e * P * A == pytest.approx(dlo, rel=1e-12)
        assert e * P * B == pytest.approx(dhi, rel=1e-12)

    def coef(k):
        return lambda e_, lo_, hi_: tvblf.theta_coefficients(e_, lo_, hi_)[k]

    for k, (d_e, d_lo, d_hi) in ((0, (A_e, A_lo, A_hi)), (1, (B_e, B_lo, B_hi))):
        c = coef(k)
        assert d_e == pytest.approx(_fd(lambda x, c=c: c(x, lo, hi), e), rel=1e-6, abs=1e-8)
        assert d_lo == pytest.approx(_fd(lambda x, c=c: c(e, x, hi), lo), rel=1e-6, abs=1e-8)
        assert d_hi == pytest.approx(_fd(lambda x, c=c: c(e, lo, x), hi), rel=1e-6, abs=1e-8)


def _trajectory(t):
    """A smooth error, reference and moving bound (both sides, at different rates)."""
    lo = 0.10 + 0.03 * math.sin(2 * t)
    hi = 0.12 + 0.04 * math.cos(3 * t)
    bound = (lo, hi, 0.06 * math.cos(2 * t), -0.12 * math.sin(3 * t), -0.12 * math.sin(2 * t),
             -0.36 * math.cos(3 * t))
    pd, vd, ad = math.sin(t), math.cos(t), -math.sin(t)
    x1, x2 = pd + 0.06 * math.sin(5 * t), vd + 0.3 * math.cos(5 * t)
    return x1, x2, pd, vd, ad, bound


@pytest.mark.parametrize("t", [0.3, 1.1, 2.0, 2.9])
def test_V1_dot_along_a_moving_bound_is_e_P_times_e_dot_plus_theta(t):
    def V(s):
        x1, _, pd, _, _, b = _trajectory(s)
        return blf.blf_value(x1 - pd, b[0], b[1])

    x1, x2, pd, vd, _, b = _trajectory(t)
    e = x1 - pd
    want = e * blf.barrier_gain(e, b[0], b[1]) * ((x2 - vd) + tvblf.theta(e, b[0], b[1], b[2], b[3]))
    assert _fd(V, t) == pytest.approx(want, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("t", [0.3, 1.1, 2.0, 2.9])
def test_theta_terms_time_derivative_matches_finite_differences(t):
    def th(s, e):
        b = _trajectory(s)[5]
        return tvblf.theta(e, b[0], b[1], b[2], b[3])

    x1, x2, pd, vd, _, b = _trajectory(t)
    e = x1 - pd
    value, th_e, th_t = tvblf.theta_terms(e, *b)
    assert value == pytest.approx(th(t, e), rel=1e-14)
    assert th_t == pytest.approx(_fd(lambda s: th(s, e), t), rel=1e-6, abs=1e-12)
    assert th_e == pytest.approx(_fd(lambda x: th(t, x), e), rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("K1,P_max", [(0.0, None), (5.75, None), (5.75, 44.8), (0.0, 1.05)])
@pytest.mark.parametrize("t", [0.3, 1.1, 2.0, 2.9])
def test_z_dot_is_the_total_derivative_of_z_with_the_bound_moving(K1, P_max, t):
    """z_dot of the time-varying law against d/dt of its z, uncapped and capped (P_max 1.05 caps most samples)."""
    def z_of(s):
        x1, x2, pd, vd, ad, b = _trajectory(s)
        return tvblf.law_terms_tv(x1 - pd, x2, vd, ad, 0.0, *b, 0.25, K1, 8.0, True, P_max)

    out = z_of(t)
    assert out[2] == pytest.approx(_fd(lambda s: z_of(s)[1], t), rel=1e-6, abs=1e-9)


bounds_st = st.floats(0.02, 2.0)
rates_st = st.floats(-0.5, 0.5)


@settings(max_examples=200, deadline=None)
@given(r=st.floats(-0.99, 0.99), lo=bounds_st, hi=bounds_st, lod=rates_st, hid=rates_st,
       scale=st.floats(0.1, 10.0))
def test_theta_is_finite_inside_zero_at_the_centre_and_depends_on_the_error_ratio_only(r, lo, hi, lod, hid, scale):
    e = r * (hi if r > 0 else lo)
    th = tvblf.theta(e, lo, hi, lod, hid)
    assert math.isfinite(th)
    assert tvblf.theta(0.0, lo, hi, lod, hid) == 0.0
    # V1 depends on e / eps only: scaling error and bounds together leaves Theta (a velocity) unchanged
    assert tvblf.theta(scale * e, scale * lo, scale * hi, lod, hid) == pytest.approx(th, rel=1e-9, abs=1e-15)
    # |Theta| <= |lo_dot| (hi - e)/lo + |hi_dot| (lo + e)/hi: it never exceeds the bound's own rate by more
    # than the distance ratio
    assert abs(th) <= abs(lod) * (hi - e) / lo + abs(hid) * (lo + e) / hi + 1e-12


@settings(max_examples=200, deadline=None)
@given(r=st.floats(0.01, 0.99), lo=bounds_st, hi=bounds_st, shrink=st.floats(0.0, 0.5), grow=st.floats(0.0, 0.5),
       side=st.sampled_from([-1.0, 1.0]))
def test_a_bound_closing_in_on_the_error_pulls_it_in(r, lo, hi, shrink, grow, side):
    """The error's own side shrinking, the other not shrinking: e Theta >= 0, so -Theta in z points inwards."""
    if side > 0:
        e, lod, hid = r * hi, grow, -shrink
    else:
        e, lod, hid = -r * lo, -shrink, grow
    assert e * tvblf.theta(e, lo, hi, lod, hid) >= 0.0


@settings(max_examples=150, deadline=None)
@given(e=st.floats(-0.2, 0.2), x2=st.floats(-2, 2), v_d=st.floats(-2, 2), a_d=st.floats(-3, 3),
       x2dot_0=st.floats(-3, 3), lo=st.floats(0.02, 0.2), hi=st.floats(0.02, 0.2), K1=st.floats(0.0, 6.0),
       cap=st.sampled_from([None, 1.0, 3.0, 44.8]), es_off=st.one_of(st.none(), st.floats(-0.02, 0.02)),
       barrier=st.booleans())
def test_a_constant_bound_is_todays_law_bit_for_bit(e, x2, v_d, a_d, x2dot_0, lo, hi, K1, cap, es_off, barrier):
    es = None if es_off is None else e + es_off
    cap_terms = None if cap is None or not barrier else (*blf.cap_error(lo, hi, cap), cap)
    want = law_terms(e, x2, v_d, a_d, x2dot_0, lo, hi, 0.25, K1, 8.0, barrier, cap_terms, es)
    got = tvblf.law_terms_tv(e, x2, v_d, a_d, x2dot_0, lo, hi, 0.0, 0.0, 0.0, 0.0, 0.25, K1, 8.0, barrier,
                             cap if barrier else None, es)
    assert got == want


def test_the_law_on_arrays_matches_the_law_on_floats():
    rng = np.random.default_rng(3)
    n = 64
    lo, hi = rng.uniform(0.03, 0.3, n), rng.uniform(0.03, 0.3, n)
    e = rng.uniform(-1.1, 1.1, n) * np.where(rng.random(n) < 0.5, lo, hi)  # some beyond the bound
    args = [e, rng.normal(size=n), rng.normal(size=n), rng.normal(size=n), rng.normal(size=n), lo, hi,
            rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)]
    arr = tvblf.law_terms_tv(*args, 0.25, 5.75, 6.0, True, 20.0, None, ARRAY)
    for i in range(n):
        one = tvblf.law_terms_tv(*(float(a[i]) for a in args), 0.25, 5.75, 6.0, True, 20.0, None)
        for k in range(7):
            assert float(np.asarray(arr[k])[i]) == pytest.approx(float(one[k]), rel=1e-12, abs=1e-12)


class _ConstantBound:
    """The controller fed the constant bound as a moving one with eps_dot = eps_ddot = 0."""

    def __init__(self, inner, eps) -> None:
        self.inner, self.bound = inner, ([eps] * 3, [eps] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3)

    def update(self, meas, ref):
        ref.bound = self.bound
        return self.inner.update(meas, ref)


@pytest.mark.parametrize("preset", ["default", "paper", "fast-loop"])
def test_a_flight_with_a_constant_moving_bound_is_bit_identical(preset):
    """2 s of the circle's ramp (the plant in the loop): every command and position identical to the bit."""
    ref = CircleReference(t_hover=0.5, t_ramp=1.5)
    sim = SimConfig()
    eps = 0.05
    runs = []
    for wrap in (False, True):
        ctrl = SPGCQuadController(controller_preset(preset), [eps] * 3, [eps] * 3, sim.rate_hz)
        cmds: list = []
        plug = _ConstantBound(ctrl, eps) if wrap else ctrl
        res = run_closed_loop(sim, plug, ref, 2.0, [eps] * 3, [eps] * 3,
                              on_step=lambda t, m, s, q, cmds=cmds: cmds.append((*s.command.torque, s.command.thrust)))
        runs.append((res.p, np.array(cmds)))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert np.array_equal(runs[0][1], runs[1][1])
    assert np.abs(runs[0][0] - runs[0][0][0]).max() > 0.1  # it flew: the ramp moved the vehicle
