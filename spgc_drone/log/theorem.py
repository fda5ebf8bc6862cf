"""Theorem 1's hypothesis checked from a log: was the estimation error small enough for the proof to apply?

Per task axis (the gains are diagonal in the task space, so each axis has its own Lyapunov function),
with the law as flown: z = p_d_dot - L1 e1 / P_c - K1 e1, v = z_dot - L2 e2 - P_c e1, where P_c is the
barrier gain P(e1) of (16) inside the cap band and P_max outside it (no cap: P_c = P; no barrier: P_c = 1).

The closed loop. (21) gives gbar du = v - x2dot_0, so the incremental system (8) reads

    x2dot = v + d,   d := gbar xi = x2dot - x2dot_0 - gbar du                              (27)

Estimate of d from the log: the realised acceleration after sample k is the next sample's one-step-backward
acceleration, d_k = x2dot_0[k+1] - x2dot_0[k] - gbar du_k (x2dot_0 and u_0 go through the same filter, so
both sides are filtered alike). du is the law's increment: where the thrust limit clipped u, the clipped part
is, for the proof, part of d.

The Lyapunov function. Take W(e1) = int_0^e1 s P_c(s) ds, so W' = P_c e1. Inside the cap band W is the
paper's V1 of (4); past it W grows like P_max e1^2 / 2, so it stays finite at the bound: the cap loses (3d),
and W, not V1, is what the flown law decreases (V1's gradient P(e1) e1 would leave the cross term
(P - P_max) e1 e2 uncancelled). With V = W + e2^2 / 2, using (17) and e2_dot = -L2 e2 - P_c e1 + d:

    V_dot = P_c e1 (e2 - L1 e1 / P_c - K1 e1) + e2 (-L2 e2 - P_c e1 + d)
          = -a(e1) - L2 e2^2 + e2 d,          a(e1) := (L1 + K1 P_c(e1)) e1^2

(the K1 term adds -K1 P_c e1^2 <= 0). With |d| <= delta, V_dot < 0 outside the region

    R(delta) = {(e1, e2): a(e1) + L2 e2^2 - delta |e2| <= 0}

so every sublevel set {V <= c} with c >= c*(delta) = max over R(delta) of V is invariant. Since V >= W(e1)
and W grows with |e1| on each side, e1 stays inside (-eps_lo, eps_hi) when

    c*(delta) < min(W(-eps_lo), W(eps_hi))                                                (*)

On R, |e2| <= s+(e1) = (delta + sqrt(delta^2 - 4 L2 a(e1))) / (2 L2), so c* = max_e1 W(e1) + s+(e1)^2 / 2
over the e1 extent of R (where a(e1) <= delta^2 / (4 L2)). The allowed delta is the largest one that keeps
(*); the hypothesis held on an axis when sup_k |d_k| is below it (the proof covers runs that start inside
{V <= c*}, e.g. at e = 0).

Special cases, which the tests check: the paper's law (K1 = 0, no cap) has W = V1 -> inf at the bound, so
(*) only needs the extent of R, delta / (2 sqrt(L1 L2)), inside the bound: delta < 2 eps sqrt(L1 L2)
(0.141 m/s^2 for L1 0.25, L2 8, eps 0.05), the reading of (33) with V_dot <= -L1 e1^2 - L2 e2^2 + e2 gbar xi.
With K1 > 0 and no cap, a(e1) -> inf at the bound and any bounded delta is allowed. With the cap, W(eps) is
finite and (*) is a real condition on delta.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from spgc_drone.control import blf

DELTA_UNBOUNDED = 1.0e4
"""Above this (m/s^2 for the drone) the allowed disturbance is reported as unbounded."""
_GRID = 2001
_ITER = 60


@dataclass(frozen=True)
class AxisLaw:
    """One task axis of the law as flown: the gains the condition (*) needs, with the controller's own bound."""

    L1: float
    L2: float
    K1: float
    eps_lo: float
    eps_hi: float
    P_max: float | None
    barrier: bool = True


def _cap(law: AxisLaw) -> tuple[float, float] | None:
    if not law.barrier or law.P_max is None:
        return None
    return blf.cap_error(law.eps_lo, law.eps_hi, law.P_max)


