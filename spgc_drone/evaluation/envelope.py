"""The attainable bound: the worst case inside a disturbance envelope, found by falsification search.

The paper feeds the controller's attainable bound eps back to the planner (Fig. 1, Section II-B); here that bound
is measured, not assumed. ``falsify`` searches the mission's ``envelope`` (spgc_drone.mission.envelope) for the
flight with the largest true tracking error: an optimiser (scipy's differential evolution, seeded) over gust
timing, heading, elevation, magnitude, rate and shape, the steady wind, and the plant parameters (mass, payload
and its attach time, motor lag, sensor noise, control rate), and, on the same budget and in the same batches,
uniform random sampling, so that both are reported. Each flight is the mission's planned track flown from trim
on the batched in-process plant (``fly_cases`` is the one place that calls the batched runner).

``attainable_bound`` turns the search into eps: the worst max|e| found on any axis, times (1 + margin). With two
rounds it then re-plans and re-tunes the barrier at that eps and re-flies the closest cases there, keeping the
larger error, because the plan (the inflation) and the barrier both depend on eps. ``resolve_eps`` does this for
a mission that says ``eps: auto`` (cached per mission text under the mission's log folder).

What it claims: no case *found* breaks the bound. It is a falsification result, not a proof; its strength is the
budget and the search, which the result records.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sim.params import Disturbances, Gust, Payload, SimConfig
from spgc_drone.mission.envelope import Envelope

if TYPE_CHECKING:
    from spgc_drone.control.config import ControllerConfig

Progress = Callable[[str], None]
LOST_ERROR = 1.0
"""m: a flight whose true error passes this is a loss of control (it scores LOST_ERROR on every axis)."""
CLOSEST_REFLOWN = 16
"""Round two re-flies this many of the closest cases on the plan and controller of the bound found."""


@dataclass(frozen=True)
class Dim:
    """One searched coordinate: u in [0, 1] maps to [lo, hi], or to one of ``choices``."""

    name: str
    lo: float = 0.0
    hi: float = 1.0
    choices: tuple = ()

    def value(self, u: float):
        if self.choices:
            return self.choices[min(int(u * len(self.choices)), len(self.choices) - 1)]
        return self.lo + float(u) * (self.hi - self.lo)


@dataclass(frozen=True)
class EnvelopeCase:
    """One flight's disturbances and plant (NED; headings in rad from north; times in s of the track)."""

    wind_speed: float = 0.0
    wind_heading: float = 0.0
    gust_speed: float = 0.0
    gust_heading: float = 0.0
    gust_elevation_deg: float = 0.0
    gust_t: float = 0.0
    gust_rate: float = 1.0
    gust_shape: str = "one_minus_cos"
    mass_scale: float = 1.0
    payload: float = 0.0
    payload_t: float = 0.0
    motor_tau: float = 0.03
    noise_scale: float = 0.0
    control_rate_hz: float = 1000.0
    sensor_seed: int = 0

    def gust_duration(self) -> float:
        """Rise time that gives the gust its peak rate: ramp speed / rate, 1-cos (pi / 2) speed / rate."""
        if self.gust_shape == "step":
            return 1.0
        k = math.pi / 2 if self.gust_shape == "one_minus_cos" else 1.0
        return max(k * self.gust_speed / self.gust_rate, 1e-3)


