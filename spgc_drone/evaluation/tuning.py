"""The same tuning budget for every baseline: a gain search on training worlds, written to a gains file.

``spgc tune CONTROLLER --budget N --seed S --out FILE.yaml`` searches the gains of ``px4`` (the PX4 cascade's
parameters, as a PX4 user sets them), ``se3`` (kx, kv, kR, kW) or ``indi`` (the INDI peer's Kx, Kv, Ki, its
attitude loop and filter) with scipy's differential evolution, on the scenarios of a training campaign file
(spgc_drone.evaluation.spec: worlds, uncertainty, seeds). The campaign machinery plans each training world once
(spgc_drone.evaluation.campaign.world_of / sim_config, the planner); every evaluation then flies all training
cases in-process with the candidate gains.

Objective J (metres, smaller is better): the largest worst-axis max |e| (true error) over the training cases;
a case that loses control (the harness's divergence, or the controller raising) scores LOSS_OF_CONTROL plus
the fraction of its flight not flown.

Budget: exactly N evaluations of J, whatever the number of gains: a population of ``population`` members
(the first is the controller's untuned default, the rest a Latin hypercube of the search box, both from
``seed``) and N / population - 1 generations of differential evolution without polishing. Because the
default is in the first population and DE keeps the best member, the tuned J on the training set is never
worse than the default's. SP-PGC itself is not tuned by this: it flies its shipped default.

The gains go to a YAML file that the registry's ``px4-tuned``, ``se3-tuned`` and ``indi-tuned`` entries load
(spgc_drone/evaluation/tuned/*.yaml), with the budget, seed, training file and its digest, and the objective
before and after.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

if TYPE_CHECKING:
    from sim.params import SimConfig

LOSS_OF_CONTROL = 10.0
"""J of a case that lost control (m): far above any tracked case's error (the harness stops at 1 m)."""

TUNED_DIR = Path(__file__).resolve().parent / "tuned"
DEFAULT_TRAINING = "missions/campaigns/tuning_train.yaml"


