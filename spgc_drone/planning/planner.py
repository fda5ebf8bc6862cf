"""The tube planner (paper Section II-B, Assumption 1, Section V-B): world -> certified reference and tube.

Pipeline: obstacles -> axis-aligned bounding boxes grown by the allowed-position box Q = [-(eps_lo + d_q),
eps_hi + d_q] plus a design margin delta (L-infinity, so a box stays a box) -> grid search and line-of-sight
shortcut (with an extra front-end clearance that keeps segments off the faces, relaxed if no path is found)
-> one free box per piece, grown face by face -> minimum-snap C^3 piecewise Bezier with control points in
the boxes -> exact uniform time scaling to v, a, j limits -> certificate against the real shapes.

Tube (Section V-B): in segment j the reachable-set box is W_j = B_j + Q + [-delta, delta], with per-axis
boundary b(t) and allowed error k(t) = b(t) - p_d(t) - d_q on both sides; by construction k >= eps + delta.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from spgc_drone.planning.bezier import PiecewiseBezier
from spgc_drone.planning.certificate import Certificate, certify
from spgc_drone.planning.corridor import CorridorError, build_corridor
from spgc_drone.planning.frontend import MAX_GRID_NODES, find_path, grid_nodes, points_free
from spgc_drone.planning.minsnap import Limits, TrajectoryError, allocate_times, solve_min_snap, time_scale
from spgc_drone.planning.world import WALL, World


class PlanFailure(Enum):
    START_BLOCKED = "start_blocked"
    GOAL_BLOCKED = "goal_blocked"
    WAYPOINT_BLOCKED = "waypoint_blocked"
    UNREACHABLE = "unreachable"
    CERTIFICATE = "certificate"
    TUBE = "tube"
    TRAJECTORY = "trajectory"
    TAKEOFF = "takeoff"
    LANDING = "landing"


MAX_DURATION = 3600.0
"""Longest reference (s) the planner hands over: limits that slow it beyond this are refused, not planned."""


class PlanError(ValueError):
    """The mission is refused before take-off: why, and which mission key it concerns."""

    def __init__(self, failure: PlanFailure, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.failure = failure
        self.key = key


@dataclass(frozen=True)
class PlannerSettings:
    """Front-end grid (m), finer fallback grid, front-end clearance (m) and design margin delta (m)."""

    grid: float = 0.5
    fine_grid: float = 0.25
    clearance: float = 0.15
    margin: float = 0.03
    certificate_resolution: float = 0.01

    def levels(self) -> tuple[tuple[float, float, bool], ...]:
        """(grid, clearance, gap lines) attempts from fast to thorough; the last one decides 'unreachable'.

        The last level adds grid lines through every passage narrower than the grid (frontend.gap_lines), so a
        slot a few centimetres wider than the vehicle needs is found without a fine grid everywhere.
        """
        c = self.clearance
        return (
            (self.grid, c, False),
            (self.fine_grid, c, False),
            (self.fine_grid, c / 3.0, False),
            (self.fine_grid, 0.0, True),
        )


@dataclass(frozen=True)
class PlanTimings:
    """Wall-clock seconds spent in each stage (reporting only; nothing in the loop depends on them)."""

    frontend: float
    corridor: float
    trajectory: float
    certificate: float
    total: float


@dataclass(frozen=True, eq=False)
class Plan:
    """A certified reference p_d(t) with its tube.

    corridor_lo/hi (S, m): boxes B_j holding segment j of p_d; tube_lo/hi (S, m): the boundaries b of W_j.
    tube_margin_lo/hi (m,): min over t of k(t) - eps per axis and side (>= delta > 0 for an accepted plan).
    """

    reference: PiecewiseBezier
    world: World
    eps_lo: np.ndarray
    eps_hi: np.ndarray
    d_q: float
    path: np.ndarray
    corridor_lo: np.ndarray
    corridor_hi: np.ndarray
    tube_lo: np.ndarray
    tube_hi: np.ndarray
    certificate: Certificate
    tube_margin_lo: np.ndarray
    tube_margin_hi: np.ndarray
    timings: PlanTimings
    grid: float
    clearance: float
    time_scale: float
    settings: PlannerSettings = field(default_factory=PlannerSettings)

    @property
    def duration(self) -> float:
        return self.reference.duration

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.reference.evaluate(t)

    def bounds(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Reachable-set boundary b(t), lower and upper, (N, m) each."""
        seg = self.reference.segment_of(np.clip(np.atleast_1d(np.asarray(t, float)), 0, self.duration))
        return self.tube_lo[seg], self.tube_hi[seg]

    def tube(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Allowed error each side, k_lo = p_d - b_lo - d_q and k_hi = b_hi - p_d - d_q, (N, m), positive."""
        p = self.reference.evaluate(t)[0]
        b_lo, b_hi = self.bounds(t)
        return p - b_lo - self.d_q, b_hi - p - self.d_q

    @property
    def length(self) -> float:
        """Arc length of p_d (m), from 20 samples per second of flight."""
        t = np.linspace(0.0, self.duration, max(200, int(20 * self.duration)))
        return float(np.linalg.norm(np.diff(self.reference.evaluate(t)[0], axis=0), axis=1).sum())

    @property
    def min_tube_margin(self) -> np.ndarray:
        """Per axis, min over t and both sides of k(t) - eps (m)."""
        return np.minimum(self.tube_margin_lo, self.tube_margin_hi)


def _grown(world: World, q_lo: np.ndarray, q_hi: np.ndarray, extra: float) -> tuple[np.ndarray, ...]:
    """C-space for the reference point: AABBs grown by -Q (see module doc) and the world shrunk by Q."""
    lo, hi = world.aabbs
    return (
        lo - q_hi - extra,
        hi + q_lo + extra,
        world.bounds_lo + q_lo + extra,
        world.bounds_hi - q_hi - extra,
    )


def tube_margins(
    ref: PiecewiseBezier,
    tube_lo: np.ndarray,
    tube_hi: np.ndarray,
    d_q: float,
    eps_lo: np.ndarray,
    eps_hi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact min over t of k - eps per axis and side, from the control-point hull of each segment."""
    c = ref.ctrl
    k_lo = (c.min(axis=1) - tube_lo - d_q).min(axis=0)
    k_hi = (tube_hi - c.max(axis=1) - d_q).min(axis=0)
    return k_lo - eps_lo, k_hi - eps_hi


def plan(
    world: World,
    start,
    goal,
    eps_lo,
    eps_hi,
    d_q: float,
    limits: Limits | None = None,
    waypoints=None,
    settings: PlannerSettings | None = None,
) -> Plan:
    """Plan a certified rest-to-rest reference from start through waypoints to goal, or raise PlanError."""
    t_start = time.perf_counter()
    limits = Limits() if limits is None else limits
    settings = PlannerSettings() if settings is None else settings
    m = world.dim
    eps_lo = np.broadcast_to(np.asarray(eps_lo, float), (m,)).copy()
    eps_hi = np.broadcast_to(np.asarray(eps_hi, float), (m,)).copy()
    q_lo, q_hi = eps_lo + d_q + settings.margin, eps_hi + d_q + settings.margin
    wps = np.zeros((0, m)) if waypoints is None else np.asarray(waypoints, float).reshape(-1, m)
    points = np.vstack([np.asarray(start, float), wps, np.asarray(goal, float)])
    for name, v in (("start, waypoints, goal", points), ("eps_lo", eps_lo), ("eps_hi", eps_hi), ("d_q", d_q)):
        if not np.all(np.isfinite(v)):  # a NaN would pass every comparison below and reach the solver
            raise ValueError(f"plan: {name}: expected finite numbers, found {np.asarray(v).tolist()}")

    lo, hi, wlo, whi = _grown(world, q_lo, q_hi, 0.0)
    _check_free(world, points, lo, hi, wlo, whi, eps_lo, eps_hi, d_q + settings.margin)
    found, t_front, t_corr = _search(world, points, settings, limits, q_lo, q_hi, (lo, hi, wlo, whi))
    if found is None:
        raise _unreachable(settings, q_lo, q_hi, eps_lo, eps_hi, d_q)
    h, cl, path, pts, fixed, blo, bhi, ref = found
    ref, alpha = time_scale(ref, limits)
    if not ref.duration <= MAX_DURATION:
        raise PlanError(
            PlanFailure.TRAJECTORY,
            f"the limits {limits.v_max:g} m/s, {limits.a_max:g} m/s^2, {limits.j_max:g} m/s^3 stretch this "
            f"{np.linalg.norm(np.diff(pts, axis=0), axis=1).sum():.1f} m path to {ref.duration:.3g} s: expected "
            f"a reference of at most {MAX_DURATION:.0f} s (larger limits)",
            "limits",
        )
    t_traj = time.perf_counter()

    tube_lo, tube_hi = blo - q_lo, bhi + q_hi
    m_lo, m_hi = tube_margins(ref, tube_lo, tube_hi, d_q, eps_lo, eps_hi)
    cert = certify(ref, world, eps_lo, eps_hi, d_q, resolution=settings.certificate_resolution)
    t_end = time.perf_counter()
    timings = PlanTimings(
        t_front - t_start, t_corr - t_front, t_traj - t_corr, t_end - t_traj, t_end - t_start
    )
    result = Plan(
        ref,
        world,
        eps_lo,
        eps_hi,
        d_q,
        path,
        blo,
        bhi,
        tube_lo,
        tube_hi,
        cert,
        m_lo,
        m_hi,
        timings,
        h,
        cl,
        alpha,
        settings,
    )
    check(result)
    return result


def _check_free(world: World, points: np.ndarray, lo, hi, wlo, whi, eps_lo: np.ndarray, eps_hi: np.ndarray,
                grow: float) -> None:
    """Refuse a start, waypoint or goal whose eps box grown by d_q + margin (``grow``) touches the world."""
    free = points_free(points, lo, hi, wlo, whi)
    if free.all():
        return
    i = int(np.nonzero(~free)[0][0])
    d, j = world.box_distance(points[i : i + 1] - eps_lo, points[i : i + 1] + eps_hi)
    what = "the world wall" if j[0] == WALL else f"obstacle {int(j[0])}"
    if i == 0:
        kind, key = PlanFailure.START_BLOCKED, "start"
    elif i == len(points) - 1:
        kind, key = PlanFailure.GOAL_BLOCKED, "goal"
    else:
        kind, key = PlanFailure.WAYPOINT_BLOCKED, f"waypoints[{i - 1}]"
    raise PlanError(
        kind,
        f"{key} {np.round(points[i], 3).tolist()} is too close to {what}: the eps box grown "
        f"by d_q + margin needs {grow:.3f} m of clearance, it has "
        f"{d[0]:.3f} m",
        key,
    )


def _search(world: World, points: np.ndarray, settings: PlannerSettings, limits: Limits, q_lo: np.ndarray,
            q_hi: np.ndarray, grown: tuple):
    """The front end, level by level (grid, clearance, gaps): the first path whose corridor holds a C^3 reference.

    Returns ((h, clearance, path, corridor points, fixed, box lo, box hi, reference) or None, and the times the
    last level's corridor started and ended); a path without a fitting reference at every level is refused.
    """
    lo, hi, wlo, whi = grown
    qp_error = ""
    t_front = t_corr = time.perf_counter()
    for h, cl, gaps in settings.levels():
        glo, ghi, gwlo, gwhi = _grown(world, q_lo, q_hi, cl)
        if cl > 0 and not points_free(points, glo, ghi, gwlo, gwhi).all():
            continue
        if grid_nodes(gwlo, gwhi, h) > MAX_GRID_NODES:
            raise PlanError(
                PlanFailure.UNREACHABLE,
                f"a {h} m search grid over this world needs {grid_nodes(gwlo, gwhi, h):.3g} nodes, more than the "
                f"{MAX_GRID_NODES:,} the planner holds: a coarser planner grid is needed",
                "planner",
            )
        res = find_path(points, gwlo, gwhi, glo, ghi, h, gaps=gaps)
        if res is None:
            continue
        t_front = time.perf_counter()
        try:
            pts, fixed, blo, bhi = build_corridor(res[0], res[1], lo, hi, wlo, whi)
        except CorridorError:
            continue
        t_corr = time.perf_counter()
        try:  # a corridor with a too thin junction can make the QP infeasible: try the next level
            ref = solve_min_snap(pts, allocate_times(pts, limits), blo, bhi, fixed)
        except TrajectoryError as exc:
            qp_error = str(exc)
            continue
        return (h, cl, res[0], pts, fixed, blo, bhi, ref), t_front, t_corr
    if qp_error:
        raise PlanError(
            PlanFailure.TRAJECTORY,
            f"a path exists but no C^3 reference fit its box corridor at any front-end level ({qp_error}); "
            "a planner limitation, not a proof that the goal is unreachable",
            "goal",
        )
    return None, t_front, t_corr


def _unreachable(settings: PlannerSettings, q_lo: np.ndarray, q_hi: np.ndarray, eps_lo: np.ndarray,
                 eps_hi: np.ndarray, d_q: float) -> PlanError:
    h = settings.levels()[-1][0]
    need = q_lo + q_hi  # the eps box grown by d_q + margin, per axis: the narrowest passage it fits
    return PlanError(
        PlanFailure.UNREACHABLE,
        f"goal unreachable: no path keeps eps_lo = {eps_lo.tolist()}, eps_hi = {eps_hi.tolist()} "
        f"plus d_q = {d_q} m and margin {settings.margin} m from every obstacle (grid {h} m, plus lines "
        f"through the narrower gaps); a passage must be at least "
        + " x ".join(f"{w:.3f}" for w in need)
        + " m wide (x, y, z: eps_lo + eps_hi + 2 (d_q + margin)): a smaller eps or a wider passage is needed",
        "goal",
    )


def check(p: Plan) -> None:
    """Refuse (raise PlanError) a plan whose certificate failed or whose tube is narrower than eps."""
    if not p.certificate.ok:
        raise PlanError(PlanFailure.CERTIFICATE, f"certificate failed: {p.certificate.message}")
    for side, marg in (("lower", p.tube_margin_lo), ("upper", p.tube_margin_hi)):
        if np.any(marg < 0):
            ax = int(np.argmin(marg))
            raise PlanError(
                PlanFailure.TUBE,
                f"tube narrower than eps on the {side} side of axis {'xyz'[ax]} by {-marg[ax]:.4f} m",
            )


def plan_mission(mission) -> Plan:
    """Plan a loaded Mission (spgc_drone.mission). PlanError messages name the mission file and key line."""
    settings = getattr(mission, "planner", None) or PlannerSettings()
    if mission.eps_lo is None and getattr(mission, "eps_auto", False):
        raise PlanError(PlanFailure.TUBE, f"{mission.path}: eps: auto: no bound yet (spgc envelope finds it; "
                        "spgc fly and spgc plan do so first)", "eps")
    lim = mission.limits
    limits = lim if isinstance(lim, Limits) else Limits(lim.v_max, lim.a_max, lim.j_max)
    try:
        return plan(
            mission.world,
            mission.start,
            mission.goal,
            mission.eps_lo,
            mission.eps_hi,
            mission.d_q,
            limits,
            mission.waypoints,
            settings,
        )
    except PlanError as exc:
        line = mission.key_line(exc.key) if exc.key and hasattr(mission, "key_line") else None
        loc = f"{mission.path}:{line}" if line else f"{mission.path}"
        key = f" {exc.key}:" if exc.key else ""
        raise PlanError(exc.failure, f"{loc}:{key} mission refused: {exc}", exc.key) from None
