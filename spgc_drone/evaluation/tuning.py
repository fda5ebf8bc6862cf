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
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from spgc_drone.evaluation.gains import (  # noqa: F401 - the tuning API names the gains it searches
    TUNABLES,
    TUNED_DIR,
    Tunable,
    build,
    defaults,
    load_gains,
    make_tuned,
    px4_gains,
    se3_gains,
    tunables,
    tuned_file,
)

if TYPE_CHECKING:
    from sim.params import SimConfig

LOSS_OF_CONTROL = 10.0
"""J of a case that lost control (m): far above any tracked case's error (the harness stops at 1 m)."""

DEFAULT_TRAINING = "missions/campaigns/tuning_train.yaml"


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
    from spgc_drone.evaluation.rows import sim_config, world_of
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
