"""The SP-PGC tracking controller, eqs. (16)-(22), for any task dimension m and input dimension n.

One class serves the drone (m = n = 3, u = thrust vector), the 2-DoF arm (2 x 2) and the 3-DoF arm (2 x 3):

    e1 = x1 - p_d
    z  = p_d_dot - P^-1 L1 e1 - K1 e1                (Step 1; K1 = 0 is the paper, see PositionGains)
    e2 = x2 - z
    du = gbar^+ (z_dot - x2dot_0 - L2 e2 - P e1)     (21)
    u  = u_0 + du                                     (22)

z_dot is analytic: z_dot = p_d_ddot - (L1 phi'(e1) + K1) (x2 - p_d_dot), with phi(e) = e / P(e).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import add, lt, neg, sub

import numpy as np

from spgc_drone.control import blf, tvblf
from spgc_drone.geometry import SCALAR, Elementwise


class GainError(ValueError):
    """Settings that the paper's conditions refuse (bounds, Theorem 1, rank of gbar)."""


@dataclass(frozen=True)
class SPGCGainsND:
    """Gains of eqs. (16)-(22): gbar is m x n; L1, L2, K1, eps_lo, eps_hi are per task axis (m,).

    ``barrier`` False gives the P = I ablation. ``P_max`` caps the barrier gain (None: uncapped, the paper).
    ``P_recover`` (uncapped barrier only; None: none) is the recovery stiffness: the paper's law is undefined
    outside the bound, and its guarded P there (2.5e8 for a symmetric bound) is a gain no inner loop follows,
    so from a sample outside the bound until P(e) has fallen back to P_recover the law is the capped one at
    P_recover (SPGCController.update).
    """

    gbar: np.ndarray
    L1: np.ndarray
    L2: np.ndarray
    eps_lo: np.ndarray
    eps_hi: np.ndarray
    K1: np.ndarray | None = None
    barrier: bool = True
    P_max: float | None = None
    P_recover: float | None = None

    @property
    def m(self) -> int:
        return int(np.shape(self.gbar)[0])

    @property
    def n(self) -> int:
        return int(np.shape(self.gbar)[1])


@dataclass(slots=True)
class SPGCOutput:
    """One step of the law: the input and every internal signal the log and the report need."""

    u: np.ndarray
    du: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    z: np.ndarray
    z_dot: np.ndarray
    P: np.ndarray
    violation: bool
    margin: np.ndarray


def validate_gains(gains: SPGCGainsND) -> None:
    """Refuse settings the paper's results do not cover, with the reason (raises GainError)."""
    gbar = np.atleast_2d(np.asarray(gains.gbar, dtype=float))
    m, n = gbar.shape
    if m > n:
        raise GainError(f"gbar is {m} x {n}: it needs at least as many inputs as task axes (m <= n)")
    if not np.all(np.isfinite(gbar)):
        raise GainError("gbar has non-finite entries")
    if np.linalg.matrix_rank(gbar) < m:
        raise GainError(f"gbar = {gbar.tolist()} is not of full rank {m}: its pseudo-inverse cannot invert it")
    _validate_axes(gains, m, n)
    for name, cap in (("P_max", gains.P_max), ("P_recover", gains.P_recover)):
        if cap is not None and not (cap >= 1.0 and np.isfinite(cap)):
            raise GainError(f"{name} = {cap} must be finite and at least 1 (P(0) = 1)")



def _validate_axes(gains: SPGCGainsND, m: int, n: int) -> None:
    """The per-axis gains and bounds: shapes, finiteness, positivity, Theorem 1's L2 - I > 0, K1 >= 0."""
    for name in ("L1", "L2", "eps_lo", "eps_hi"):
        value = np.asarray(getattr(gains, name), dtype=float)
        if value.shape != (m,):
            raise GainError(f"{name} has shape {value.shape}, expected ({m},) for a {m} x {n} gbar")
        if not np.all(np.isfinite(value)):
            raise GainError(f"{name} = {value.tolist()} has non-finite entries")
    for name in ("eps_lo", "eps_hi"):
        value = np.asarray(getattr(gains, name), dtype=float)
        if np.any(value <= 0.0):
            raise GainError(f"{name} = {value.tolist()}: the bounds must be positive (-eps_lo < e1 < eps_hi)")
    if np.any(np.asarray(gains.L1, dtype=float) <= 0.0):
        raise GainError(f"L1 = {np.asarray(gains.L1).tolist()} must be positive definite (Step 1)")
    L2 = np.asarray(gains.L2, dtype=float)
    if np.any(L2 <= 1.0):
        raise GainError(
            f"L2 = {L2.tolist()}: Theorem 1 needs L2 - I > 0, i.e. every L2 entry greater than 1"
        )
    if gains.K1 is not None:
        K1 = np.asarray(gains.K1, dtype=float)
        if K1.shape != (m,) or np.any(K1 < 0.0) or not np.all(np.isfinite(K1)):
            raise GainError(f"K1 = {K1.tolist()} must be ({m},) and non-negative")

