"""The barrier of eq. (4) with a moving bound: -eps_lo(t) < e < eps_hi(t), a time-varying BLF.

The paper flies one constant eps, the minimum over the flight of its k(t) = b(t) - p_d(t) - d_q (Section V-B).
With the bound moving, V1 of (4) depends on t through lo = eps_lo(t) and hi = eps_hi(t), and (16) gains the
partial derivatives in the bound. With w = hi lo e / ((hi - e)(lo + e)) and V1 = w^2 / 2:

    dV1/dlo = w^2 e / (lo (lo + e)),   dV1/dhi = -w^2 e / (hi (hi - e))
    V1_dot  = e P (e_dot + Theta)                                             (16 with a moving bound)
    Theta   = c (lo_dot (hi - e) / lo - hi_dot (lo + e) / hi),   c = e^2 / (hi lo + e^2)

(w^2 / P = e^2 (hi - e)(lo + e) / (hi lo + e^2) turns the partials into P times a velocity). Step 1 then takes

    z = p_d_dot - Theta - P^-1 L1 e1 - K1 e1

so (18) reads exactly as with a constant bound, V1_dot = -L1 e1^2 - K1 P e1^2 + e1 P e2, and Step 2 is the
paper's (19)-(22) with z_dot the total derivative of this z: besides p_d_ddot - (L1 phi' + K1) e1_dot it has
phi's partials in the bound (times eps_dot), Theta's slope in e (times e1_dot) and Theta's own time
derivative, which holds eps_ddot. So the bound must be C^2 with a bounded eps_ddot (spgc_drone.planning.tvbound
builds one from the corridor). With eps_dot = eps_ddot = 0 every added term is an exact 0.0 and the law is,
bit for bit, spgc_drone.control.position.law_terms.

Theta vanishes like e^3 at the centre and is finite inside the open set: a shrinking bound on the error's own
side pulls it in (e Theta > 0), a growing one lets it grow with the bound (V1 depends on e / eps only, so the
law keeps the error's *ratio* to the bound on the constant-bound course). Every function is plain arithmetic
(floats for the 1 kHz loop, (N,) arrays for tests and analysis), as in spgc_drone.control.blf.
"""

from __future__ import annotations

from spgc_drone.control import blf
from spgc_drone.geometry import SCALAR, Elementwise


def blf_partials(e, eps_lo, eps_hi):
    """dV1/d eps_lo and dV1/d eps_hi of eq. (4), one axis (analytic)."""
    w = eps_hi * eps_lo * e / ((eps_hi - e) * (eps_lo + e))
    w2 = w * w
    return w2 * e / (eps_lo * (eps_lo + e)), -w2 * e / (eps_hi * (eps_hi - e))


def gain_partials(e, eps_lo, eps_hi):
    """dP/d eps_lo and dP/d eps_hi of eq. (16), analytic (P is homogeneous of degree 0 in e, eps_lo, eps_hi)."""
    P = blf.barrier_gain(e, eps_lo, eps_hi)
    s = eps_hi * eps_lo + e * e
    return (P * (2.0 / eps_lo + eps_hi / s - 3.0 / (eps_lo + e)),
            P * (2.0 / eps_hi + eps_lo / s - 3.0 / (eps_hi - e)))


def theta_coefficients(e, eps_lo, eps_hi):
    """(A, B) with Theta = A eps_lo_dot + B eps_hi_dot, and their partials in e, eps_lo, eps_hi.

    Returns (A, B, A_e, A_lo, A_hi, B_e, B_lo, B_hi).
    """
    lo, hi = eps_lo, eps_hi
    s = hi * lo + e * e
    c = e * e / s
    s2 = s * s
    c_e = 2.0 * e * hi * lo / s2
    c_lo = -e * e * hi / s2
    c_hi = -e * e * lo / s2
    ra, rb = (hi - e) / lo, (lo + e) / hi
    A, B = c * ra, -c * rb
    A_e = c_e * ra - c / lo
    A_lo = c_lo * ra - c * ra / lo
    A_hi = c_hi * ra + c / lo
    B_e = -(c_e * rb + c / hi)
    B_lo = -(c_lo * rb + c / hi)
    B_hi = -(c_hi * rb - c * rb / hi)
    return A, B, A_e, A_lo, A_hi, B_e, B_lo, B_hi


def theta(e, eps_lo, eps_hi, lo_dot, hi_dot):
    """Theta of V1_dot = e P (e_dot + Theta): the moving bound's share of (16), a velocity (m/s)."""
    s = eps_hi * eps_lo + e * e
    return e * e / s * (lo_dot * (eps_hi - e) / eps_lo - hi_dot * (eps_lo + e) / eps_hi)


