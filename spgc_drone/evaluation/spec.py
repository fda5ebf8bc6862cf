"""A campaign file (YAML) -> CampaignSpec -> the list of scenarios every controller flies.

A scenario is one world (random_world seed) with one draw of the uncertainty; every controller of the
campaign flies every scenario, so the rows of different controllers are the same cases. Values in the
``uncertainty`` section and ``eps`` are either one number (fixed), a list (random: pick one; grid: one axis
of the product) or ``{lo: a, hi: b}`` (random only: uniform in [a, b]). All vectors are NED.

Every scenario draws from its own generator seeded with (campaign seed, scenario index), so a scenario
is the same whichever worker, order or number of processes runs it.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path

import numpy as np
import yaml

from spgc_drone.mission.nodes import MissionError, fail, from_node, items


@dataclass(frozen=True)
class Range:
    """A uniform range [lo, hi] (random sampling only)."""

    lo: float
    hi: float


Value = float | tuple[float, ...] | Range


class Sampling(Enum):
    """random: ``cases`` draws; grid: the product of every list, ``cases`` worlds each; sweep: one factor at a
    time (each listed value of one factor with every other factor at its first value), ``cases`` worlds each."""

    RANDOM = "random"
    GRID = "grid"
    SWEEP = "sweep"


class Runner(Enum):
    INPROCESS = "inprocess"
    LOCKSTEP = "lockstep"


@dataclass(frozen=True)
class WorldSpec:
    """A seeded forest (spgc_drone.planning.random_world) with start and goal, NED metres."""

    bounds_lo: tuple[float, float, float] = (0.0, -6.0, -5.0)
    bounds_hi: tuple[float, float, float] = (14.0, 6.0, 0.0)
    n_cylinders: int = 6
    n_boxes: int = 4
    n_spheres: int = 2
    radius: tuple[float, float] = (0.2, 0.5)
    height: tuple[float, float] = (3.0, 5.0)
    box_half_lo: tuple[float, float, float] = (0.3, 0.3, 0.5)
    box_half_hi: tuple[float, float, float] = (1.0, 1.0, 2.0)
    sphere_radius: tuple[float, float] = (0.3, 0.8)
    clearance: float = 1.2
    start: tuple[float, float, float] = (1.0, 0.0, -2.0)
    goal: tuple[float, float, float] = (13.0, 2.0, -2.5)
    seed_offset: int = 0


@dataclass(frozen=True)
class LimitsSpec:
    v_max: float = 2.0
    a_max: float = 2.0
    j_max: float = 5.0


@dataclass(frozen=True)
class UncertaintySpec:
    """Hidden plant changes (sim.params): none of them is told to the controllers."""

    mass_scale: Value = 1.0
    payload_mass: Value = 0.0
    payload_t: float = 2.0
    motor_tau: Value = 0.03
    motor_efficiency: Value = 1.0
    wind_speed: Value = 0.0
    gust_speed: Value = 0.0
    gust_t: float = 3.0
    gust_shape: str = "one_minus_cos"
    gust_duration: float = 0.5
    noise_scale: Value = 0.0
    control_rate_hz: Value = 1000.0


UNCERTAINTY_KEYS = ("mass_scale", "payload_mass", "motor_tau", "motor_efficiency", "wind_speed", "gust_speed",
                    "noise_scale", "control_rate_hz")


@dataclass(frozen=True)
class CampaignSpec:
    """A campaign file. ``cases``: number of scenarios (random) or of worlds per grid point (grid)."""

    name: str
    version: int = 1
    seed: int = 0
    sampling: Sampling = Sampling.RANDOM
    cases: int = 10
    controllers: tuple[str, ...] = ("spgc", "spgc-no-barrier", "px4", "se3")
    runner: Runner = Runner.INPROCESS
    duration: float | None = 6.0
    physics_rate_hz: float = 1000.0
    eps: Value = 0.05
    d_q: float = 0.27
    limits: LimitsSpec = field(default_factory=LimitsSpec)
    world: WorldSpec = field(default_factory=WorldSpec)
    uncertainty: UncertaintySpec = field(default_factory=UncertaintySpec)
    text: str = ""
    path: str = ""

    @property
    def digest(self) -> str:
        """Hash of the campaign's meaning (not its comments): a results folder belongs to one digest."""
        body = repr(replace(self, text="", path=""))
        return hashlib.sha256(body.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Scenario:
    """One world and one draw of the uncertainty; every controller flies it."""

    index: int
    world_seed: int
    sensor_seed: int
    eps: float
    mass_scale: float
    payload_mass: float
    motor_tau: float
    motor_efficiency: float
    wind_speed: float
    wind_heading: float
    gust_speed: float
    gust_heading: float
    noise_scale: float
    control_rate_hz: float


def load_campaign(path) -> CampaignSpec:
    """Read and validate a campaign file; MissionError names the file, line and key on bad input."""
    path = Path(path)
    src = str(path)
    text, root = _read_yaml(path, src)
    spec = from_node(CampaignSpec, root, src)
    nodes = {name: v for name, _, v in items(root, src, "")}
    _check_top(spec, nodes, src)
    _check_values(spec, nodes, src)
    _check_geometry(spec, nodes, src)
    return replace(spec, text=text, path=src)


def _read_yaml(path: Path, src: str):
    """The file's text and its YAML node tree (a mapping is checked by from_node)."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise MissionError(src, None, "", "a readable campaign file", f"{type(exc).__name__}: {exc}") from exc
    try:
        root = yaml.compose(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise MissionError(src, mark.line + 1 if mark else None, "", "valid YAML", str(exc)) from exc
    if root is None:
        raise MissionError(src, None, "", "a campaign mapping", "an empty file")
    return text, root


def _check_top(spec: CampaignSpec, nodes: dict, src: str) -> None:
    """version, cases, controllers (registered names) and duration."""
    from spgc_drone.evaluation.registry import CONTROLLERS

    if spec.version != 1:
        fail(src, nodes.get("version"), "version", "1", str(spec.version))
    if spec.cases < 1:
        fail(src, nodes.get("cases"), "cases", "an integer >= 1")
    for i, name in enumerate(spec.controllers):
        if name not in CONTROLLERS:
            node = nodes["controllers"].value[i]
            fail(src, node, f"controllers[{i}]", "one of " + ", ".join(CONTROLLERS), repr(name))
    if spec.duration is not None and not spec.duration > 0:
        fail(src, nodes.get("duration"), "duration", "a duration > 0 s or null (the whole plan)")


def _check_values(spec: CampaignSpec, nodes: dict, src: str) -> None:
    """eps and the uncertainty values fit the sampling; control rates divide the physics rate."""
    unc = {name: v for name, _, v in items(nodes["uncertainty"], src, "uncertainty")} if "uncertainty" in nodes \
        else {}
    checks = [("eps", spec.eps, nodes.get("eps"))] + [
        (f"uncertainty.{k}", getattr(spec.uncertainty, k), unc.get(k)) for k in UNCERTAINTY_KEYS]
    for key, value, node in checks:
        if isinstance(value, Range) and spec.sampling is not Sampling.RANDOM:
            fail(src, node, key, f"a number or a list of values ({spec.sampling.value} sampling has no {{lo, hi}} "
                                 "ranges)")
        if isinstance(value, Range) and not value.lo <= value.hi:
            fail(src, node, key, "lo <= hi", f"lo {value.lo} > hi {value.hi}")
        if isinstance(value, tuple) and not value:
            fail(src, node, key, "at least one value")
    for rate in _choices(spec.uncertainty.control_rate_hz):
        hold = spec.physics_rate_hz / rate
        if not (rate > 0 and abs(hold - round(hold)) < 1e-9 and hold >= 1):
            fail(src, unc.get("control_rate_hz"), "uncertainty.control_rate_hz",
                 f"rates that divide physics_rate_hz = {spec.physics_rate_hz:g} Hz", f"{rate:g} Hz")


def _check_geometry(spec: CampaignSpec, nodes: dict, src: str) -> None:
    """eps > 0 on every value it can take, and start and goal inside the world box: else every case would fail
    in code or be refused, and the campaign would say so only in its rows."""
    eps = (spec.eps.lo,) if isinstance(spec.eps, Range) else _choices(spec.eps)
    if not all(math.isfinite(e) and e > 0 for e in eps):
        fail(src, nodes.get("eps"), "eps", "bounds > 0 m (one number, a list, or {lo, hi})")
    w = spec.world
    world = {name: v for name, _, v in items(nodes["world"], src, "world")} if "world" in nodes else {}
    for key in ("start", "goal"):
        p = np.asarray(getattr(w, key), float)
        if not (np.all(p > np.asarray(w.bounds_lo)) and np.all(p < np.asarray(w.bounds_hi))):
            fail(src, world.get(key, nodes.get("world")), f"world.{key}",
                 f"a point inside the world box (NED {list(w.bounds_lo)} .. {list(w.bounds_hi)})",
                 f"{[float(v) for v in p]}")


def _choices(value: Value) -> tuple[float, ...]:
    if isinstance(value, Range):
        return ()
    return value if isinstance(value, tuple) else (float(value),)


def _draw(value: Value, rng: np.random.Generator) -> float:
    """One value: fixed, picked from a list, or uniform in a Range; always the same number of draws."""
    u = rng.random()
    if isinstance(value, Range):
        return float(value.lo + u * (value.hi - value.lo))
    choices = _choices(value)
    return float(choices[min(int(u * len(choices)), len(choices) - 1)])


def scenarios(spec: CampaignSpec) -> list[Scenario]:
    """Every scenario of the campaign, in order (index i is the same scenario in every run)."""
    u = spec.uncertainty
    keys = ("eps", *UNCERTAINTY_KEYS)
    values = {"eps": spec.eps, **{k: getattr(u, k) for k in UNCERTAINTY_KEYS}}
    out = []
    if spec.sampling is Sampling.RANDOM:
        points = [None] * spec.cases
    elif spec.sampling is Sampling.SWEEP:
        nominal = {k: _choices(values[k])[0] for k in keys}
        points = [{**nominal, k: v} for k in keys for v in _choices(values[k])[1 if k != keys[0] else 0:]
                  for _ in range(spec.cases)]
    else:
        grid = list(itertools.product(*(_choices(values[k]) for k in keys)))
        points = [dict(zip(keys, g, strict=True)) for g in grid for _ in range(spec.cases)]
    for i, point in enumerate(points):
        rng = np.random.default_rng([spec.seed, i])
        drawn = {k: _draw(values[k], rng) for k in keys}
        if point is not None:
            drawn = point
        headings = rng.uniform(0.0, 2.0 * math.pi, 2)
        sensor_seed = int(rng.integers(0, 2**31 - 1))
        # A grid flies the same `cases` worlds at every grid point; a random sample a new world per scenario.
        world_i = i if point is None else i % spec.cases
        out.append(Scenario(index=i, world_seed=spec.world.seed_offset + world_i, sensor_seed=sensor_seed,
                            wind_heading=float(headings[0]), gust_heading=float(headings[1]), **drawn))
    return out