def law_terms(e, x2, v_d, a_d, x2dot_0, lo, hi, L1, K1, L2, barrier: bool, cap=None, es=None,
              ops: Elementwise = SCALAR, recover=False):
    """Step 1 and the bracket of (21) for one axis (floats) or every vehicle and axis at once (arrays).

    e = x1 - p_d. Returns (w, z, z_dot, e2, P, inside, margin) with du = gbar^+ w. The barrier's P, phi, phi'
    come with the guard (beyond it phi is frozen: its slope is zero there, not the steep value at the clip)
    and the optional stiffness cap ``cap`` = (cap_lo, cap_hi, P_max): beyond those errors P is held at P_max.
    Outside the bound the term P e takes the guarded error, except where ``recover`` (a bool, or per sample):
    the recovery law (SPGCGainsND.P_recover) is linear in the true error, at a stiffness its loop follows,
    since a clipped error caps the restoring force at P eps and leaves a shoved vehicle metres off its path.
    ``es`` (None: e) is the error the barrier's gain is scheduled on, the law then using phi = e / P(es).
    """
    inside = (-lo < e) & (e < hi)
    g_lo, g_hi = -blf.GUARD_FRACTION * lo, blf.GUARD_FRACTION * hi
    eg = None  # e through the guard, computed only where it is used (outside the guard, or the barrier of e)
    # On floats a condition is a bool: ``c is True`` / ``c is False`` answer ops.all / ops.any without a call.
    if barrier:
        s = e if es is None else es
        capped = False
        if cap is not None:
            cap_lo, cap_hi, P_max = cap
            capped = (s <= cap_lo) | (s >= cap_hi)
        if capped is not False and ops.all(capped):  # the cap holds for every error (a cap of 1 always)
            one = ops.where(capped, 1.0, 0.0)  # 1 everywhere, shaped as the error
            P, ph, dph = P_max * one, s / P_max, one / P_max
        else:
            sg = eg = ops.clip(e, g_lo, g_hi)
            inside_s = inside
            if es is not None:
                sg, inside_s = ops.clip(es, g_lo, g_hi), (-lo < es) & (es < hi)
            P, ph, dph = blf.barrier_terms(sg, lo, hi)
            within = inside_s & (g_lo <= s) & (s <= g_hi)
            if within is not True and not ops.all(within):
                dph = ops.where(within, dph, 0.0)
            if capped is not False and ops.any(capped):
                P, ph, dph = (ops.where(capped, P_max, P), ops.where(capped, s / P_max, ph),
                              ops.where(capped, 1.0 / P_max, dph))
        if es is not None:
            ph = e / P
    else:
        P = dph = 1.0 + 0.0 * e
        ph = e
    z = v_d - L1 * ph - K1 * e
    zd = a_d - (L1 * dph + K1) * (x2 - v_d)
    e2 = x2 - z
    if inside is True or ops.all(inside):
        w = zd - x2dot_0 - L2 * e2 - P * e
    else:
        eg = ops.clip(e, g_lo, g_hi) if eg is None else eg
        if recover is not False:
            eg = ops.where(recover, e, eg)
        w = zd - x2dot_0 - L2 * e2 - P * ops.where(inside, e, eg)
    return w, z, zd, e2, P, inside, ops.minimum(hi - e, e + lo)


def apply_pinv(rows, w) -> list:
    """gbar^+ w, row by row in a fixed order of operations, ((0 + r_0 w_0) + r_1 w_1) + ...: w is per task axis
    (floats or arrays)."""
    out = []
    if len(w) == 3:  # a task of three axes (the drone): the same sums, unrolled
        w0, w1, w2 = w
        for r0, r1, r2 in rows:
            out.append(0.0 + r0 * w0 + r1 * w1 + r2 * w2)
        return out
    for row in rows:
        acc = 0.0
        for r, wi in zip(row, w):  # noqa: B905  (the hot path; rows and w are built to match)
            acc = acc + r * wi
        out.append(acc)
    return out


@dataclass(frozen=True)
class Lemma1Report:
    """Lemma 1's contraction for a given plant effectiveness g (m x n)."""

    l: float
    l_task: float
    holds: bool

    def message(self) -> str:
        verdict = "holds (l < 1)" if self.holds else "FAILS (l >= 1)"
        return (
            f"Lemma 1: l = |I - gbar^+ g|_2 = {self.l:.3f}, task-space rho(I - g gbar^+) = {self.l_task:.3f}: "
            f"{verdict}"
        )