def _P_c(law: AxisLaw, e: np.ndarray) -> np.ndarray:
    if not law.barrier:
        return np.ones_like(e)
    cap = _cap(law)
    with np.errstate(divide="ignore", invalid="ignore"):
        P = blf.barrier_gain(e, law.eps_lo, law.eps_hi)
    if cap is not None:
        P = np.where((e <= cap[0]) | (e >= cap[1]), float(law.P_max), P)
    return P


def lyapunov_w(law: AxisLaw, e: np.ndarray) -> np.ndarray:
    """W(e1) = int_0^e1 s P_c(s) ds: V1 of (4) inside the cap band, quadratic with P_max past it."""
    e = np.asarray(e, float)
    if not law.barrier:
        return 0.5 * e * e
    cap = _cap(law)
    with np.errstate(divide="ignore", invalid="ignore"):
        inside = np.where((e > -law.eps_lo) & (e < law.eps_hi), blf.blf_value(e, law.eps_lo, law.eps_hi), np.inf)
    if cap is None:
        return inside
    out = inside
    for c, side in ((cap[0], e <= cap[0]), (cap[1], e >= cap[1])):
        w_c = float(blf.blf_value(c, law.eps_lo, law.eps_hi))
        out = np.where(side, w_c + 0.5 * float(law.P_max) * (e * e - c * c), out)
    return out


def _a(law: AxisLaw, e: np.ndarray) -> np.ndarray:
    return (law.L1 + law.K1 * _P_c(law, e)) * e * e


def _c_star(law: AxisLaw, delta: float) -> float:
    """max of V over R(delta) (inf if R reaches the bound)."""
    k = delta * delta / (4.0 * law.L2)
    best = 0.5 * (delta / law.L2) ** 2
    for sign, bound in ((-1.0, law.eps_lo), (1.0, law.eps_hi)):
        edge = sign * bound * (1.0 - 1e-12)
        if float(_a(law, np.array([edge]))[0]) <= k:
            return math.inf  # the region where V may grow reaches the bound
        lo, hi = 0.0, bound
        for _ in range(_ITER):
            mid = 0.5 * (lo + hi)
            if float(_a(law, np.array([sign * mid]))[0]) <= k:
                lo = mid
            else:
                hi = mid
        e = sign * np.linspace(0.0, lo, _GRID)
        s_plus = (delta + np.sqrt(np.maximum(delta * delta - 4.0 * law.L2 * _a(law, e), 0.0))) / (2.0 * law.L2)
        best = max(best, float(np.max(lyapunov_w(law, e) + 0.5 * s_plus * s_plus)))
    return best


def _w_bound(law: AxisLaw) -> float:
    return float(np.min(lyapunov_w(law, np.array([-law.eps_lo, law.eps_hi]))))


def condition_holds(law: AxisLaw, delta: float) -> bool:
    """Condition (*) of the module docstring for |gbar xi| <= delta on this axis."""
    return _c_star(law, delta) < _w_bound(law)


@lru_cache(maxsize=64)
def allowed_disturbance(law: AxisLaw) -> float:
    """The largest sup|gbar xi| (per axis) for which (*) keeps e1 inside the bound; inf if any is allowed."""
    if condition_holds(law, DELTA_UNBOUNDED):
        return math.inf
    lo, hi = 0.0, DELTA_UNBOUNDED
    for _ in range(_ITER):
        mid = 0.5 * (lo + hi)
        if condition_holds(law, mid):
            lo = mid
        else:
            hi = mid
    return lo


# -- the flown configuration, from the log's metadata -----------------------------------------------------

@dataclass(frozen=True)
class LawFlown:
    """The position law of a run: gbar (m x n) and one AxisLaw per task axis; where the numbers came from."""

    gbar: np.ndarray
    axes: tuple[AxisLaw, ...]
    source: str

    def describe(self) -> str:
        a = self.axes[0]
        cap = "no cap" if a.P_max is None else f"cap P {a.P_max:g}"
        if not a.barrier:
            cap = "P = I"
        return f"{self.source}: L1 {a.L1:g}, L2 {a.L2:g}, K1 {a.K1:g}, {cap}"


def _vec(value: Any, m: int, default: float | None = None) -> np.ndarray | None:
    if value is None:
        return None if default is None else np.full(m, default)
    arr = np.asarray(value, float).reshape(-1)
    return np.broadcast_to(arr, (m,)).astype(float) if arr.size in (1, m) else None


