"""The time-varying bound eps(t) from the certified corridor: the paper's k(t) = b(t) - p_d(t) - d_q, flyable.

The planner's tube (planner.Plan.tube) gives, along the track, the allowed error each side per axis,
k(t) = b(t) - p_d(t) - d_q >= eps + delta. It jumps at every segment junction (the box changes), so the
barrier cannot follow it as it is: the time-varying law (spgc_drone.control.tvblf) needs eps(t) C^2 with a
bounded eps_dot and eps_ddot. Per axis and side, on the control grid (dt = 1 / rate):

    k~(t)  = min(k(t) - V dt, eps_max)        V = max ||v_d||: k may dip by V dt / 2 between samples
    g(t)   = min_s (k~(s) + r |t - s|)        the largest r-Lipschitz function under k~ (rate |eps_dot| <= r)
    G(t)   = min_{|s - t| <= h} g(s)          erosion over the smoothing window
    eps(t) = (G * psi)(t)                     raised-cosine kernel psi of half-width h

Every G(s) in t's window is at most g(t), so eps <= g <= k~ <= k sample by sample; eps stays r-Lipschitz and
|eps_ddot| <= 2 r / h. Outside the track (climb, capture, hold, descent) k is the mission's eps (the floor,
what the climb's and the descent's certificates prove), and so eps = floor there. The schedule is then proved
on its own: every position within [-eps_lo(t), eps_hi(t)] of p_d(t), grown by d_q, is certified free against
the real obstacle shapes (the box moves at most V + sqrt(m) r per second, the Lipschitz constant between
samples, as certificate.py argues for a constant eps). A schedule that does not prove is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spgc_drone.planning.planner import PlanError, PlanFailure


@dataclass(frozen=True)
class CorridorBound:
    """The mission's ``bound: corridor``: rate r (m/s, the largest |eps_dot|), smoothing half-width h (s),
    and eps_max (m; None: the corridor's k wherever it is wider)."""

    rate: float = 0.25
    window: float = 0.5
    eps_max: float | None = None


@dataclass(frozen=True, eq=False)
class BoundSchedule:
    """eps_lo, eps_hi (N, m) on t_k = k / rate_hz of the whole-flight plan time, with their first and second
    derivatives; ``min_margin``: the proved margin (m) of the moving box, grown by d_q, to every obstacle."""

    rate_hz: float
    lo: np.ndarray
    hi: np.ndarray
    lo_dot: np.ndarray
    hi_dot: np.ndarray
    lo_ddot: np.ndarray
    hi_ddot: np.ndarray
    min_margin: float
    message: str

    def __post_init__(self) -> None:
        rows = np.stack([self.lo, self.hi, self.lo_dot, self.hi_dot, self.lo_ddot, self.hi_ddot], axis=1)
        object.__setattr__(self, "_rows", rows)

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.lo.shape[0]) / self.rate_hz

    def at(self, sigma: float, r: float = 1.0, r_dot: float = 0.0) -> tuple:
        """The bound at plan time sigma (nearest grid point), flown at plan rate r = d sigma / dt (a warp):
        eps_dot = eps' r, eps_ddot = eps'' r^2 + eps' r_dot. Six lists of m floats."""
        k = min(max(int(round(sigma * self.rate_hz)), 0), self.lo.shape[0] - 1)
        row = self._rows[k]  # type: ignore[attr-defined]
        if r == 1.0 and r_dot == 0.0:
            return tuple(row.tolist())
        lo, hi, lo1, hi1, lo2, hi2 = row
        return (lo.tolist(), hi.tolist(), (lo1 * r).tolist(), (hi1 * r).tolist(),
                (lo2 * r * r + lo1 * r_dot).tolist(), (hi2 * r * r + hi1 * r_dot).tolist())

    def track_min(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Per axis, the smallest eps_lo and eps_hi over plan times [t0, t1]."""
        t = self.t
        sel = (t >= t0) & (t <= t1)
        return self.lo[sel].min(axis=0), self.hi[sel].min(axis=0)


def lipschitz_envelope(k: np.ndarray, r: float, dt: float) -> np.ndarray:
    """g_i = min_j (k_j + r dt |i - j|) along axis 0: the largest r-Lipschitz function under k (two scans)."""
    s = (np.arange(k.shape[0]) * (r * dt))[:, None]
    fwd = s + np.minimum.accumulate(k - s, axis=0)
    bwd = -s + np.minimum.accumulate((k + s)[::-1], axis=0)[::-1]
    return np.minimum(fwd, bwd)


def smooth_under(g: np.ndarray, half: int) -> np.ndarray:
    """Erosion over +-half samples, then the raised-cosine average over the same window: at most g pointwise."""
    from scipy import ndimage  # here: a simulator loading a mission never needs scipy

    if half < 1:
        return g.copy()
    G = ndimage.minimum_filter1d(g, size=2 * half + 1, axis=0, mode="nearest")
    j = np.arange(-half, half + 1)
    w = 1.0 + np.cos(np.pi * j / (half + 1))
    return ndimage.convolve1d(G, w / w.sum(), axis=0, mode="nearest")


def _raw_bound(flight_plan, t: np.ndarray, spec: CorridorBound, slack: float):
    """k~ per side on the grid: the track's tube less the sampling slack, capped; the floor elsewhere."""
    track = flight_plan.track
    n, m = t.size, track.eps_lo.size
    k_lo, k_hi = np.tile(track.eps_lo, (n, 1)), np.tile(track.eps_hi, (n, 1))
    ts, te = flight_plan.tracking_start, flight_plan.tracking_end
    sel = (t >= ts) & (t <= te)
    tl, th = track.tube(t[sel] - ts)
    k_lo[sel], k_hi[sel] = tl - slack, th - slack
    if spec.eps_max is not None:
        k_lo, k_hi = np.minimum(k_lo, spec.eps_max), np.minimum(k_hi, spec.eps_max)
    floor = np.concatenate([track.eps_lo, track.eps_hi])
    k = np.concatenate([k_lo, k_hi], axis=1)
    if np.any(k < floor[None] - 1e-12):
        raise PlanError(PlanFailure.TUBE, f"the corridor's k(t) falls under the mission's eps ({k.min():.4f} m): "
                        "no bound schedule at or above eps fits", "bound")
    return k, floor, sel, m


def corridor_bound(flight_plan, spec: CorridorBound, rate_hz: float) -> BoundSchedule:
    """The bound schedule of a whole-flight plan (module doc), proved, or PlanError (key ``bound``)."""
    dt = 1.0 / float(rate_hz)
    n = int(math.ceil(flight_plan.duration * rate_hz)) + 1
    t = np.arange(n) * dt
    track = flight_plan.track
    V = float(track.reference.speed_bound())
    k, floor, sel, m = _raw_bound(flight_plan, t, spec, V * dt)
    g = lipschitz_envelope(k, spec.rate, dt)
    eps = np.minimum(smooth_under(g, int(round(spec.window / dt))), g)
    eps[~sel] = floor  # off the track the bound is the floor the climb and the descent are certified for
    eps = np.maximum(eps, floor[None])  # rounding only: g >= floor, and the average of values >= floor
    d1 = np.gradient(eps, dt, axis=0)
    d2 = np.gradient(d1, dt, axis=0)
    margin, message = prove(flight_plan, t, eps[:, :m], eps[:, m:], V + math.sqrt(m) * spec.rate)
    if margin < 0:
        raise PlanError(PlanFailure.CERTIFICATE, f"the corridor bound is not certified free: {message}", "bound")
    return BoundSchedule(float(rate_hz), eps[:, :m], eps[:, m:], d1[:, :m], d1[:, m:], d2[:, :m], d2[:, m:],
                         margin, message)


def prove(flight_plan, t: np.ndarray, lo: np.ndarray, hi: np.ndarray, L: float) -> tuple[float, str]:
    """Lower bound of dist(p_d(t) + [-lo(t), hi(t)], obstacles) - d_q over the track, sampled on t and bridged
    between samples by the box's Lipschitz constant L (m/s); (bound, message)."""
    track = flight_plan.track
    ts, te = flight_plan.tracking_start, flight_plan.tracking_end
    sel = np.nonzero((t >= ts) & (t <= te))[0]
    p = flight_plan.reference.evaluate(t[sel])[0]
    d, _ = track.world.box_distance(p - lo[sel], p + hi[sel])
    g = d - track.d_q
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    lb = 0.5 * (g[:-1] + g[1:] - L * dt) if g.size > 1 else g
    k = int(np.argmin(lb))
    where = f"t = {t[sel][k]:.3f} s, p_d = {np.round(p[k], 3).tolist()}"
    bound = float(lb[k])
    if bound >= 0:
        return bound, (f"certified: the corridor bound's box, grown by d_q, keeps >= {bound:.4f} m "
                       f"(tightest near {where})")
    return bound, f"margin bound {bound:.4f} m < 0 near {where}"