def lemma1_contraction(gbar: np.ndarray, g: np.ndarray) -> float:
    """l = |I_n - gbar^+ g|_2 of Lemma 1 (the estimation error xi contracts by l per sample when l < 1)."""
    gbar = np.atleast_2d(np.asarray(gbar, dtype=float))
    g = np.atleast_2d(np.asarray(g, dtype=float))
    n = gbar.shape[1]
    return float(np.linalg.norm(np.eye(n) - np.linalg.pinv(gbar) @ g, 2))


def lemma1_report(gbar: np.ndarray, g: np.ndarray) -> Lemma1Report:
    """Lemma 1 in input space (the paper's l) and in task space.

    For a redundant plant (n > m), I_n - gbar^+ g always has an eigenvalue 1 (the null space of g), so the
    paper's l is never below 1 there; the spectral radius of I_m - g gbar^+ is what contracts the task-space
    residual, and is reported beside it. ``holds`` uses l for square plants and the task-space value otherwise.
    """
    gbar = np.atleast_2d(np.asarray(gbar, dtype=float))
    g = np.atleast_2d(np.asarray(g, dtype=float))
    m, n = gbar.shape
    l = lemma1_contraction(gbar, g)
    l_task = float(np.max(np.abs(np.linalg.eigvals(np.eye(m) - g @ np.linalg.pinv(gbar)))))
    holds = (l if n == m else l_task) < 1.0
    return Lemma1Report(l=l, l_task=l_task, holds=holds)


