"""The ISS-PS-BLF (4) and its gain P (16): the math the safety claim rests on."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from spgc_drone.control import blf

bounds = st.floats(min_value=0.01, max_value=2.0)
fraction = st.floats(min_value=-0.98, max_value=0.98)


def _e(frac, lo, hi):
    return frac * (hi if frac >= 0 else lo)


@given(bounds, bounds, fraction)
def test_P_is_the_derivative_of_V1_over_e(lo, hi, frac):
    """dV1/de = e * P(e), eq. (16), checked by central differences."""
    e = _e(frac, lo, hi)
    h = 1e-6 * min(lo, hi)
    dv = (blf.blf_value(e + h, lo, hi) - blf.blf_value(e - h, lo, hi)) / (2 * h)
    expected = e * blf.barrier_gain(e, lo, hi)
    assert math.isclose(dv, expected, rel_tol=1e-4, abs_tol=1e-6 * max(1.0, abs(expected)))


@given(bounds, bounds, fraction)
def test_P_matches_eq_16_as_printed(lo, hi, frac):
    e = _e(frac, lo, hi)
    printed = (hi**3 * lo**3 + hi**2 * lo**2 * e**2) / ((hi - e) ** 3 * (lo + e) ** 3)
    assert math.isclose(blf.barrier_gain(e, lo, hi), printed, rel_tol=1e-12)


@given(bounds, bounds, fraction)
def test_dP_and_dphi_match_finite_differences(lo, hi, frac):
    e = _e(frac, lo, hi)
    h = 1e-7 * min(lo, hi)
    dP = (blf.barrier_gain(e + h, lo, hi) - blf.barrier_gain(e - h, lo, hi)) / (2 * h)
    dphi = (blf.phi(e + h, lo, hi) - blf.phi(e - h, lo, hi)) / (2 * h)
    assert math.isclose(blf.barrier_gain_de(e, lo, hi), dP, rel_tol=1e-4, abs_tol=1e-4)
    assert math.isclose(blf.phi_de(e, lo, hi), dphi, rel_tol=1e-4, abs_tol=1e-6)


def test_P_is_one_at_zero_and_positive_inside():
    """P(0) = 1; with asymmetric bounds P dips below 1 towards the wider side (P'(0) = -3(hi-lo)/(hi lo))."""
    e = np.linspace(-0.0499, 0.0299, 1001)
    P = blf.barrier_gain(e, 0.05, 0.03)
    assert blf.barrier_gain(0.0, 0.05, 0.03) == 1.0
    assert np.all(P > 0.0)
    assert blf.barrier_gain_de(0.0, 0.05, 0.03) == pytest.approx(-3 * (0.03 - 0.05) / (0.03 * 0.05))


def test_V1_grows_without_bound_at_either_boundary():
    lo, hi = 0.05, 0.02
    for side, bound in ((1, hi), (-1, lo)):
        values = [blf.blf_value(side * bound * (1 - 10.0**-k), lo, hi) for k in range(1, 7)]
        assert all(b > 10 * a for a, b in zip(values, values[1:], strict=False))
        assert values[-1] > 1e7


def test_guard_clips_outside_the_bound_and_reports_it():
    assert blf.guard(0.01, 0.05, 0.05) == (0.01, True)
    clipped, inside = blf.guard(0.07, 0.05, 0.05)
    assert not inside and clipped == blf.GUARD_FRACTION * 0.05
    clipped, inside = blf.guard(-0.05, 0.05, 0.05)
    assert not inside and clipped == -blf.GUARD_FRACTION * 0.05


def test_cap_error_is_where_P_reaches_the_cap():
    lo, hi = 0.05, 0.03
    e_lo, e_hi = blf.cap_error(lo, hi, 4.0)
    assert -lo < e_lo < 0 < e_hi < hi
    assert math.isclose(blf.barrier_gain(e_hi, lo, hi), 4.0, rel_tol=1e-6)
    assert math.isclose(blf.barrier_gain(e_lo, lo, hi), 4.0, rel_tol=1e-6)


@given(bounds, bounds, fraction)
def test_the_one_pass_terms_equal_the_separate_functions(lo, hi, frac):
    e = _e(frac, lo, hi)
    P, ph, dph = blf.barrier_terms(e, lo, hi)
    assert math.isclose(P, blf.barrier_gain(e, lo, hi), rel_tol=1e-12)
    assert math.isclose(ph, blf.phi(e, lo, hi), rel_tol=1e-12, abs_tol=1e-15)
    assert math.isclose(dph, blf.phi_de(e, lo, hi), rel_tol=1e-9, abs_tol=1e-12)
