"""PiecewiseBezier.evaluate (one power-basis product for p, v, a, j) against the Bernstein form it replaces, and
its derivatives against finite differences of its position."""

from __future__ import annotations

from math import comb

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.planning.bezier import PiecewiseBezier


@st.composite
def curves(draw) -> PiecewiseBezier:
    degree = draw(st.integers(3, 9))  # p, v, a and j need a degree of 3 at least
    segments = draw(st.integers(1, 5))
    dim = draw(st.integers(1, 3))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    durations = rng.uniform(0.05, 5.0, segments)
    ctrl = rng.uniform(-20.0, 20.0, (segments, degree + 1, dim))
    return PiecewiseBezier(np.concatenate([[0.0], np.cumsum(durations)]), ctrl)


def bernstein(n: int, s: np.ndarray) -> np.ndarray:
    """Bernstein basis b_k^n(s) for k = 0..n, shape (N, n+1)."""
    s = np.asarray(s, float)[:, None]
    k = np.arange(n + 1)[None]
    coef = np.array([comb(n, i) for i in range(n + 1)], float)[None]
    return coef * s**k * (1.0 - s) ** (n - k)


def bernstein_form(ref: PiecewiseBezier, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Each derivative as the Bernstein polynomial of its hodograph (the convex-hull form the certificate uses)."""
    t = np.clip(t, 0.0, ref.duration)
    seg = ref.segment_of(t)
    s = (t - ref.knots[seg]) / ref.durations[seg]
    return tuple(np.einsum("nk,nkm->nm", bernstein(ref.degree - r, s), h[seg]) for r, h in enumerate(ref.hodographs))


@settings(max_examples=150, deadline=None)
@given(curves(), st.integers(0, 2**32 - 1))
def test_evaluate_is_the_bernstein_form_to_rounding(ref, seed):
    rng = np.random.default_rng(seed)
    t = np.concatenate([rng.uniform(-1.0, ref.duration + 1.0, 200), ref.knots])  # junctions and both ends too
    for r, (got, want) in enumerate(zip(ref.evaluate(t), bernstein_form(ref, t), strict=True)):
        assert got.shape == want.shape == (len(t), ref.dim)
        scale = max(float(np.abs(ref.hodographs[r]).max()), 1e-12)  # the derivative's hull: its magnitude
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * scale, err_msg=f"derivative {r}")


@settings(max_examples=60, deadline=None)
@given(curves(), st.floats(0.0, 1.0))
def test_each_derivative_is_the_finite_difference_of_the_one_before(ref, where):
    T_min = float(ref.durations.min())
    h = 1e-5 * T_min
    seg = int(ref.segment_of(np.array([where * ref.duration]))[0])
    t = ref.knots[seg] + (0.1 + 0.8 * where) * ref.durations[seg]  # inside a segment, away from its ends
    lo, mid, hi = (ref.evaluate(np.array([t + d])) for d in (-h, 0.0, h))
    for r in range(3):
        central = (hi[r] - lo[r]) / (2 * h)
        # Truncation is about (h n / T)^2 of the derivative, rounding 1e-16 |derivative r| / h: both far under this.
        scale = max(float(np.abs(ref.hodographs[r + 1]).max()), float(np.abs(ref.hodographs[r]).max()) / T_min)
        np.testing.assert_allclose(central, mid[r + 1], rtol=0, atol=1e-6 * scale, err_msg=f"d/dt of derivative {r}")


def test_outside_the_interval_the_reference_holds_its_end_points():
    ref = PiecewiseBezier(np.array([0.0, 1.0, 3.0]), np.arange(2 * 8 * 3, dtype=float).reshape(2, 8, 3))
    p, v, a, j = ref.evaluate(np.array([-5.0, 0.0, 3.0, 9.0]))
    np.testing.assert_array_equal(p[0], p[1])
    np.testing.assert_array_equal(p[2], p[3])
    np.testing.assert_allclose(p[1], ref.ctrl[0, 0], atol=1e-12)
    np.testing.assert_allclose(p[2], ref.ctrl[-1, -1], atol=1e-12)
