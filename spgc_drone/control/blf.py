"""The ISS-PS-BLF of the paper, eq. (4), and its gain P, eq. (16), for asymmetric bounds.

Per axis the safe set is -eps_lo < e < eps_hi with eps_lo, eps_hi > 0. Every function here is plain
arithmetic, so it takes Python floats (the 1 kHz loop calls it per axis) or numpy arrays (tests, analysis)
alike. With N(e) = eps_hi^3 eps_lo^3 + eps_hi^2 eps_lo^2 e^2 and D(e) = (eps_hi - e)^3 (eps_lo + e)^3:

    P(e)   = N / D                     (16)
    phi(e) = e / P(e) = e D / N        the per-axis P^-1 e of z = p_d_dot - P^-1 L1 e1 (Step 1)

Outside the open set the barrier is undefined: P changes sign and pushes the error further out, and at the
bound it divides by zero. ``guard`` clips the error to a fraction of the bound before any of these is
evaluated; callers flag the sample as a violation.
"""

from __future__ import annotations

GUARD_FRACTION = 0.999
"""Where the guard clips the error, as a fraction of each bound (P there is finite, about 1e8 at 0.999)."""


def blf_value(e, eps_lo, eps_hi):
    """V1 of eq. (4), one axis: 0.5 * (eps_hi eps_lo e / ((eps_hi - e)(eps_lo + e)))^2."""
    w = eps_hi * eps_lo * e / ((eps_hi - e) * (eps_lo + e))
    return 0.5 * w * w


def barrier_gain(e, eps_lo, eps_hi):
    """P_i of eq. (16): dV1/de = e * P(e). P(0) = 1 and P -> inf at either bound."""
    ab = eps_hi * eps_lo
    num = ab * ab * (ab + e * e)
    den = ((eps_hi - e) * (eps_lo + e)) ** 3
    return num / den


def barrier_gain_de(e, eps_lo, eps_hi):
    """dP/de of eq. (16), analytic."""
    ab = eps_hi * eps_lo
    hi, lo = eps_hi - e, eps_lo + e
    num = ab * ab * (ab + e * e)
    dnum = 2.0 * ab * ab * e
    den = (hi * lo) ** 3
    dden = 3.0 * (hi * lo) ** 2 * (hi - lo)
    return (dnum * den - num * dden) / (den * den)


def barrier_terms(e: float, eps_lo: float, eps_hi: float) -> tuple[float, float, float]:
    """P, phi = e/P and phi' = (P - e P')/P^2 in one pass (the 1 kHz loop's form of the functions above)."""
    ab = eps_hi * eps_lo
    hi, lo = eps_hi - e, eps_lo + e
    hl = hi * lo
    num = ab * ab * (ab + e * e)
    den = hl * hl * hl
    P = num / den
    dP = (2.0 * ab * ab * e * den - num * 3.0 * hl * hl * (hi - lo)) / (den * den)
    return P, e / P, (P - e * dP) / (P * P)


def phi(e, eps_lo, eps_hi):
    """P^-1 e, one axis: the barrier-shaped error inside z of Step 1 (before L1)."""
    return e / barrier_gain(e, eps_lo, eps_hi)


def phi_de(e, eps_lo, eps_hi):
    """d(phi)/de = (P - e P') / P^2, used for z_dot."""
    p = barrier_gain(e, eps_lo, eps_hi)
    return (p - e * barrier_gain_de(e, eps_lo, eps_hi)) / (p * p)


def guard(e: float, eps_lo: float, eps_hi: float) -> tuple[float, bool]:
    """Clip e into [-GUARD_FRACTION eps_lo, GUARD_FRACTION eps_hi]; return (clipped, inside_open_set)."""
    inside = -eps_lo < e < eps_hi
    hi = GUARD_FRACTION * eps_hi
    lo = -GUARD_FRACTION * eps_lo
    if e > hi:
        return hi, inside
    if e < lo:
        return lo, inside
    return e, inside


def cap_error(eps_lo: float, eps_hi: float, P_max: float) -> tuple[float, float]:
    """The errors (negative, positive) at which P reaches P_max, found by bisection (P is monotone on each side).

    Used by the stiffness cap: beyond these the gain P is frozen at P_max, so the law stays the paper's
    inside them and a bounded-gain linear law outside.
    """
    if P_max <= 1.0:
        return 0.0, 0.0

    def solve(sign: float, bound: float) -> float:
        lo, hi = 0.0, bound
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if barrier_gain(sign * mid, eps_lo, eps_hi) < P_max:
                lo = mid
            else:
                hi = mid
        return sign * lo

    return solve(-1.0, eps_lo), solve(1.0, eps_hi)