def theta_terms(e, eps_lo, eps_hi, lo_dot, hi_dot, lo_ddot, hi_ddot):
    """(Theta, dTheta/de, the explicit time derivative of Theta) in one pass (the loop's form).

    The explicit derivative is Theta's change at fixed e: its partials in the bound times eps_dot, plus
    A eps_lo_ddot + B eps_hi_ddot.
    """
    A, B, A_e, A_lo, A_hi, B_e, B_lo, B_hi = theta_coefficients(e, eps_lo, eps_hi)
    th = A * lo_dot + B * hi_dot
    th_e = A_e * lo_dot + B_e * hi_dot
    th_t = ((A_lo * lo_dot + A_hi * hi_dot) * lo_dot + (B_lo * lo_dot + B_hi * hi_dot) * hi_dot
            + A * lo_ddot + B * hi_ddot)
    return th, th_e, th_t


def law_terms_tv(e, x2, v_d, a_d, x2dot_0, lo, hi, lo_dot, hi_dot, lo_ddot, hi_ddot, L1, K1, L2,
                 barrier: bool, P_max=None, es=None, ops: Elementwise = SCALAR, recover=False):
    """spgc_drone.control.position.law_terms with the bound (lo, hi) moving at (lo_dot, hi_dot), (lo_ddot, hi_ddot).

    Returns (w, z, z_dot, e2, P, inside, margin) with du = gbar^+ w, as law_terms does. ``P_max`` (None: no cap)
    is the stiffness cap: a sample is capped where P of the scheduled error reaches P_max (at P_max <= 1,
    every sample, as blf.cap_error's zero cap errors give). The guard, the frozen slopes beyond it and the
    scheduled error ``es`` are law_terms'; the moving bound's terms are evaluated at the guarded error, and
    ``recover`` is law_terms' (the recovery law is linear in the true error).
    Without the barrier (P = I) V1 plays no part and neither does its moving bound: the law is law_terms'.
    """
    inside = (-lo < e) & (e < hi)
    g_lo, g_hi = -blf.GUARD_FRACTION * lo, blf.GUARD_FRACTION * hi
    eg = ops.clip(e, g_lo, g_hi)
    ed = x2 - v_d
    if barrier:
        if es is None:
            s, sg, inside_s = e, eg, inside
        else:
            s, sg, inside_s = es, ops.clip(es, g_lo, g_hi), (-lo < es) & (es < hi)
        P, ph, dph = blf.barrier_terms(sg, lo, hi)
        within = inside_s & (g_lo <= s) & (s <= g_hi)
        if not ops.all(within):
            dph = ops.where(within, dph, 0.0)
        P_lo, P_hi = gain_partials(sg, lo, hi)
        e_ph = sg
        capped = None
        if P_max is not None:
            capped = (P_max <= P) | (P_max <= 1.0)
            if ops.any(capped):
                P, ph, dph = (ops.where(capped, P_max, P), ops.where(capped, s / P_max, ph),
                              ops.where(capped, 1.0 / P_max, dph))
        if es is not None:
            ph = e / P
            e_ph = e
        # phi = e_ph / P(sg): its change at fixed error is -e_ph P_t / P^2, zero where P is held at P_max.
        phi_t = -e_ph * (P_lo * lo_dot + P_hi * hi_dot) / (P * P)
        if capped is not None and ops.any(capped):
            phi_t = ops.where(capped, 0.0, phi_t)
        th, th_e, th_t = theta_terms(eg, lo, hi, lo_dot, hi_dot, lo_ddot, hi_ddot)
        if not ops.all(within):
            th_e = ops.where(within, th_e, 0.0)
        z = v_d - L1 * ph - K1 * e
        zd = a_d - (L1 * dph + K1) * ed
        z = z - th
        zd = zd - (L1 * phi_t + th_e * ed + th_t)
    else:
        P = dph = 1.0 + 0.0 * e
        z = v_d - L1 * e - K1 * e
        zd = a_d - (L1 * dph + K1) * ed
    e2 = x2 - z
    if recover is not False:
        eg = ops.where(recover, e, eg)  # the recovery law is linear in the true error (law_terms)
    w = zd - x2dot_0 - L2 * e2 - P * (e if ops.all(inside) else ops.where(inside, e, eg))
    return w, z, zd, e2, P, inside, ops.minimum(hi - e, e + lo)