def law_from_metadata(meta: dict[str, Any], eps_lo: np.ndarray, eps_hi: np.ndarray) -> LawFlown | str:
    """The law flown, from the metadata (a drone's ``parameters.controller`` or an arm's ``arm_case.gains``);
    a string says why it cannot be known. ``eps_lo``/``eps_hi`` are the mission's bounds (m,)."""
    m = len(eps_lo)
    params = meta.get("parameters") or {}
    ctrl = params.get("controller") if isinstance(params, dict) else None
    preset = meta.get("controller_preset")
    source = "gains in the log's metadata"
    if isinstance(ctrl, dict) and preset and ctrl.get("preset") != preset:
        # `spgc fly --preset` (or attitude mode) replaced the mission's section by a whole preset
        from spgc_drone.control.config import controller_preset
        from spgc_drone.log.metadata import to_jsonable

        try:
            ctrl = to_jsonable(controller_preset(str(preset)))
        except ValueError:
            return f"the preset {preset!r} flown is not known to this code"
        source = f"preset {preset!r} of this code"
    if isinstance(ctrl, dict) and isinstance(ctrl.get("position"), dict):
        pg = ctrl["position"]
        gbar = np.diag(np.asarray(_vec(pg.get("gbar"), m), float)) if _vec(pg.get("gbar"), m) is not None else None
        frac = float(pg.get("design_fraction", 1.0) or 1.0)
        if isinstance(preset, str) and source.startswith("gains"):
            source = f"preset {preset!r} as logged"
    elif isinstance(params, dict) and isinstance(params.get("arm_case"), dict):
        pg = params["arm_case"].get("gains") or {}
        gbar = np.atleast_2d(np.asarray(pg.get("gbar"), float)) if pg.get("gbar") is not None else None
        frac = 1.0
        source = "arm case gains as logged"
    else:
        return "the log's metadata has no controller gains"
    L1, L2, K1 = _vec(pg.get("L1"), m), _vec(pg.get("L2"), m), _vec(pg.get("K1"), m, 0.0)
    if gbar is None or gbar.shape[0] != m or L1 is None or L2 is None or K1 is None:
        return "the logged gains do not match the task dimension"
    p_max = pg.get("P_max")
    barrier = bool(pg.get("barrier", True))
    if barrier and pg.get("cap_margin_deg") is not None:  # the cap flown was derived from the loop, not P_max
        p_max = _loop_derived_cap(meta, preset)
        if isinstance(p_max, str):
            return p_max
    axes = tuple(
        AxisLaw(float(L1[i]), float(L2[i]), float(K1[i]), frac * float(eps_lo[i]), frac * float(eps_hi[i]),
                None if p_max is None else float(p_max), barrier)
        for i in range(m)
    )
    return LawFlown(gbar, axes, source)


def _loop_derived_cap(meta: dict[str, Any], preset: Any) -> float | str:
    """The P_max the controller derived from its loop: as the companion logged it, else recomputed from the
    preset at the logged control rate; a string says why it cannot be known."""
    if meta.get("controller_P_max") is not None:
        return float(meta["controller_P_max"])
    if not isinstance(preset, str):
        return "the log records neither the loop-derived cap nor the preset it came from"
    from spgc_drone.control.config import controller_preset
    from spgc_drone.control.quad import position_gains

    sim = (meta.get("parameters") or {}).get("sim") or {}
    rate = float(sim.get("rate_hz", 1000.0)) if isinstance(sim, dict) else 1000.0
    if isinstance(meta.get("control_rate_hz"), (int, float)) and meta["control_rate_hz"] > 0:
        rate = float(meta["control_rate_hz"])  # the rate the law was built for (older logs: the physics rate)
    try:
        gains = position_gains(controller_preset(preset), [0.05] * 3, [0.05] * 3, rate)
    except ValueError:
        return f"the preset {preset!r} flown is not known to this code"
    return float(gains.P_max)


# -- the check ---------------------------------------------------------------------------------------------

POSITION_FIELDS = ("e1", "e2", "P", "z_dot", "du", "x2dot_0")