@dataclass(frozen=True)
class Tunable:
    """One searched gain: its box [lo, hi], searched on a log scale when ``log``, and the untuned default."""

    name: str
    lo: float
    hi: float
    default: float
    log: bool = False

    def decode(self, x: float) -> float:
        """The gain at the normalised coordinate x in [0, 1]."""
        if self.log:
            return float(math.exp(math.log(self.lo) + x * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + x * (self.hi - self.lo))

    def encode(self, value: float) -> float:
        if self.log:
            return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (value - self.lo) / (self.hi - self.lo)


# PX4's parameter names and ranges (sim/autopilot/params.py), narrowed where PX4's range is far beyond a
# stable value for this vehicle (noted): roll and pitch share their gains, as on a symmetric quad.
PX4_TUNABLES = (
    Tunable("MPC_XY_P", 0.1, 2.0, 0.95),
    Tunable("MPC_XY_VEL_P_ACC", 1.2, 5.0, 1.8),
    Tunable("MPC_XY_VEL_I_ACC", 0.0, 10.0, 0.4),  # PX4 allows 0-60
    Tunable("MPC_XY_VEL_D_ACC", 0.1, 2.0, 0.2),
    Tunable("MPC_Z_P", 0.1, 1.5, 1.0),
    Tunable("MPC_Z_VEL_P_ACC", 2.0, 15.0, 4.0),
    Tunable("MPC_Z_VEL_I_ACC", 0.2, 3.0, 2.0),
    Tunable("MC_ROLL_P", 2.0, 12.0, 6.5),  # and MC_PITCH_P
    Tunable("MC_ROLLRATE_P", 0.05, 0.6, 0.15, log=True),  # and MC_PITCHRATE_P
    Tunable("MC_ROLLRATE_I", 0.0, 2.0, 0.2),  # and MC_PITCHRATE_I; PX4 allows 0-10
    Tunable("MC_ROLLRATE_D", 0.0, 0.02, 0.003),  # and MC_PITCHRATE_D; PX4 allows 0-0.1
)
SE3_TUNABLES = (
    Tunable("kx", 2.0, 120.0, 6.5, log=True),
    Tunable("kv", 1.0, 30.0, 4.0, log=True),
    Tunable("kR", 50.0, 2000.0, 220.0, log=True),  # roll and pitch; yaw keeps 40
    Tunable("kW", 5.0, 100.0, 26.0, log=True),  # roll and pitch; yaw keeps 10
)
INDI_TUNABLES = (
    Tunable("kx", 2.0, 120.0, 37.0, log=True),
    Tunable("kv", 1.0, 30.0, 12.0, log=True),
    Tunable("ki", 0.0, 60.0, 0.0),
    Tunable("kj", 0.0, 1.0, 0.0),
    Tunable("att_kp", 50.0, 2000.0, 220.0, log=True),
    Tunable("att_kd", 5.0, 100.0, 26.0, log=True),
    Tunable("filter_hz", 8.0, 60.0, 25.0, log=True),
)
TUNABLES: dict[str, tuple[Tunable, ...]] = {"px4": PX4_TUNABLES, "se3": SE3_TUNABLES, "indi": INDI_TUNABLES}
_MIRRORED = {"MC_ROLL_P": "MC_PITCH_P", "MC_ROLLRATE_P": "MC_PITCHRATE_P", "MC_ROLLRATE_I": "MC_PITCHRATE_I",
             "MC_ROLLRATE_D": "MC_PITCHRATE_D"}


def defaults(controller: str) -> dict[str, float]:
    return {t.name: t.default for t in tunables(controller)}


def tunables(controller: str) -> tuple[Tunable, ...]:
    try:
        return TUNABLES[controller]
    except KeyError:
        raise ValueError(f"cannot tune {controller!r}; expected one of {sorted(TUNABLES)}") from None


# -- gains -> controller ----------------------------------------------------------------------------------

def px4_gains(values: dict[str, float]):
    """PX4Gains with the given parameters (SI units as PX4Gains holds them); roll gains also set pitch."""
    from sim.autopilot.px4_control import PX4Gains

    kw = {k: float(v) for k, v in values.items()}
    for roll, pitch in _MIRRORED.items():
        if roll in kw:
            kw.setdefault(pitch, kw[roll])
    return replace(PX4Gains(), **kw)


def se3_gains(values: dict[str, float]):
    """SE3Gains: kx, kv on all three axes; kR, kW on roll and pitch (yaw keeps the default's)."""
    from spgc_drone.evaluation.se3 import SE3Gains

    g = SE3Gains()
    kw: dict[str, Any] = {}  # SE3Gains.replace takes each field by name
    for name in ("kx", "kv"):
        if name in values:
            kw[name] = (float(values[name]),) * 3
    for name in ("kR", "kW"):
        if name in values:
            kw[name] = (float(values[name]), float(values[name]), getattr(g, name)[2])
    return replace(g, **kw)


def build(controller: str, values: dict[str, float], vehicle, eps_lo, eps_hi, rate_hz: float,
          n: int | None = None):
    """A fresh ``controller`` (px4, se3, indi) with the given gains for the nominal ``vehicle``.

    ``n``: px4's cascade for N vehicles at once (se3 flies any N as it is; indi has no batched form).
    """
    if controller == "px4":
        from spgc_drone.evaluation.baseline import PX4Baseline

        return PX4Baseline(vehicle, eps_lo, eps_hi, rate_hz, gains=px4_gains(values), n=n)
    if controller == "se3":
        from spgc_drone.evaluation.se3 import SE3Controller

        return SE3Controller(vehicle, np.asarray(eps_lo, float), np.asarray(eps_hi, float), se3_gains(values))
    if controller == "indi":
        from spgc_drone.evaluation.indi_peer import INDIPositionPeer, indi_gains_from_dict

        return INDIPositionPeer(vehicle, eps_lo, eps_hi, rate_hz, indi_gains_from_dict(values))
    raise ValueError(f"cannot build {controller!r}; expected one of {sorted(TUNABLES)}")


# -- the training set and the objective -------------------------------------------------------------------

@dataclass(frozen=True)
class TrainingCase:
    """One planned training scenario: what every evaluation flies."""

    index: int
    world: object
    reference: object
    duration: float
    sim: SimConfig
    eps: float
    control_rate_hz: float


def training_cases(spec) -> list[TrainingCase]:
    """Plan every scenario of the training campaign once (a world the planner refuses is left out)."""
    from spgc_drone.evaluation.campaign import sim_config, world_of
    from spgc_drone.evaluation.spec import scenarios
    from spgc_drone.planning import Limits, PlanError, plan

    lim = spec.limits
    out = []
    for sc in scenarios(spec):
        world = world_of(spec, sc)
        eps = np.full(3, sc.eps)
        try:
            p = plan(world, spec.world.start, spec.world.goal, eps, eps, spec.d_q,
                     Limits(lim.v_max, lim.a_max, lim.j_max))
        except PlanError:
            continue
        duration = p.duration if spec.duration is None else min(spec.duration, p.duration)
        out.append(TrainingCase(sc.index, world, p.reference, float(duration), sim_config(spec, sc), sc.eps,
                                sc.control_rate_hz))
    return out


def case_score(controller: str, values: dict[str, float], case: TrainingCase, vehicle=None) -> float:
    """Worst-axis max |e| of one training case (m), or LOSS_OF_CONTROL."""
    from spgc_drone.control.config import NominalVehicle
    from spgc_drone.harness import run_closed_loop

    eps = np.full(3, case.eps)
    try:
        ctrl = build(controller, values, vehicle or NominalVehicle(), eps, eps, case.control_rate_hz)
        run = run_closed_loop(case.sim, ctrl, case.reference, case.duration, eps, eps, world=case.world,
                              control_rate_hz=case.control_rate_hz)
    except (ValueError, ArithmeticError, FloatingPointError):
        return LOSS_OF_CONTROL + 1.0
    worst = float(np.max(run.max_abs_e))
    if run.diverged or not math.isfinite(worst):
        # The part of the flight not flown ranks one loss of control against another, so a population that
        # loses control everywhere still has a direction (and differential evolution no spread of zero).
        flown = float(run.t[-1]) / case.duration if len(run.t) else 0.0
        return LOSS_OF_CONTROL + max(0.0, 1.0 - flown)
    return worst


def objective(controller: str, values: dict[str, float], cases: list[TrainingCase]) -> float:
    """J: the largest case score over the training cases (stops early once a case lost control)."""
    worst = 0.0
    for case in cases:
        worst = max(worst, case_score(controller, values, case))
        if worst >= LOSS_OF_CONTROL:
            break
    return worst


# -- the search -------------------------------------------------------------------------------------------

@dataclass
class TuneResult:
    controller: str
    budget: int
    population: int
    seed: int
    evaluations: int
    initial: dict[str, float]
    initial_objective: float
    best: dict[str, float]
    best_objective: float
    history: list[float] = field(default_factory=list)
    seconds: float = 0.0


def _initial_population(tun: tuple[Tunable, ...], population: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    x0 = np.array([min(max(t.encode(t.default), 0.0), 1.0) for t in tun])
    rest = qmc.LatinHypercube(d=len(tun), rng=seed).random(population - 1)
    return np.vstack([x0, rest])


class _Evaluate:
    """J at a normalised point: picklable, so that a process pool can evaluate a population at once."""

    def __init__(self, controller: str, cases: list[TrainingCase]) -> None:
        self.controller = controller
        self.tunables = tunables(controller)
        self.cases = cases

    def decode(self, x) -> dict[str, float]:
        return {t.name: t.decode(float(min(max(xi, 0.0), 1.0))) for t, xi in zip(self.tunables, x, strict=True)}

    def __call__(self, x) -> float:
        return objective(self.controller, self.decode(x), self.cases)


def tune(controller: str, cases: list[TrainingCase], budget: int, seed: int, population: int = 8,
         progress: Callable[[int, float, float], None] | None = None, jobs: int = 1) -> TuneResult:
    """Differential evolution over the controller's Tunables with exactly ``budget`` evaluations of J.

    ``jobs`` > 1 evaluates each population on that many processes (the search is the same: DE's updating is
    deferred, one generation at a time, in either case)."""
    from scipy.optimize import differential_evolution

    if population < 5:
        raise ValueError(f"population must be >= 5 (scipy's differential evolution needs more than 4 members), "
                         f"got {population}")
    if budget < 2 * population or budget % population:
        raise ValueError(f"budget must be a multiple of the population ({population}) and at least two "
                         f"generations, got {budget}")
    if not cases:
        raise ValueError("no training case could be planned")
    tun = tunables(controller)
    evaluate = _Evaluate(controller, cases)
    history: list[float] = []
    t0 = time.perf_counter()
    pool = None
    if jobs > 1:
        import multiprocessing

        pool = multiprocessing.get_context("spawn").Pool(jobs)

    def mapper(func, xs) -> list[float]:
        js = pool.map(func, list(xs)) if pool is not None else [func(x) for x in xs]
        for j in js:
            history.append(float(j))
            if progress is not None:
                progress(len(history), float(j), min(history))
        return js

    try:
        res = differential_evolution(evaluate, [(0.0, 1.0)] * len(tun),
                                     init=_initial_population(tun, population, seed),
                                     maxiter=budget // population - 1, rng=seed, polish=False, tol=0.0, atol=0.0,
                                     updating="deferred", workers=mapper, mutation=(0.5, 1.0), recombination=0.7)
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    return TuneResult(controller=controller, budget=budget, population=population, seed=seed,
                      evaluations=len(history), initial=defaults(controller), initial_objective=history[0],
                      best=evaluate.decode(res.x), best_objective=float(res.fun), history=history,
                      seconds=time.perf_counter() - t0)


# -- the gains file ---------------------------------------------------------------------------------------

def write_result(result: TuneResult, out, training_path: str, training_digest: str, n_cases: int) -> None:
    """The tuned gains and how they were found, as YAML (what ``<controller>-tuned`` loads)."""
    doc = {
        "controller": result.controller,
        "gains": {k: float(f"{v:.6g}") for k, v in result.best.items()},
        "search": {
            "method": "scipy.optimize.differential_evolution, polish off, first member = the untuned default",
            "budget": result.budget, "evaluations": result.evaluations, "population": result.population,
            "generations": result.budget // result.population - 1, "seed": result.seed,
            "training": training_path, "training_digest": training_digest, "training_cases": n_cases,
            "objective": "max over training cases of the worst-axis max|e| (m); loss of control = "
                         f"{LOSS_OF_CONTROL:g}",
            "initial_objective": float(f"{result.initial_objective:.6g}"),
            "best_objective": float(f"{result.best_objective:.6g}"),
            "seconds": round(result.seconds, 1),
        },
        "initial_gains": {k: float(f"{v:.6g}") for k, v in result.initial.items()},
        "history": [float(f"{j:.6g}") for j in result.history],
    }
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(f"# {result.controller} gains tuned by `spgc tune` (do not edit by hand: re-run it)\n"
                         + yaml.safe_dump(doc, sort_keys=False, width=120))


def load_gains(path) -> tuple[str, dict[str, float]]:
    """(controller, gains) of a tuned-gains file; ValueError names the file and what was expected."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the tuned gains ({exc}); make it with `spgc tune CONTROLLER "
                         f"--out {path}`") from None
    if not isinstance(doc, dict) or doc.get("controller") not in TUNABLES or not isinstance(doc.get("gains"), dict):
        raise ValueError(f"{path}: expected a mapping with 'controller' (one of {sorted(TUNABLES)}) and 'gains'")
    names = {t.name for t in TUNABLES[doc["controller"]]}
    unknown = set(doc["gains"]) - names
    if unknown:
        raise ValueError(f"{path}: unknown gains {sorted(unknown)} for {doc['controller']}; expected {sorted(names)}")
    return doc["controller"], {k: float(v) for k, v in doc["gains"].items()}


def tuned_file(controller: str) -> Path:
    return TUNED_DIR / f"{controller}.yaml"


def make_tuned(controller: str, vehicle, eps_lo, eps_hi, rate_hz: float, path=None, n: int | None = None):
    """``<controller>-tuned``: the controller with the gains of its tuned file (default TUNED_DIR/<c>.yaml)."""
    path = Path(path) if path is not None else tuned_file(controller)
    name, gains = load_gains(path)
    if name != controller:
        raise ValueError(f"{path}: holds gains for {name!r}, not {controller!r}")
    return build(controller, gains, vehicle, eps_lo, eps_hi, rate_hz, n=n)