class SPGCController:
    """SP-PGC tracking controller (16)-(22); ``update`` is one sample. Its only state is, per axis, whether an
    uncapped barrier is recovering from a sample outside the bound (``recovering``, see SPGCGainsND)."""

    def __init__(self, gains: SPGCGainsND) -> None:
        validate_gains(gains)
        self.gains = gains
        gbar = np.atleast_2d(np.asarray(gains.gbar, dtype=float))
        self.m, self.n = gbar.shape
        self.gbar_pinv = np.linalg.pinv(gbar)
        self._pinv_rows = [list(map(float, row)) for row in self.gbar_pinv]
        self._L1 = [float(x) for x in gains.L1]
        self._L2 = [float(x) for x in gains.L2]
        self._K1 = [float(x) for x in (gains.K1 if gains.K1 is not None else np.zeros(self.m))]
        self._lo = [float(x) for x in gains.eps_lo]
        self._hi = [float(x) for x in gains.eps_hi]
        self._P_max = float(gains.P_max) if gains.P_max is not None else 0.0
        self._caps = [
            blf.cap_error(lo, hi, gains.P_max) if (gains.barrier and gains.P_max is not None) else None
            for lo, hi in zip(self._lo, self._hi, strict=True)
        ]
        self._cap_terms = [None if c is None else (c[0], c[1], self._P_max) for c in self._caps]
        self._P_max_tv = float(gains.P_max) if (gains.barrier and gains.P_max is not None) else None
        self._no_sched = [None] * self.m
        rec = gains.P_recover if (gains.barrier and gains.P_max is None) else None
        self.P_recover = float(rec) if rec is not None else None
        self.recovery_caps = [] if rec is None else [blf.cap_error(lo, hi, rec)
                                                     for lo, hi in zip(self._lo, self._hi, strict=True)]
        self._held = (math.inf, -math.inf, float(rec or 1.0))  # a cap that holds whatever the error: P_recover
        self.recovering = [False] * self.m
        self._no_recovery = [False] * self.m

    def _recovery(self, e1, es, lo, hi, bound_gain=None) -> list[bool]:
        """Per axis: recovering now. From a sample outside the bound until P of the scheduled error is back
        under P_recover inside it (the cap errors of P_recover, or ``bound_gain(i, s)`` for a moving bound)."""
        rec = self.recovering
        if True not in rec:  # none recovering (the usual sample): recovering now exactly where outside the bound
            if all(map(lt, map(neg, lo), e1)) and all(map(lt, e1, hi)):  # inside on every axis, without a loop
                self.recovering = out = [False] * self.m
            else:
                self.recovering = out = [not (-lo_i < e < hi_i) for e, lo_i, hi_i in zip(e1, lo, hi)]  # noqa: B905
            return out
        out = []
        for i in range(self.m):
            e, s = e1[i], (e1[i] if es[i] is None else es[i])
            if not (-lo[i] < e < hi[i]):
                out.append(True)
            elif not rec[i]:
                out.append(False)
            elif bound_gain is None:
                c_lo, c_hi = self.recovery_caps[i]
                out.append(not (c_lo < s < c_hi))
            else:
                out.append(bound_gain(i, s) >= self.P_recover)
        self.recovering = out
        return out

    @property
    def caps(self) -> list[tuple[float, float] | None]:
        """Per axis, the errors (negative, positive) beyond which the stiffness cap holds P at P_max; None
        where there is no cap (no barrier, or P_max unset)."""
        return list(self._caps)

    def update(self, x1, x2, x2dot_0, u_0, p_d, v_d, a_d, e_sched=None, bound=None) -> SPGCOutput:
        """One sample of (21)-(22) from the measured x1, x2, the one-step-backward x2dot_0, u_0 and the reference.

        ``e_sched`` (None: e1 itself) is the error the barrier's gain P (and phi' of z_dot) is evaluated on;
        the law then uses phi = e1 / P(e_sched). With e_sched = e1 this is the paper's law exactly.
        ``bound`` (None: the gains' constant eps) is this sample's moving bound, six per-axis sequences
        (eps_lo, eps_hi, their rates, their second derivatives): the time-varying barrier of
        spgc_drone.control.tvblf, the cap still P_max.
        """
        return self.output(self.law(x1, x2, x2dot_0, u_0, p_d, v_d, a_d, e_sched, bound))

    def law(self, x1, x2, x2dot_0, u_0, p_d, v_d, a_d, e_sched=None, bound=None) -> tuple:
        """update's arithmetic without its arrays: the signals (u, du, e1, e2, z, z_dot, P, margin, violation) as
        sequences of floats, for ``output``. A loop that needs only u now (the drone's, before its setpoint is
        out) leaves the arrays to whoever reads them later."""
        barrier, lo, hi, L1, K1, L2 = self.gains.barrier, self._lo, self._hi, self._L1, self._K1, self._L2
        e1 = list(map(sub, x1, p_d))  # the hot path: map over operator's C functions, no comprehension's frame
        es = e_sched if e_sched is not None else self._no_sched
        if bound is None:
            caps, rec = self._cap_terms, self._no_recovery
            if self.P_recover is not None:  # an uncapped barrier: its cap is None but while recovering
                rec = self._recovery(e1, es, lo, hi)
                if True in rec:
                    caps = [self._held if r else None for r in rec]
            terms = []
            for i in range(self.m):  # a loop's call is the interpreter's own (map's is a C call into a new one)
                terms.append(law_terms(e1[i], x2[i], v_d[i], a_d[i], x2dot_0[i], lo[i], hi[i], L1[i], K1[i], L2[i],
                                       barrier, caps[i], es[i], SCALAR, rec[i]))
        else:
            b_lo, b_hi, lo1, hi1, lo2, hi2 = bound
            P_caps, rec = [self._P_max_tv] * self.m, self._no_recovery
            if self.P_recover is not None:
                rec = self._recovery(e1, es, b_lo, b_hi, lambda i, s: blf.barrier_gain(s, b_lo[i], b_hi[i]))
                P_caps = [self.P_recover if r else None for r in rec]
            terms = [tvblf.law_terms_tv(e1[i], x2[i], v_d[i], a_d[i], x2dot_0[i], b_lo[i], b_hi[i], lo1[i], hi1[i],
                                        lo2[i], hi2[i], L1[i], K1[i], L2[i], barrier, P_caps[i], es[i],
                                        recover=rec[i]) for i in range(self.m)]
        w, z, zd, e2, Ps, inside, margin = zip(*terms)  # noqa: B905
        du = apply_pinv(self._pinv_rows, w)
        u = list(map(add, u_0, du))
        return u, du, e1, e2, z, zd, Ps, margin, not all(inside)

    def output(self, signals: tuple) -> SPGCOutput:
        """The SPGCOutput of ``law``'s signals."""
        u, du, e1, e2, z, zd, Ps, margin, violation = signals
        # One array construction (two when n != m) instead of eight, from one flat sequence (numpy builds a 2-D
        # array from nested sequences at about twice the cost): this runs at 1 kHz.
        if self.m == self.n:
            a = np.array((*u, *du, *e1, *e2, *z, *zd, *Ps, *margin), dtype=float).reshape(8, self.m)
            return SPGCOutput(a[0], a[1], a[2], a[3], a[4], a[5], a[6], violation, a[7])
        inputs = np.array((*u, *du), dtype=float).reshape(2, self.n)
        task = np.array((*e1, *e2, *z, *zd, *Ps, *margin), dtype=float).reshape(6, self.m)
        return SPGCOutput(inputs[0], inputs[1], task[0], task[1], task[2], task[3], task[4], violation, task[5])