@dataclass(frozen=True)
class Theorem1Check:
    """Outcome of the check: ``held`` is None when it could not be evaluated (``note`` says why)."""

    held: bool | None
    ratio: float
    axis: str
    sup: tuple[float, ...]
    allowed: tuple[float, ...]
    t_sup: float
    samples: int
    law: str
    note: str = ""
    k: int = 0  # index of the worst axis

    def line(self) -> str:
        if self.held is None:
            return f"Theorem 1 hypothesis: not evaluated - {self.note}"
        k = self.k
        allowed = "unbounded" if math.isinf(self.allowed[k]) else f"{self.allowed[k]:.3f} m/s^2 allowed"
        return (
            f"Theorem 1 hypothesis: {'held' if self.held else 'did not hold'} - sup|gbar xi| "
            f"{self.sup[k]:.3f} m/s^2 on {self.axis} at {self.t_sup:.3f} s, {allowed}: ratio {self.ratio:.2f} "
            f"({'<' if self.ratio < 1 else '>='} 1) over {self.samples} samples; {self.law}"
        )


def estimate_gbar_xi(t: np.ndarray, x2dot_0: np.ndarray, du: np.ndarray, gbar: np.ndarray,
                     use: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """d_k = x2dot_0[k+1] - x2dot_0[k] - gbar du_k for consecutive samples (a gap over 1.5 sample times, or
    a sample outside ``use``, drops the pair). Returns (t_k, d_k) with d_k of shape (K, m)."""
    t = np.asarray(t, float)
    if len(t) < 2:
        return np.zeros(0), np.zeros((0, gbar.shape[0]))
    dt = np.diff(t)
    step = float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.0
    ok = (dt > 0) & (dt <= 1.5 * step)
    if use is not None:
        ok &= use[:-1] & use[1:]
    d = x2dot_0[1:] - x2dot_0[:-1] - du[:-1] @ gbar.T
    return t[:-1][ok], d[ok]


def _law_residual(pos: dict[str, np.ndarray], law: LawFlown, use: np.ndarray) -> float:
    """max |v - x2dot_0 - gbar du| with v = z_dot - L2 e2 - P e1 (21): zero when the gains are the ones flown."""
    e1 = pos["e1"][use]
    lo = np.array([a.eps_lo for a in law.axes])
    hi = np.array([a.eps_hi for a in law.axes])
    eg = np.clip(e1, -blf.GUARD_FRACTION * lo, blf.GUARD_FRACTION * hi)
    eg = np.where((e1 > -lo) & (e1 < hi), e1, eg)
    L2 = np.array([a.L2 for a in law.axes])
    v = pos["z_dot"][use] - L2 * pos["e2"][use] - pos["P"][use] * eg
    res = v - pos["x2dot_0"][use] - pos["du"][use] @ law.gbar.T
    return float(np.max(np.abs(res))) if res.size else 0.0


def check_theorem1(pos: dict[str, np.ndarray] | None, law: LawFlown | str, use: np.ndarray | None,
                   names: list[str], where: str = "") -> Theorem1Check:
    """Compare sup|gbar xi| per axis with what (*) allows for the law flown (see the module docstring).

    ``pos`` is the /control/position series, ``use`` marks the samples where the law was in command (the
    phases with a reference), ``where`` names them for the line.
    """
    skip = _skip
    if pos is None or any(f not in pos for f in POSITION_FIELDS):
        return skip("the log has no x2dot_0 / du / e2 / P on /control/position (not an SP-PGC run)")
    if isinstance(law, str):
        return skip(law)
    use = np.ones(len(pos["t"]), bool) if use is None else use
    if use.sum() < 2:
        return skip("fewer than two controller samples in the phases with a reference")
    res = _law_residual(pos, law, use)
    scale = 1.0 + float(np.max(np.abs(pos["x2dot_0"][use])))
    if not res <= 1e-6 * scale:
        return skip(f"the gains found ({law.source}) do not reproduce the logged du: residual {res:.3g} m/s^2")
    tk, d = estimate_gbar_xi(pos["t"], pos["x2dot_0"], pos["du"], law.gbar, use)
    if not len(tk):
        return skip("no consecutive controller samples")
    sup = np.max(np.abs(d), axis=0)
    t_sup = tk[np.argmax(np.abs(d), axis=0)]
    return _outcome(sup, t_sup, int(len(tk)), law, names, where)


def _outcome(sup: np.ndarray, t_sup: np.ndarray, samples: int, law: LawFlown, names: list[str],
             where: str) -> Theorem1Check:
    """The check from sup|gbar xi| per axis (and the time of each axis' sup) over ``samples`` pairs."""
    allowed = np.array([allowed_disturbance(a) for a in law.axes])
    with np.errstate(divide="ignore"):
        ratios = np.where(np.isinf(allowed), 0.0, sup / allowed)
    k = int(np.argmax(ratios))
    ratio = float(ratios[k])
    held = bool(np.all(np.isfinite(sup))) and ratio < 1.0
    law_text = law.describe() + (f"; samples of {where}" if where else "")
    return Theorem1Check(held, ratio, names[k], tuple(map(float, sup)), tuple(map(float, allowed)),
                         float(t_sup[k]), samples, law_text, k=k)


def _skip(note: str) -> Theorem1Check:
    return Theorem1Check(None, math.nan, "-", (), (), math.nan, 0, "", note)


def _first_max(best: np.ndarray, at: np.ndarray, values: np.ndarray, t: np.ndarray) -> None:
    """Fold a block into a running per-column max (and its time), as np.argmax over the whole: the first
    occurrence wins, and a NaN is the max (first NaN)."""
    if not len(values):
        return
    j = np.argmax(values, axis=0)
    v = values[j, np.arange(values.shape[1])]
    take = ~np.isnan(best) & (np.isnan(v) | (v > best))
    best[take] = v[take]
    at[take] = t[j][take]


class Theorem1Running:
    """check_theorem1 over a controller stream fed block by block (bounded memory): the same residual test,
    pairs and sup as the whole-array check. ``step`` is the median positive sample time of the whole stream
    (known before the pass: the report reads the times first)."""

    def __init__(self, law: LawFlown | str, fields_ok: bool, step: float, names: list[str], where: str) -> None:
        self.law, self.fields_ok, self.step, self.names, self.where = law, fields_ok, step, names, where
        m = len(names)
        self.used = 0
        self.res = 0.0
        self.x2max = 0.0
        self.sup = np.full(m, -np.inf)
        self.t_sup = np.full(m, np.nan)
        self.pairs = 0
        self.prev: tuple[float, bool, np.ndarray, np.ndarray] | None = None  # t, use, x2dot_0, du of the last row

    def _joined(self, pos: dict[str, np.ndarray], use: np.ndarray):
        """Fold a block's law residual in and join it to the last row of the block before: (law, t, use,
        x2dot_0, du, dt), or None when there is nothing to pair."""
        if not self.fields_ok or isinstance(self.law, str) or not len(use):
            return None
        law = self.law
        self.used += int(use.sum())
        if use.any():
            sub = {f: pos[f][use] for f in POSITION_FIELDS}
            self.res = float(np.maximum(self.res, _law_residual(sub, law, np.ones(len(sub["e1"]), bool))))
            self.x2max = float(np.maximum(self.x2max, np.max(np.abs(sub["x2dot_0"]))))
        t, x2, du = np.asarray(pos["t"], float), pos["x2dot_0"], pos["du"]
        if self.prev is not None:
            t0, u0, x0, d0 = self.prev
            t, use = np.concatenate([[t0], t]), np.concatenate([[u0], use])
            x2, du = np.concatenate([x0[None], x2]), np.concatenate([d0[None], du])
        self.prev = (float(t[-1]), bool(use[-1]), np.array(x2[-1]), np.array(du[-1]))
        if len(t) < 2:
            return None
        dt = np.diff(t)
        return law, t, use, x2, du, dt

    def add(self, pos: dict[str, np.ndarray], use: np.ndarray) -> None:
        """One block of consecutive /control/position rows (fields of POSITION_FIELDS and t)."""
        joined = self._joined(pos, use)
        if joined is None:
            return
        law, t, use, x2, du, dt = joined
        ok = (dt > 0) & (dt <= 1.5 * self.step) & use[:-1] & use[1:]
        d = x2[1:] - x2[:-1] - du[:-1] @ law.gbar.T
        self.pairs += int(ok.sum())
        _first_max(self.sup, self.t_sup, np.abs(d[ok]), t[:-1][ok])

    def result(self) -> Theorem1Check:
        if not self.fields_ok:
            return _skip("the log has no x2dot_0 / du / e2 / P on /control/position (not an SP-PGC run)")
        if isinstance(self.law, str):
            return _skip(self.law)
        if self.used < 2:
            return _skip("fewer than two controller samples in the phases with a reference")
        scale = 1.0 + self.x2max
        if not self.res <= 1e-6 * scale:
            return _skip(f"the gains found ({self.law.source}) do not reproduce the logged du: residual "
                         f"{self.res:.3g} m/s^2")
        if not self.pairs:
            return _skip("no consecutive controller samples")
        return _outcome(self.sup, self.t_sup, self.pairs, self.law, self.names, self.where)


DT_GROUPS_MAX = 4096
"""Distinct sample times a one-pass check keeps apart; a log with more (irregular times) is read twice."""


def median_of_counts(counts: dict[float, int]) -> float:
    """np.median of the values counted in ``counts`` (value -> how many), 0.0 if none."""
    if not counts:
        return 0.0
    vals = np.array(sorted(counts))
    cum = np.cumsum([counts[v] for v in vals.tolist()])
    n = int(cum[-1])

    def at(i: int) -> float:
        return float(vals[int(np.searchsorted(cum, i, side="right"))])

    return at(n // 2) if n % 2 else float(np.mean(np.array([at(n // 2 - 1), at(n // 2)])))


def count_steps(counts: dict[float, int], dt: np.ndarray) -> None:
    """Add the sample times ``dt`` to the counts of each distinct value."""
    if len(dt):
        u, c = np.unique(dt, return_counts=True)
        for v, k in zip(u.tolist(), c.tolist(), strict=True):
            counts[v] = counts.get(v, 0) + k


class Theorem1Grouped(Theorem1Running):
    """Theorem1Running in one pass: the median step is known only at the end, so the pairs are folded per
    distinct sample time (count, first max per axis and its time) and the ones within 1.5 steps are combined
    at the end: the same pairs and sup as the whole-array check. ``too_many`` says the times were too irregular
    to keep apart (more than DT_GROUPS_MAX distinct values)."""

    def __init__(self, law: LawFlown | str, fields_ok: bool, names: list[str], where: str) -> None:
        super().__init__(law, fields_ok, 0.0, names, where)
        self.steps: dict[float, int] = {}  # every positive sample time of the stream -> count
        self.groups: dict[float, tuple[int, np.ndarray, np.ndarray]] = {}  # dt -> pairs, sup, t_sup
        self.too_many = False

    def add(self, pos: dict[str, np.ndarray], use: np.ndarray) -> None:
        joined = self._joined(pos, use)
        if joined is None:
            return
        law, t, use, x2, du, dt = joined
        count_steps(self.steps, dt[dt > 0])
        ok = (dt > 0) & use[:-1] & use[1:]
        if not ok.any():
            return
        d = np.abs(x2[1:][ok] - x2[:-1][ok] - du[:-1][ok] @ law.gbar.T)
        tk, dk = t[:-1][ok], dt[ok]
        u, inv = np.unique(dk, return_inverse=True)
        for g, v in enumerate(u.tolist()):
            sel = inv == g if len(u) > 1 else slice(None)
            n, sup, t_sup = self.groups.get(v) or (0, np.full(d.shape[1], -np.inf), np.full(d.shape[1], np.nan))
            _first_max(sup, t_sup, d[sel], tk[sel])
            self.groups[v] = (n + int(np.count_nonzero(sel)) if len(u) > 1 else n + len(tk), sup, t_sup)
        self.too_many = self.too_many or len(self.groups) > DT_GROUPS_MAX or len(self.steps) > DT_GROUPS_MAX

    def result(self) -> Theorem1Check:
        step = median_of_counts(self.steps)
        m = len(self.names)
        self.sup, self.t_sup, self.pairs = np.full(m, -np.inf), np.full(m, np.nan), 0
        for v in sorted(self.groups):
            if not v <= 1.5 * step:
                continue
            n, sup, t_sup = self.groups[v]
            self.pairs += n
            for k in range(m):  # as np.argmax over all the pairs in time order: the first NaN, else the first max
                a, ta, b, tb = self.sup[k], self.t_sup[k], sup[k], t_sup[k]
                if np.isnan(b) and (not np.isnan(a) or tb < ta) or (not np.isnan(a) and not np.isnan(b)
                                                                    and (b > a or (b == a and tb < ta))):
                    self.sup[k], self.t_sup[k] = b, tb
        return super().result()