def search_space(env: Envelope, duration: float) -> tuple[list[Dim], dict]:
    """The free coordinates of the envelope (ranges with lo < hi) and the fixed values of the others."""
    two_pi = 2.0 * math.pi
    dims = [
        Dim("wind_speed", *env.wind.speed),
        Dim("wind_heading", 0.0, two_pi),
        Dim("gust_speed", *env.gust.speed),
        Dim("gust_heading", 0.0, two_pi),
        Dim("gust_elevation_deg", *env.gust.elevation_deg),
        Dim("gust_t", 0.0, duration),
        Dim("gust_rate", *env.gust.rate),
        Dim("gust_shape", choices=tuple(env.gust.shapes)),
        Dim("mass_scale", *env.mass_scale),
        Dim("payload", *env.payload),
        Dim("payload_t", 0.0, duration),
        Dim("motor_tau", *env.motor_tau),
        Dim("noise_scale", *env.noise_scale),
        Dim("control_rate_hz", choices=tuple(float(r) for r in env.control_rate_hz)),
    ]
    no_wind, no_gust, no_payload = env.wind.speed[1] == 0, env.gust.speed[1] == 0, env.payload[1] == 0
    idle = {"wind_heading": no_wind, "gust_heading": no_gust, "gust_t": no_gust, "gust_rate": no_gust,
            "gust_elevation_deg": no_gust, "gust_shape": no_gust, "payload_t": no_payload}
    free, fixed = [], {}
    for d in dims:
        constant = (len(d.choices) == 1) if d.choices else not d.hi > d.lo
        if constant or idle.get(d.name, False):
            fixed[d.name] = d.value(0.0)
        else:
            free.append(d)
    return free, fixed


def decode(dims: Sequence[Dim], fixed: dict, u: np.ndarray, sensor_seed: int) -> EnvelopeCase:
    values = dict(fixed)
    values.update({d.name: d.value(float(x)) for d, x in zip(dims, u, strict=True)})
    return EnvelopeCase(**values, sensor_seed=int(sensor_seed))


def sim_of(case: EnvelopeCase, base: SimConfig) -> SimConfig:
    """The true plant of a case: the mission's vehicle with the case's disturbances and sensors."""
    from spgc_drone.cases import PAPER_NOISE

    c = case
    wind = (c.wind_speed * math.cos(c.wind_heading), c.wind_speed * math.sin(c.wind_heading), 0.0)
    gusts: tuple[Gust, ...] = ()
    if c.gust_speed > 0:
        el = math.radians(c.gust_elevation_deg)
        v = (c.gust_speed * math.cos(el) * math.cos(c.gust_heading),
             c.gust_speed * math.cos(el) * math.sin(c.gust_heading), -c.gust_speed * math.sin(el))
        gusts = (Gust(c.gust_t, v, c.gust_shape, c.gust_duration()),)
    payload = Payload(c.payload, c.payload_t) if c.payload > 0 else None
    n, k = PAPER_NOISE, c.noise_scale
    noise = dataclasses.replace(n, accel=k * n.accel, gyro=k * n.gyro, position=k * n.position,
                                velocity=k * n.velocity)
    dist = Disturbances(wind=wind, gusts=gusts, payload=payload, mass_scale=c.mass_scale, motor_tau=c.motor_tau)
    return dataclasses.replace(base, disturbances=dist, sensors=noise, seed=c.sensor_seed)


@dataclass(frozen=True)
class Target:
    """What every case flies: the track (``evaluate(t)``), for ``duration`` s, at the bound ``eps`` (3,)."""

    reference: object
    duration: float
    eps: np.ndarray
    world: object
    base_sim: SimConfig
    controller: ControllerConfig | None  # None: run_batch's default


@dataclass(frozen=True)
class Flown:
    case: EnvelopeCase
    max_abs_e: np.ndarray  # (3,) m, ground truth; LOST_ERROR on every axis if control was lost
    lost: bool
    collided: bool

    def score(self, eps: np.ndarray) -> float:
        """max_i max|e_i| / eps_i: 1 means the case reaches the bound."""
        return float(np.max(self.max_abs_e / eps))


def fly_cases(target: Target, cases: Sequence[EnvelopeCase], batch_size: int = 256) -> list[Flown]:
    """Fly ``cases`` on the batched in-process plant, grouped by control rate; results in case order."""
    from spgc_drone.evaluation.batch import BatchCase, run_batch

    out: list[Flown | None] = [None] * len(cases)
    by_rate: dict[float, list[int]] = {}
    for i, c in enumerate(cases):
        by_rate.setdefault(float(c.control_rate_hz), []).append(i)
    for rate, idx in by_rate.items():
        batch = [BatchCase(sim_of(cases[i], target.base_sim), target.reference, target.duration, target.eps,
                           target.eps, target.world, lost_error=LOST_ERROR) for i in idx]
        results = run_batch(batch, target.controller, control_rate_hz=rate, batch_size=batch_size)
        for i, r in zip(idx, results, strict=True):
            e = np.full(3, LOST_ERROR) if r.diverged else np.asarray(r.max_abs_e, float)
            out[i] = Flown(cases[i], e, bool(r.diverged), bool(r.collided))
    return out  # type: ignore[return-value]


