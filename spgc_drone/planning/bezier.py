"""Piecewise Bezier curves: the reference p_d(t) and its derivatives, evaluated vectorised.

Segment j covers [t_j, t_j+1] with duration T_j and local s = (t - t_j)/T_j in [0, 1]:
p_j(t) = sum_k c_jk b_k^n(s). The r-th derivative is a Bezier of degree n - r whose control points are
T_j^-r (D_r c_j) (the hodograph). Convex hull property: p_j(t) lies in the hull of c_j, and every
derivative in the hull of its hodograph points, which gives exact bounds used by the certificate and the
time scaling.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from math import comb, factorial

import numpy as np


def diff_matrix(n: int) -> np.ndarray:
    """D_1 for degree n: (n, n+1) matrix mapping Bezier control points to hodograph points / T."""
    d = np.zeros((n, n + 1))
    i = np.arange(n)
    d[i, i], d[i, i + 1] = -n, n
    return d


def diff_matrix_r(n: int, r: int) -> np.ndarray:
    """D_r = D_1^(n-r+1) ... D_1^(n): (n+1-r, n+1)."""
    out = np.eye(n + 1)
    for k in range(r):
        out = diff_matrix(n - k) @ out
    return out


def gram(m: int) -> np.ndarray:
    """Bernstein Gram matrix G_m[a, b] = int_0^1 b_a^m b_b^m ds."""
    a = np.arange(m + 1)
    ca = np.array([comb(m, i) for i in a], float)
    c2 = np.array([[comb(2 * m, i + j) for j in a] for i in a], float)
    return np.outer(ca, ca) / ((2 * m + 1) * c2)


@dataclass(frozen=True, eq=False)
class PiecewiseBezier:
    """Piecewise Bezier reference: knots (S+1,) from 0, control points (S, n+1, m).

    ``evaluate(t)`` returns (p, v, a, j) for t (N,) as four (N, m) arrays; t is clamped to [0, duration], so
    outside the interval the reference holds its end point at rest (the end derivatives are zero by design).
    """

    knots: np.ndarray
    ctrl: np.ndarray

    @property
    def degree(self) -> int:
        return self.ctrl.shape[1] - 1

    @property
    def dim(self) -> int:
        return self.ctrl.shape[2]

    @cached_property
    def duration(self) -> float:
        return float(self.knots[-1])

    @property
    def durations(self) -> np.ndarray:
        return np.diff(self.knots)

    @cached_property
    def hodographs(self) -> tuple[np.ndarray, ...]:
        """Control points of p, v, a, j per segment: tuple of (S, n+1-r, m) arrays, already divided by T^r."""
        n, T = self.degree, self.durations
        return tuple(
            np.einsum("ak,skm->sam", diff_matrix_r(n, r), self.ctrl) / T[:, None, None] ** r for r in range(4)
        )

    def segment_of(self, t: np.ndarray) -> np.ndarray:
        """Segment index for each (clamped) time; junction times belong to the later segment."""
        return np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, self.ctrl.shape[0] - 1)

    @cached_property
    def power_coefficients(self) -> np.ndarray:
        """p, v, a, j of each segment in the power basis of its local s: (S, n+1, 4, m), the coefficient of s^i
        in row i (zero above the derivative's degree), so that one product with (1, s, ..., s^n) gives all four.
        From the control points: p_j(s) = sum_i s^i sum_k C(n, i) C(i, k) (-1)^(i-k) c_jk, and the r-th time
        derivative's s^i coefficient is the position's s^(i+r) one times (i+r)!/i! / T_j^r."""
        n, T = self.degree, self.durations
        to_power = np.array([[comb(n, i) * comb(i, k) * (-1) ** (i - k) if k <= i else 0 for k in range(n + 1)]
                             for i in range(n + 1)], float)
        a = np.einsum("ik,skm->sim", to_power, self.ctrl)  # (S, n+1, m)
        out = np.zeros((a.shape[0], n + 1, 4, a.shape[2]))
        for r in range(4):
            for i in range(n + 1 - r):
                out[:, i, r] = a[:, i + r] * (factorial(i + r) // factorial(i)) / T[:, None] ** r
        return out

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """p_d, and its first three time derivatives, at times t (N,) -> four (N, m) arrays.

        One product of the powers of s with the segments' power-basis coefficients gives all four: the
        reference is sampled a block at a time in the flight loop, where evaluating each derivative in its
        Bernstein basis (powers and a product per derivative) was most of a block's cost. It agrees with the
        Bernstein form to rounding (tests/test_bezier_eval.py)."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.duration)
        seg = self.segment_of(t)
        s = (t - self.knots[seg]) / self.durations[seg]
        powers = np.empty((len(s), self.degree + 1))
        powers[:, 0] = 1.0
        powers[:, 1:] = s[:, None]
        np.cumprod(powers, axis=1, out=powers)
        p, v, a, j = np.einsum("ni,nirm->rnm", powers, self.power_coefficients[seg])
        return p, v, a, j

    def derivative_bound(self, r: int, t0: float = 0.0, t1: float | None = None) -> float:
        """Upper bound of ||d^r p_d/dt^r||_2 over [t0, t1] from the hodograph hull (exact-safe, r = 0..3)."""
        t1 = self.duration if t1 is None else t1
        j0, j1 = self.segment_of(np.array([t0, t1]))
        h = self.hodographs[r][j0 : j1 + 1]
        return float(np.linalg.norm(h, axis=-1).max())

    def speed_bound(self, t0: float = 0.0, t1: float | None = None) -> float:
        """Upper bound of the speed ||v_d|| over [t0, t1] (used by the certificate between samples)."""
        return self.derivative_bound(1, t0, t1)

    def peak_per_axis(self, r: int) -> np.ndarray:
        """Hull bound of |d^r p_d,i/dt^r| per axis over the whole curve, (m,)."""
        return np.abs(self.hodographs[r]).max(axis=(0, 1))

    def scaled(self, alpha: float) -> PiecewiseBezier:
        """Same path, time stretched by alpha: control points unchanged, r-th derivative / alpha^r."""
        return PiecewiseBezier(self.knots * alpha, self.ctrl)

    def translated(self, offset) -> PiecewiseBezier:
        """The same curve moved by a constant offset (m,); tests push a reference into obstacles."""
        return PiecewiseBezier(self.knots, self.ctrl + np.asarray(offset, float))
