"""A campaign case and its row: the scenario's plant and world, its plan, and the one builder of CaseRow.

Every runner (the batched in-process runner, the case-by-case harness, the MAVLink lockstep runner) turns
its result into ``Figures`` and calls ``case_row``; campaign.py, batch.py and lockstep.py all import from
here, and this module imports none of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from spgc_drone.evaluation.spec import CampaignSpec, Scenario

if TYPE_CHECKING:
    from spgc_drone.planning import Plan


@dataclass(frozen=True)
class CaseRow:
    """One case: scenario x controller. Errors are true errors (ground truth minus reference), metres."""

    case: int
    case_id: str
    scenario: int
    controller: str
    status: str  # flown | refused (the planner refused the world) | error
    world_seed: int
    sensor_seed: int
    eps: float
    mass_scale: float
    payload_mass: float
    motor_tau: float
    motor_efficiency: float
    wind_speed: float
    gust_speed: float
    noise_scale: float
    control_rate_hz: float
    duration: float
    plan_duration: float
    samples: int
    max_e_x: float
    max_e_y: float
    max_e_z: float
    max_e: float
    rms_e: float
    margin: float
    violation_samples: int
    inside: bool
    collided: bool
    min_distance: float
    diverged: bool
    saturated: int
    message: str


FIELDS = [f.name for f in fields(CaseRow)]


@dataclass(frozen=True)
class Figures:
    """What a flight gives a row, whichever runner flew it (true errors, m)."""

    samples: int
    max_abs_e: tuple[float, float, float]
    rms_e: float  # sqrt(mean |e|^2)
    margin: float  # smallest distance of e to either bound, over axes and samples (negative: broken)
    violation_samples: int
    inside: bool
    collided: bool
    min_distance: float
    diverged: bool = False
    saturated: int = 0


def case_id(scenario: int, controller: str) -> str:
    return f"s{scenario:05d}-{controller}"


def case_index(spec: CampaignSpec, sc: Scenario, controller: str) -> int:
    return sc.index * len(spec.controllers) + spec.controllers.index(controller)


def case_row(spec: CampaignSpec, sc: Scenario, controller: str, status: str, figures: Figures | None = None,
             duration: float = 0.0, plan_duration: float = math.nan, message: str = "") -> CaseRow:
    """The row of one case: the scenario's draws, then the flight's figures (NaN/zero when not flown)."""
    nan = math.nan
    f = figures or Figures(0, (nan, nan, nan), nan, nan, 0, False, False, nan)
    mx = [float(x) for x in f.max_abs_e]
    return CaseRow(
        case=case_index(spec, sc, controller), case_id=case_id(sc.index, controller), scenario=sc.index,
        controller=controller, status=status, world_seed=sc.world_seed, sensor_seed=sc.sensor_seed, eps=sc.eps,
        mass_scale=sc.mass_scale, payload_mass=sc.payload_mass, motor_tau=sc.motor_tau,
        motor_efficiency=sc.motor_efficiency, wind_speed=sc.wind_speed, gust_speed=sc.gust_speed,
        noise_scale=sc.noise_scale, control_rate_hz=sc.control_rate_hz, duration=float(duration),
        plan_duration=float(plan_duration), samples=int(f.samples), max_e_x=mx[0], max_e_y=mx[1], max_e_z=mx[2],
        max_e=float(np.max(mx)) if figures is not None else nan, rms_e=float(f.rms_e), margin=float(f.margin),
        violation_samples=int(f.violation_samples), inside=bool(f.inside), collided=bool(f.collided),
        min_distance=float(f.min_distance), diverged=bool(f.diverged), saturated=int(f.saturated),
        message=message)


def figures_of_run(run) -> Figures:
    """Figures of a harness.RunResult (full traces)."""
    e = run.e
    outside = (e >= run.eps_hi) | (e <= -run.eps_lo)
    rms = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
    return Figures(samples=len(run.t), max_abs_e=tuple(run.max_abs_e), rms_e=rms,
                   margin=float(run.margin.min()), violation_samples=int(np.any(outside, axis=1).sum()),
                   inside=bool(run.inside), collided=bool(run.collided), min_distance=float(run.min_distance),
                   diverged=bool(run.diverged), saturated=int(run.saturated))


# -- the plant, the world and the plan of a scenario ------------------------------------------------------------

def sim_config(spec: CampaignSpec, sc: Scenario):
    """The true plant of a scenario (sim.params.SimConfig); the controllers never see it."""
    from sim.params import Disturbances, Gust, Payload, SimConfig
    from spgc_drone.cases import PAPER_NOISE

    u = spec.uncertainty
    wind = (sc.wind_speed * math.cos(sc.wind_heading), sc.wind_speed * math.sin(sc.wind_heading), 0.0)
    gusts: tuple[Gust, ...] = ()
    if sc.gust_speed > 0:
        gv = (sc.gust_speed * math.cos(sc.gust_heading), sc.gust_speed * math.sin(sc.gust_heading), 0.0)
        gusts = (Gust(u.gust_t, gv, u.gust_shape, u.gust_duration),)
    payload = Payload(sc.payload_mass, u.payload_t) if sc.payload_mass > 0 else None
    n = PAPER_NOISE
    k = sc.noise_scale
    noise = type(n)(accel=k * n.accel, gyro=k * n.gyro, position=k * n.position, velocity=k * n.velocity)
    dist = Disturbances(wind=wind, gusts=gusts, payload=payload, mass_scale=sc.mass_scale,
                        motor_efficiency=sc.motor_efficiency, motor_tau=sc.motor_tau)
    return SimConfig(disturbances=dist, sensors=noise, rate_hz=spec.physics_rate_hz, seed=sc.sensor_seed)


def world_of(spec: CampaignSpec, sc: Scenario):
    from spgc_drone.planning import random_world

    w = spec.world
    return random_world(sc.world_seed, w.bounds_lo, w.bounds_hi, w.n_cylinders, w.n_boxes, w.radius,
                        n_spheres=w.n_spheres, height_range=w.height, box_half_range=(w.box_half_lo, w.box_half_hi),
                        sphere_radius_range=w.sphere_radius, keep_clear=np.array([w.start, w.goal]),
                        clearance=w.clearance)


@dataclass(frozen=True)
class Planned:
    """A scenario's world and plan, planned once for all its controllers; ``refusal`` set if the planner refused."""

    world: object
    plan: Plan | None
    duration: float  # flown: the plan's, or the campaign's shorter duration
    refusal: str = ""


def plan_scenario(spec: CampaignSpec, sc: Scenario) -> Planned:
    from spgc_drone.planning import Limits, PlanError, plan

    world = world_of(spec, sc)
    eps = np.full(3, sc.eps)
    lim = spec.limits
    try:
        p = plan(world, spec.world.start, spec.world.goal, eps, eps, spec.d_q, Limits(lim.v_max, lim.a_max, lim.j_max))
    except PlanError as exc:
        return Planned(world, None, 0.0, f"{exc.failure.value}: {exc}")
    return Planned(world, p, p.duration if spec.duration is None else min(spec.duration, p.duration))
