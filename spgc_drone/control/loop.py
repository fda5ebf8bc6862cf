"""The loop the barrier sits in, and the barrier's cap derived from it.

Linearised, the position law (16)-(22) commands an acceleration a_cmd = a_d - c e_dot - k e with, for a
barrier gain P frozen at a value (the secant of the law on each axis):

    k(P) = L2 (L1 / P + K1) + P          (the P e1 term, and L2 times the stabilising function's slope)
    c(P) = L2 + K1 + L1 / P              (L2, plus z's slope seen through z_dot)

and the vehicle realises a_cmd through its inner loop G(s). The open loop is L(s) = (c s + k) G(s) / s^2.
P(0) = 1 gives the centre of the law; the cap P_max is the largest P whose open loop still has the wanted
phase margin, so the barrier can stiffen the law up to the cap and never past what the loop can follow.

The drone's G(s), commanded to realised lateral acceleration (what spgc_drone.evaluation.inner_loop
measures): the incremental law makes du = gbar^+ (a_cmd - x2dot_0) act on the tilt of the thrust vector, so
G is the attitude loop's closed loop, the INDI PD on the motor lag tau_m,

    G(s) = Kp / (tau_m s^3 + s^2 + Kd s + Kp) * exp(-s T_d),   T_d = 1.5 / rate (one sample + the hold)

(the synchronised filters of INDI and of the estimator cancel on the command path). The arms' G is the
first-order contraction of the one-step-backward loop, tau = t_s / (1 - rho), with the same sample delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class InnerLoop:
    """G(s) = num(s) / den(s) * exp(-s delay); polynomial coefficients highest power first."""

    num: tuple[float, ...]
    den: tuple[float, ...]
    delay: float

    def __call__(self, w) -> np.ndarray:
        s = 1j * np.asarray(w, float)
        return np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-s * self.delay)


DEFAULT_PHASE_MARGIN_DEG = 30.0

_W = np.logspace(-1.0, 3.0, 4000)


def quad_inner_loop(motor_tau: float, Kp: float, Kd: float, rate_hz: float, lead_tau: float | None = None,
                    nominal_tau: float | None = None) -> InnerLoop:
    """The drone's commanded-to-realised lateral acceleration: INDI PD on the motor lag, plus the sample delay.

    With ``lead_tau`` the torque command goes through the motor-inverse lead (1 + tau_n s) / (1 + lead_tau s)
    of INDIAttitude (tau_n = ``nominal_tau``, the controller's motor model; default ``motor_tau``), so the
    actuator seen by the PD is A(s) = (1 + tau_n s) / ((1 + motor_tau s)(1 + lead_tau s)) and
    G = Kp A / (s^2 + (Kd s + Kp) A).
    """
    if lead_tau is None:
        return InnerLoop((Kp,), (motor_tau, 1.0, Kd, Kp), 1.5 / rate_hz)
    tn = motor_tau if nominal_tau is None else nominal_tau
    na = np.array([tn, 1.0])
    da = np.polymul([motor_tau, 1.0], [lead_tau, 1.0])
    den = np.polyadd(np.polymul([1.0, 0.0, 0.0], da), np.polymul([Kd, Kp], na))
    return InnerLoop(tuple(float(x) for x in Kp * na), tuple(float(x) for x in den), 1.5 / rate_hz)


def first_order_loop(tau: float, rate_hz: float) -> InnerLoop:
    """A first-order inner loop with time constant tau (the arms: tau = t_s / (1 - rho)) and the sample delay."""
    return InnerLoop((1.0,), (tau, 1.0), 1.0 / rate_hz)


def stiffness_damping(P: float, L1: float, L2: float, K1: float) -> tuple[float, float]:
    """(k, c) of the linearised law with the barrier gain at P (see the module docstring)."""
    return L2 * (L1 / P + K1) + P, L2 + K1 + L1 / P


def closed_loop_stable(k: float, c: float, G: InnerLoop) -> bool:
    """Whether 1 + (c s + k) G(s) / s^2 has all its zeros in the left half-plane (delay as a (1,1) Pade)."""
    T = G.delay
    den = np.polymul(np.polymul([1.0, 0.0, 0.0], G.den), [0.5 * T, 1.0])
    num = np.polymul(np.polymul([c, k], G.num), [-0.5 * T, 1.0])
    char = np.polyadd(den, num)
    return bool(np.all(np.roots(char).real < 0.0))


def phase_margin(k: float, c: float, G: InnerLoop) -> tuple[float, float]:
    """(phase margin in degrees, crossover in Hz) of L(s) = (c s + k) G(s) / s^2.

    The margin is the smallest distance of the phase from -180 deg over every gain crossover (an attitude
    loop that resonates can cross more than once), and -inf when the closed loop is unstable. With no
    crossover in 0.1-1000 rad/s it is +inf.
    """
    if not closed_loop_stable(k, c, G):
        return -math.inf, math.nan
    s = 1j * _W
    L = (c * s + k) * G(_W) / s**2
    logm = np.log(np.abs(L))
    phase = np.angle(L)
    cross = np.nonzero(np.sign(logm[:-1]) != np.sign(logm[1:]))[0]
    best, at = math.inf, math.nan
    for i in cross:
        f = -logm[i] / (logm[i + 1] - logm[i])
        d = (phase[i + 1] - phase[i] + math.pi) % (2 * math.pi) - math.pi
        ph = math.degrees(phase[i] + f * d)
        pm = abs((ph + 180.0 + 180.0) % 360.0 - 180.0)
        if pm < best:
            best, at = pm, float(_W[i]) / (2.0 * math.pi)
    return best, at


def loop_cap(L1: float, L2: float, K1: float, G: InnerLoop, margin_deg: float = DEFAULT_PHASE_MARGIN_DEG,
             P_limit: float = 1e4) -> float:
    """The barrier's cap: the largest P such that every gain in [1, P] keeps ``margin_deg`` of phase margin.

    Pure: it depends on the law's L1, L2, K1 and on the inner loop G (the vehicle, its attitude gains and
    the control rate). Returns 1.0 when the centre of the law (P = 1) already has less margin: the loop
    then leaves the barrier no stiffness to add, and a cap of 1 is the law with P = I. The scan is on a
    log grid of 5 % steps, then refined by bisection between the last good and the first bad gain.
    """
    def ok(P: float) -> bool:
        k, c = stiffness_damping(P, L1, L2, K1)
        return phase_margin(k, c, G)[0] >= margin_deg

    if not ok(1.0):
        return 1.0
    good = 1.0
    while good < P_limit:
        nxt = min(good * 1.05, P_limit)
        if not ok(nxt):
            lo, hi = good, nxt
            for _ in range(16):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(mid) else (lo, mid)
            return lo
        good = nxt
    return P_limit