@dataclass
class MethodResult:
    """One search method's flights and its best-so-far after each batch."""

    method: str
    flown: list[Flown] = field(default_factory=list)
    history: list[tuple[int, float]] = field(default_factory=list)  # (flights so far, best score)

    def best(self, eps: np.ndarray) -> Flown | None:
        return max(self.flown, key=lambda f: f.score(eps)) if self.flown else None

    def best_score(self, eps: np.ndarray) -> float:
        b = self.best(eps)
        return b.score(eps) if b is not None else 0.0

    def worst_axis(self) -> np.ndarray:
        return np.max([f.max_abs_e for f in self.flown], axis=0) if self.flown else np.zeros(3)


@dataclass
class SearchResult:
    methods: dict[str, MethodResult]
    eps: np.ndarray  # the bound the scores are relative to
    dims: list[Dim]
    wall_s: float = 0.0

    @property
    def flown(self) -> list[Flown]:
        return [f for m in self.methods.values() for f in m.flown]

    def closest(self) -> Flown:
        return max(self.flown, key=lambda f: f.score(self.eps))

    def worst_axis(self) -> np.ndarray:
        return np.max([f.max_abs_e for f in self.flown], axis=0)


def falsify(target: Target, env: Envelope, budget: int, seed: int, method: str = "de",
            progress: Progress | None = None, batch_size: int = 256) -> SearchResult:
    """Search ``env`` for the case with the largest max_i max|e_i| / eps_i (``budget`` flights per method).

    method 'de': differential evolution (scipy, rand1bin, population fixed by a seeded Latin hypercube,
    deferred updating, so each generation is one batch) and, flown in the same batches, ``budget`` uniform
    random cases; 'random': the random cases only. Every flight has its own sensor-noise seed.
    """
    say = progress or (lambda _text: None)
    dims, fixed = search_space(env, target.duration)
    eps = np.asarray(target.eps, float)
    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, 1])
    seeds = iter(np.random.default_rng([seed, 2]).integers(0, 2**31 - 1, size=4 * budget + 64))
    res = SearchResult({"random": MethodResult("random")}, eps, dims)
    if method == "de" and dims:
        res.methods = {"de": MethodResult("de"), "random": MethodResult("random")}
    random_left = budget

    def fly_batch(de_points: np.ndarray | None) -> np.ndarray:
        nonlocal random_left
        n_de = 0 if de_points is None else len(de_points)
        n_rand = min(random_left, n_de if de_points is not None else batch_size)
        rand_points = rng.random((n_rand, len(dims)))
        random_left -= n_rand
        points = rand_points if de_points is None else np.vstack([de_points, rand_points])
        cases = [decode(dims, fixed, u, next(seeds)) for u in points]
        flown = fly_cases(target, cases, batch_size)
        for name, part in (("de", flown[:n_de]), ("random", flown[n_de:])):
            if part:
                m = res.methods[name]
                m.flown.extend(part)
                m.history.append((len(m.flown), m.best_score(eps)))
        line = ", ".join(f"{name} {len(m.flown)} flights best {m.best_score(eps):.3f}"
                         for name, m in res.methods.items())
        say(f"  batch of {len(cases)} flown ({time.perf_counter() - t0:.0f} s): {line} (x eps)")
        return np.array([-f.score(eps) for f in flown[:n_de]])

    if "de" in res.methods:
        _differential_evolution(fly_batch, len(dims), budget, seed)
    while random_left > 0:
        fly_batch(None)
    res.wall_s = time.perf_counter() - t0
    return res


