"""Continuous-time safety certificate of a reference against the real obstacle shapes.

Claim proved: for every t in [t0, t1], every position p with -eps_lo <= p - p_d(t) <= eps_hi (per axis), grown
by the vehicle radius d_q (a ball), touches no obstacle and stays inside the world box.

How: the set of allowed positions at time t is the box Q(t) = p_d(t) + [-eps_lo, eps_hi]. Its exact Euclidean
distance to each real obstacle (box, sphere, cylinder) and to the walls is computed in closed form
(World.box_distance). The margin g(t) = dist(Q(t), obstacles) - d_q is 1-Lipschitz in the translation p_d,
hence |dg/dt| <= V with V an upper bound of ||v_d|| (the hodograph hull for Bezier references). Between two
samples t_k, t_k+1 = t_k + dt: g(t) >= (g_k + g_k+1 - V dt) / 2. That lower bound, not the samples, is what
must be positive; intervals where it is not are subdivided before giving up.

Piecewise Bezier references get a cheaper exact first pass: segment j's curve lies in the box spanned by its
control points (convex hull), so if that hull box grown by eps is d_q away from everything, the whole
segment is proved at once. Only segments failing that test are sampled as above.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, cast

import numpy as np

from spgc_drone.planning.world import WALL, World


class Reference(Protocol):
    @property
    def duration(self) -> float: ...

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...


class BoundedReference(Reference, Protocol):
    def speed_bound(self, t0: float, t1: float) -> float:
        """An upper bound of ||v_d|| on [t0, t1]."""
        ...


class PiecewiseReference(BoundedReference, Protocol):
    """A piecewise Bezier reference (planning.bezier): its knots and control points."""

    knots: np.ndarray
    ctrl: np.ndarray

    def segment_of(self, t: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class Certificate:
    """Result of certify(): ok, the proved lower bound of the margin (m), and where the margin is smallest.

    min_margin is min over t of dist(Q(t), obstacles) - d_q (a rigorous lower bound); t_worst/p_worst are the
    sample time and p_d there with the smallest sampled margin; axis is the axis along which the nearest
    obstacle (or wall) lies from p_worst; obstacle the index of that obstacle (-1: a wall).
    """

    ok: bool
    min_margin: float
    t_worst: float
    p_worst: np.ndarray
    axis: int
    message: str
    obstacle: int = WALL
    samples: int = 0


def _margins(
    reference: Reference, world: World, t: np.ndarray, eps_lo: np.ndarray, eps_hi: np.ndarray, d_q: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = reference.evaluate(t)[0]
    d, j = world.box_distance(p - eps_lo, p + eps_hi)
    return d - d_q, j, p


@dataclass
class _Worst:
    bound: float = np.inf
    g_min: float = np.inf
    t: float = 0.0
    p: np.ndarray | None = None
    obstacle: int = WALL
    samples: int = 0

    def sample(self, g: np.ndarray, j: np.ndarray, t: np.ndarray, p: np.ndarray) -> None:
        k = int(g.argmin())
        if g[k] < self.g_min:
            self.g_min, self.t, self.p, self.obstacle = float(g[k]), float(t[k]), p[k], int(j[k])
        self.samples += t.size


def _sampled(
    reference: Reference,
    world: World,
    eps_lo: np.ndarray,
    eps_hi: np.ndarray,
    d_q: float,
    t0: float,
    t1: float,
    V: float,
    resolution: float,
    max_refine: int,
    worst: _Worst,
) -> float:
    """Lipschitz-sampled lower bound of the margin on [t0, t1] (updates ``worst``); negative = not proved."""
    V = max(V, 1e-9)
    n = int(np.clip(np.ceil((t1 - t0) * V / resolution), 1, 200_000)) + 1
    t = np.linspace(t0, t1, n)
    g, idx, p = _margins(reference, world, t, eps_lo, eps_hi, d_q)
    worst.sample(g, idx, t, p)
    if g.min() < 0:
        return float(g.min())
    dt = (t1 - t0) / (n - 1)
    lb = 0.5 * (g[:-1] + g[1:] - V * dt) if n > 1 else g
    bound = float(lb.min())
    if bound >= 0:
        return bound
    # refine only the intervals whose bound is not yet positive; keep the smallest retired bound
    good_min = float(lb[lb >= 0].min(initial=np.inf))
    starts, width, sub = t[:-1][lb < 0], dt, 16
    for _ in range(max_refine):
        width /= sub
        tt = (starts[:, None] + width * np.arange(sub + 1)[None]).reshape(-1)
        gg, jj, pp = _margins(reference, world, tt, eps_lo, eps_hi, d_q)
        worst.sample(gg, jj, tt, pp)
        if gg.min() < 0:
            return float(gg.min())
        gg = gg.reshape(-1, sub + 1)
        llb = 0.5 * (gg[:, :-1] + gg[:, 1:] - V * width)
        good_min = min(good_min, float(llb[llb >= 0].min(initial=np.inf)))
        bad = llb < 0
        if not bad.any():
            return good_min
        starts = (starts[:, None] + width * np.arange(sub)[None])[bad]
        bound = float(llb.min())
    return bound


def certify(
    reference: Reference,
    world: World,
    eps_lo,
    eps_hi,
    d_q: float,
    t0: float = 0.0,
    t1: float | None = None,
    *,
    speed_bound: float | None = None,
    resolution: float = 0.01,
    max_refine: int = 4,
) -> Certificate:
    """Prove that the eps box around p_d(t), grown by d_q, is collision-free for all t in [t0, t1].

    ``speed_bound`` (an upper bound of ||v_d|| on [t0, t1]) defaults to ``reference.speed_bound``;
    ``resolution`` is the distance p_d may travel between samples (the bound loses at most half of it).
    Certificate.min_margin is the proved lower bound of dist(eps box, obstacles) - d_q over [t0, t1].
    """
    m = world.dim
    eps_lo = np.broadcast_to(np.asarray(eps_lo, float), (m,))
    eps_hi = np.broadcast_to(np.asarray(eps_hi, float), (m,))
    t1 = reference.duration if t1 is None else float(t1)
    worst = _Worst()
    bounds: list[float] = []
    hull_worst = (t0, WALL)
    if hasattr(reference, "ctrl") and hasattr(reference, "knots") and speed_bound is None:
        piecewise = cast(PiecewiseReference, reference)
        knots, ctrl = piecewise.knots, piecewise.ctrl
        j0, j1 = piecewise.segment_of(np.array([t0, t1]))
        segs = np.arange(j0, j1 + 1)
        hlo, hhi = ctrl[segs].min(axis=1) - eps_lo, ctrl[segs].max(axis=1) + eps_hi
        d, idx = world.box_distance(hlo, hhi)
        hull = d - d_q
        for k, j in enumerate(segs):
            if hull[k] >= 0:
                bounds.append(float(hull[k]))
                if hull[k] < worst.bound:  # kept apart from the sampled worst, which it must not overwrite
                    worst.bound, hull_worst = float(hull[k]), (float(knots[j]), int(idx[k]))
                continue
            a, b = max(t0, float(knots[j])), min(t1, float(knots[j + 1]))
            V = piecewise.speed_bound(a, b)
            bounds.append(
                _sampled(reference, world, eps_lo, eps_hi, d_q, a, b, V, resolution, max_refine, worst)
            )
        if worst.g_min == np.inf:  # no segment needed sampling: report the tightest hull
            worst.g_min = worst.bound
            worst.t, worst.obstacle = hull_worst
            worst.p = reference.evaluate(np.array([worst.t]))[0][0]
    else:
        if speed_bound is None:
            if not hasattr(reference, "speed_bound"):
                raise TypeError("certify: the reference has no speed_bound(); pass speed_bound=")
            speed_bound = cast(BoundedReference, reference).speed_bound(t0, t1)
        bounds.append(
            _sampled(
                reference,
                world,
                eps_lo,
                eps_hi,
                d_q,
                t0,
                t1,
                float(speed_bound),
                resolution,
                max_refine,
                worst,
            )
        )
    bound = min(bounds)
    g_min = worst.g_min
    ok = bound >= 0 and g_min >= 0
    p_worst, t_worst, worst_obs = worst.p, worst.t, worst.obstacle
    assert p_worst is not None  # every path above samples, or takes the tightest hull's point
    near = world.nearest_point(p_worst, worst_obs)
    axis = int(np.argmax(np.abs(near - p_worst)))
    what = (
        "world wall"
        if worst_obs == WALL
        else f"obstacle {worst_obs} ({type(world.obstacles[worst_obs]).__name__})"
    )
    where = f"t = {t_worst:.3f} s, p_d = {np.round(p_worst, 3).tolist()}"
    if ok:
        msg = (
            f"certified: margin >= {bound:.4f} m for t in [{t0:.2f}, {t1:.2f}] s "
            f"(tightest near {where}, {what})"
        )
    elif g_min < 0:
        msg = (
            f"collision possible at {where}: the eps box grown by d_q = {d_q} m reaches {what} by "
            f"{-g_min:.4f} m (axis {'xyz'[axis]})"
        )
    else:
        msg = f"not proved: margin bound {bound:.4f} m < 0 near {where} ({what}); samples are positive"
    return Certificate(ok, min(bound, g_min), t_worst, p_worst, axis, msg, worst_obs, worst.samples)
