"""The whole flight as one certified reference: take-off climb, capture, the track, hold, descent to a landing spot.

The track (``planner.plan``) runs from the mission's start to its goal. The flight around it is built here:

    climb    ground point below the start -> start      (vertical, rest to rest)
    capture  at the start, for ``capture_time``          (the climb's transient settles before the track)
    track    the certified plan, start -> goal
    hold     at the goal, for ``hold_time``
    descent  goal -> landing spot, the ground point below the goal (vertical, rest to rest)

Each vertical leg is the one-segment rest-to-rest minimum-snap curve (a degree-7 Bezier whose control points
are four copies of each end: p_d, v_d, a_d, j_d are zero at both ends), so the whole reference is one C^3
PiecewiseBezier of degree 7 and every junction is at rest.

Certificate: the same claim as the track's (every position within eps of p_d(t), grown by d_q, touches no
obstacle), proved by ``certify`` on the climb and the descent against the world *without its floor*: the
vehicle's centre rests on the floor at both ends (ground contact is a take-off and a landing, not a
collision), while every obstacle, wall and the ceiling count. The capture and the hold sit at the track's end
points, which the track's certificate covers. A blocked column refuses the mission before arming.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from spgc_drone.planning.bezier import PiecewiseBezier
from spgc_drone.planning.certificate import Certificate, certify
from spgc_drone.planning.minsnap import DEGREE, Limits, time_scale
from spgc_drone.planning.planner import Plan, PlanError, PlanFailure
from spgc_drone.planning.world import World

FLOOR_DROP = 1.0e4
"""How far a floorless copy of the world moves its floor down (m): never the nearest surface."""

PHASES = ("takeoff", "capture", "track", "hold", "land")
"""The airborne phases of the whole-flight reference, in order (the companion's phase names)."""


def floorless(world: World) -> World:
    """The world with its floor (NED: bounds_hi z) moved far down; obstacles, walls and the ceiling kept."""
    hi = np.array(world.bounds_hi, float)
    hi[2] += FLOOR_DROP
    return dataclasses.replace(world, bounds_hi=hi)


def constant(p, duration: float) -> PiecewiseBezier:
    """A one-segment reference at rest at p for ``duration`` seconds."""
    p = np.asarray(p, float)
    return PiecewiseBezier(np.array([0.0, float(duration)]), np.repeat(p[None, None], DEGREE + 1, axis=1))


def vertical(p_from, p_to, limits: Limits) -> PiecewiseBezier:
    """Rest-to-rest straight leg p_from -> p_to: control points 4 x p_from then 4 x p_to (the 7th-order
    smoothstep), stretched in time to the limits (v, a, j; at least 0.5 s)."""
    a, b = np.asarray(p_from, float), np.asarray(p_to, float)
    half = (DEGREE + 1) // 2
    ctrl = np.concatenate([np.repeat(a[None], half, axis=0), np.repeat(b[None], half, axis=0)])[None]
    ref = PiecewiseBezier(np.array([0.0, 1.0]), ctrl)
    if float(np.linalg.norm(b - a)) < 1e-9:
        return ref.scaled(0.5)
    ref, alpha = time_scale(ref, limits)
    return ref if alpha >= 0.5 else ref.scaled(0.5 / alpha)


def concatenate(parts: list[PiecewiseBezier]) -> PiecewiseBezier:
    """One PiecewiseBezier running the parts one after another (each part's time starts at 0)."""
    knots, ctrl, t0 = [np.zeros(1)], [], 0.0
    for part in parts:
        if part.degree != DEGREE:
            raise ValueError(f"concatenate: expected degree {DEGREE} parts, found {part.degree}")
        knots.append(t0 + part.knots[1:])
        ctrl.append(part.ctrl)
        t0 += part.duration
    return PiecewiseBezier(np.concatenate(knots), np.concatenate(ctrl))


@dataclass(frozen=True, eq=False)
class FlightPlan:
    """The whole flight's reference and where each phase starts (s since the start of the climb).

    ``times`` (6,): starts of takeoff, capture, track, hold, land, and the end (the landing spot reached).
    """

    reference: PiecewiseBezier
    track: Plan
    times: np.ndarray
    takeoff_point: np.ndarray
    landing_spot: np.ndarray
    climb_certificate: Certificate
    descent_certificate: Certificate

    @property
    def duration(self) -> float:
        return self.reference.duration

    @property
    def tracking_start(self) -> float:
        return float(self.times[2])

    @property
    def tracking_end(self) -> float:
        return float(self.times[3])

    def phase_at(self, t: float) -> str:
        """The phase of the nominal flight at time t (after the end: 'land')."""
        k = int(np.searchsorted(self.times[1:5], t, side="right"))
        return PHASES[min(k, len(PHASES) - 1)]

    def tube(self, t) -> tuple[np.ndarray, np.ndarray]:
        """The track's allowed error (k_lo, k_hi) at whole-flight times t (clamped into the track)."""
        tt = np.clip(np.atleast_1d(np.asarray(t, float)) - self.tracking_start, 0.0, self.track.duration)
        return self.track.tube(tt)


def _refusal(failure: PlanFailure, what: str, key: str, cert: Certificate) -> PlanError:
    return PlanError(failure, f"{what} is not certified free: {cert.message}", key)


def plan_flight(
    track: Plan,
    ground_z: float,
    capture_time: float = 1.0,
    hold_time: float = 2.0,
    limits: Limits | None = None,
    resolution: float = 0.01,
) -> FlightPlan:
    """Wrap a certified track in its take-off climb, capture, hold and descent, or raise PlanError.

    ``ground_z`` is the floor (NED z of the vehicle's centre at rest). Refusals: PlanFailure.TAKEOFF (the
    column above the take-off point is not free, key 'start'), PlanFailure.LANDING (the landing spot below the
    goal or the column down to it is not free, key 'goal').
    """
    limits = Limits() if limits is None else limits
    p_start = track.reference.evaluate(np.array([0.0]))[0][0]
    p_goal = track.reference.evaluate(np.array([track.duration]))[0][0]
    takeoff = np.array([p_start[0], p_start[1], ground_z])
    landing = np.array([p_goal[0], p_goal[1], ground_z])
    for key, p in (("start", p_start), ("goal", p_goal)):
        if not p[2] < ground_z:
            raise PlanError(PlanFailure.TAKEOFF if key == "start" else PlanFailure.LANDING,
                            f"{key} z = {p[2]:.3f} m (NED) is not above the floor at z = {ground_z:.3f} m", key)
    parts = [vertical(takeoff, p_start, limits), constant(p_start, capture_time), track.reference,
             constant(p_goal, max(hold_time, 1e-3)), vertical(p_goal, landing, limits)]
    ref = concatenate(parts)
    times = np.concatenate([[0.0], np.cumsum([p.duration for p in parts])])
    world = floorless(track.world)
    climb = certify(ref, world, track.eps_lo, track.eps_hi, track.d_q, 0.0, float(times[1]), resolution=resolution)
    if not climb.ok:
        raise _refusal(PlanFailure.TAKEOFF, f"the take-off column from {np.round(takeoff, 3).tolist()} up to the "
                       "start", "start", climb)
    descent = certify(ref, world, track.eps_lo, track.eps_hi, track.d_q, float(times[4]), float(times[5]),
                      resolution=resolution)
    if not descent.ok:
        raise _refusal(PlanFailure.LANDING, f"the landing spot {np.round(landing, 3).tolist()} below the goal "
                       "(the descent column down to it)", "goal", descent)
    return FlightPlan(ref, track, times, takeoff, landing, climb, descent)


def descent_from(
    p, ground_z: float, world: World, eps_lo, eps_hi, d_q: float, limits: Limits | None = None,
    resolution: float = 0.01,
) -> tuple[PiecewiseBezier, Certificate]:
    """A vertical rest-to-rest descent from p to the floor below it, and its certificate (floorless world).

    For an interrupted flight: the companion descends along it only if ``certificate.ok``.
    """
    p = np.asarray(p, float)
    ref = vertical(p, np.array([p[0], p[1], ground_z]), Limits() if limits is None else limits)
    return ref, certify(ref, floorless(world), eps_lo, eps_hi, d_q, resolution=resolution)


def plan_mission_flight(mission, track: Plan | None = None, capture_time: float = 1.0) -> FlightPlan:
    """The whole flight of a loaded Mission (its track planned unless given); PlanError names file and line."""
    from spgc_drone.planning.planner import plan_mission

    track = plan_mission(mission) if track is None else track
    lim = mission.limits
    limits = lim if isinstance(lim, Limits) else Limits(lim.v_max, lim.a_max, lim.j_max)
    settings = getattr(mission, "planner", None)
    resolution = getattr(settings, "certificate_resolution", 0.01)
    try:
        return plan_flight(track, float(np.asarray(mission.world.bounds_hi, float)[2]), capture_time,
                           mission.duration_hold, limits, resolution)
    except PlanError as exc:
        line = mission.key_line(exc.key) if exc.key and hasattr(mission, "key_line") else None
        loc = f"{mission.path}:{line}" if line else f"{mission.path}"
        raise PlanError(exc.failure, f"{loc}: {exc.key}: mission refused: {exc}", exc.key) from None