def _differential_evolution(fly_batch: Callable[[np.ndarray], np.ndarray], d: int, budget: int, seed: int) -> None:
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    pop = int(min(max(budget // 4, 5), 64))
    generations = max(budget // pop - 1, 0)
    init = qmc.LatinHypercube(d=d, rng=np.random.default_rng([seed, 3])).random(pop)
    differential_evolution(lambda x: fly_batch(np.asarray(x, float).T), [(0.0, 1.0)] * d, init=init,
                           maxiter=generations, vectorized=True, updating="deferred", polish=False, tol=0.0,
                           atol=0.0, seed=np.random.default_rng([seed, 4]), mutation=(0.5, 1.0),
                           recombination=0.7)


# -- the bound ------------------------------------------------------------------------------------------------

@dataclass
class BoundResult:
    """The attainable bound of a mission's envelope and the search that found it."""

    eps: float
    margin: float
    worst_axis: np.ndarray  # (3,) the largest max|e| per axis over every flight of every round
    closest: Flown  # the flight that came closest to eps
    rounds: list[SearchResult]
    budget: int
    seed: int
    durations: tuple[float, ...]  # s of the track flown per flight, per round (each round plans its own track)
    lost: bool  # some flight lost control: no finite bound
    revision: str = "unknown"  # the code revision when the search started

    def record(self) -> dict:
        """JSON-able summary: what the log and the cache keep."""
        from spgc_drone.log.metadata import to_jsonable

        rounds = []
        for r in self.rounds:
            rounds.append({
                "eps": r.eps.tolist(), "wall_s": round(r.wall_s, 1),
                "methods": {name: {"flights": len(m.flown), "best_ratio": m.best_score(r.eps),
                                   "worst_axis_m": m.worst_axis().tolist(), "history": m.history}
                            for name, m in r.methods.items()},
                "searched": [d.name for d in r.dims]})
        return to_jsonable({
            "eps": self.eps, "margin": self.margin, "worst_axis_m": self.worst_axis, "lost": self.lost,
            "closest_case": dataclasses.asdict(self.closest.case), "closest_max_abs_e_m": self.closest.max_abs_e,
            "budget_per_method": self.budget, "seed": self.seed, "flown_s": self.durations, "rounds": rounds,
            "flights": sum(len(r.flown) for r in self.rounds), "code_revision": self.revision})


def target_for(mission, eps: float, duration: float | None) -> Target:
    """Plan ``mission`` with the bound eps (every axis) and fly its track with its controller at that bound."""
    from spgc_drone.planning import plan_mission

    e = np.full(3, float(eps))
    p = plan_mission(dataclasses.replace(mission, eps_lo=e, eps_hi=e))
    d = p.duration if duration is None else min(float(duration), p.duration)
    return Target(p.reference, d, e, mission.world, mission.sim, mission.controller)


def attainable_bound(mission, budget: int | None = None, seed: int | None = None, method: str | None = None,
                     progress: Progress | None = None) -> BoundResult:
    """eps = (1 + margin) x the worst max|e| found in the mission's envelope (see the module docstring)."""
    from spgc_drone.log.metadata import code_revision

    revision = code_revision()
    env: Envelope = mission.envelope
    s = env.search
    budget = s.budget if budget is None else int(budget)
    seed = s.seed if seed is None else int(seed)
    method = method or s.method
    say = progress or (lambda _text: None)
    target = target_for(mission, s.eps_start, s.duration)
    say(f"round 1: plan and barrier at eps {s.eps_start * 1e3:.1f} mm, {target.duration:.1f} s of the track per "
        f"flight, {budget} flights per method, seed {seed}")
    first = falsify(target, env, budget, seed, method, say)
    rounds, durations = [first], [target.duration]
    worst = first.worst_axis()
    eps = max(s.eps_floor, (1.0 + s.margin) * float(worst.max()))
    if s.rounds == 2 and not np.any(worst >= LOST_ERROR):
        target = target_for(mission, eps, s.duration)
        ranked = sorted(first.flown, key=lambda f: -f.score(first.eps))[:CLOSEST_REFLOWN]
        say(f"round 2: re-plan and barrier at eps {eps * 1e3:.1f} mm, re-fly the {len(ranked)} closest cases")
        t0 = time.perf_counter()
        again = fly_cases(target, [f.case for f in ranked])
        second = SearchResult({"closest": MethodResult("closest", list(again),
                                                       [(len(again), max(f.score(target.eps) for f in again))])},
                              target.eps, first.dims, time.perf_counter() - t0)
        rounds.append(second)
        durations.append(target.duration)
        worst = np.maximum(worst, second.worst_axis())
        eps = max(s.eps_floor, (1.0 + s.margin) * float(worst.max()))
    flown = [f for r in rounds for f in r.flown]
    closest = max(flown, key=lambda f: float(f.max_abs_e.max()))
    lost = any(f.lost for f in flown)
    return BoundResult(eps, s.margin, worst, closest, rounds, budget, seed, tuple(durations), lost, revision)


# -- eps: auto ------------------------------------------------------------------------------------------------

def _digest(mission) -> str:
    return hashlib.sha256(mission.text.encode()).hexdigest()[:16]


def cache_path(mission) -> Path:
    """Where the bound of this mission text is kept: <logging.dir>/envelope/<name>-<sha256 of the text>.json."""
    folder = Path(getattr(mission.logging, "dir", None) or "logs") / "envelope"
    return folder / f"{mission.name}-{_digest(mission)}.json"


def shipped_path(mission) -> Path:
    """A bound shipped beside its mission file (<stem>.bound.json): used while it names this mission text."""
    path = Path(str(mission.path))
    return path.with_name(f"{path.stem}.bound.json")


def _shipped_record(mission) -> tuple[Path, dict] | None:
    path = shipped_path(mission)
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return (path, rec) if rec.get("mission_text_sha256") == _digest(mission) else None


def save_bound(mission, result: BoundResult) -> Path:
    path = cache_path(mission)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = {**result.record(), "mission": mission.name, "mission_text_sha256": _digest(mission),
           "envelope": _envelope_json(mission.envelope)}
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(rec, indent=1, sort_keys=True))
    tmp.replace(path)
    return path


def _envelope_json(env: Envelope) -> dict:
    from spgc_drone.log.metadata import to_jsonable

    return to_jsonable(env)


def resolve_eps(mission, progress: Progress | None = None, fresh: bool = False):
    """A mission with ``eps: auto`` -> the same mission with eps set by ``attainable_bound`` (cached).

    The returned Mission carries ``envelope_search``: the envelope, the search and where it was read from.
    Raises ValueError if the envelope loses control (there is no finite bound to plan with).
    """
    if not getattr(mission, "eps_auto", False):
        return mission
    say = progress or (lambda _text: None)
    path = cache_path(mission)
    shipped = None if fresh else _shipped_record(mission)
    if shipped is not None:
        path, rec = shipped
        say(f"eps auto: {rec['eps'] * 1e3:.2f} mm from {path} (searched on revision {rec.get('code_revision')})")
    elif path.exists() and not fresh:
        rec = json.loads(path.read_text())
        say(f"eps auto: {rec['eps'] * 1e3:.2f} mm from {path} (searched on revision {rec.get('code_revision')})")
    else:
        say(f"eps auto: no bound cached for this mission text ({path}); searching the envelope")
        result = attainable_bound(mission, progress=say)
        save_bound(mission, result)
        rec = json.loads(path.read_text())
        say(f"eps auto: {rec['eps'] * 1e3:.2f} mm (saved to {path})")
    if rec.get("lost"):
        raise ValueError(f"{mission.path}: eps: auto: a flight in the envelope lost control; no finite bound "
                         f"(closest case {rec['closest_case']})")
    e = np.full(3, float(rec["eps"]))
    return dataclasses.replace(mission, eps_lo=e, eps_hi=e.copy(), envelope_search={**rec, "cache": str(path)})
