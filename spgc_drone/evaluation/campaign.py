"""Run a campaign: every scenario x every controller, one compact row per case, resumable, on any backend.

Layout of a results folder ``OUT``:
- ``campaign.yaml``: the campaign file as given (a folder belongs to one campaign: its digest is checked);
- ``rows.csv``: one row per finished case (CaseRow fields), appended and fsynced as cases finish, rewritten
  sorted by case index when the campaign completes, so an interrupted-then-resumed campaign ends with the
  same file, byte for byte, as an uninterrupted one; floats are written with repr (exact round trip);
- ``mcap/``: with ``mcap=True``, the full log of each case (``<case_id>`` in the file name).

Work unit: one scenario (plan once, fly each controller still missing). A case that was finished is never
run again; a torn last line (a crash while writing) is dropped and that case re-run.
"""

from __future__ import annotations

import csv
import io
import math
import os
import sys
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from spgc_drone.evaluation.spec import CampaignSpec, Runner, Scenario, load_campaign, scenarios

ROWS = "rows.csv"
SPEC = "campaign.yaml"


class CampaignError(ValueError):
    """A results folder that cannot take this campaign (another campaign's rows, unreadable rows)."""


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
_TYPES = {f.name: f.type for f in fields(CaseRow)}


def case_id(scenario: int, controller: str) -> str:
    return f"s{scenario:05d}-{controller}"


# -- the plant and the flight of one case --------------------------------------------------------------------

def sim_config(spec: CampaignSpec, sc: Scenario):
    """The true plant of a scenario (sim.params.SimConfig); the controllers never see it."""
    from sim.params import Disturbances, Gust, Payload, SimConfig
    from spgc_drone.cases import PAPER_NOISE

    u = spec.uncertainty
    wind = (sc.wind_speed * math.cos(sc.wind_heading), sc.wind_speed * math.sin(sc.wind_heading), 0.0)
    gusts = ()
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


def _base(spec: CampaignSpec, sc: Scenario, ci: int, controller: str) -> dict:
    return dict(case=sc.index * len(spec.controllers) + ci, case_id=case_id(sc.index, controller),
                scenario=sc.index, controller=controller, world_seed=sc.world_seed, sensor_seed=sc.sensor_seed,
                eps=sc.eps, mass_scale=sc.mass_scale, payload_mass=sc.payload_mass, motor_tau=sc.motor_tau,
                motor_efficiency=sc.motor_efficiency, wind_speed=sc.wind_speed, gust_speed=sc.gust_speed,
                noise_scale=sc.noise_scale, control_rate_hz=sc.control_rate_hz)


def _empty(status: str, message: str, plan_duration: float = math.nan) -> dict:
    nan = math.nan
    return dict(status=status, duration=0.0, plan_duration=plan_duration, samples=0, max_e_x=nan, max_e_y=nan,
                max_e_z=nan, max_e=nan, rms_e=nan, margin=nan, violation_samples=0, inside=False,
                collided=False, min_distance=nan, diverged=False, saturated=0, message=message)


def run_scenario(spec: CampaignSpec, sc: Scenario, controllers: Iterable[str], mcap_dir: str | None = None
                 ) -> list[CaseRow]:
    """Plan the scenario's world once and fly each named controller on it (in-process harness, or the full
    MAVLink stack when the campaign's runner is lockstep)."""
    if spec.runner is Runner.LOCKSTEP:
        from spgc_drone.evaluation.lockstep import run_scenario_lockstep

        return run_scenario_lockstep(spec, sc, controllers, mcap_dir)
    from spgc_drone.evaluation.registry import make_controller
    from spgc_drone.harness import flight_end_text, run_closed_loop
    from spgc_drone.planning import Limits, PlanError, plan

    names = list(controllers)
    index = {c: i for i, c in enumerate(spec.controllers)}
    world = world_of(spec, sc)
    eps = np.full(3, sc.eps)
    lim = spec.limits
    try:
        p = plan(world, spec.world.start, spec.world.goal, eps, eps, spec.d_q, Limits(lim.v_max, lim.a_max, lim.j_max))
    except PlanError as exc:
        return [CaseRow(**_base(spec, sc, index[c], c), **_empty("refused", f"{exc.failure.value}: {exc}"))
                for c in names]
    duration = p.duration if spec.duration is None else min(spec.duration, p.duration)
    sim = sim_config(spec, sc)
    rows = []
    for c in names:
        base = _base(spec, sc, index[c], c)
        try:
            ctrl = make_controller(c, eps, eps, sc.control_rate_hz)
            recorder, on_step = _recorder(mcap_dir, base["case_id"], spec, sc, world) if mcap_dir else (None, None)
            try:
                run = run_closed_loop(sim, ctrl, p.reference, duration, eps, eps, world=world, on_step=on_step,
                                      control_rate_hz=sc.control_rate_hz)
                if recorder is not None:
                    recorder.event(float(run.t[-1]), "info", flight_end_text(run))
            finally:
                if recorder is not None:
                    recorder.close()
        except Exception as exc:  # a crash of one controller is a result, not the end of the campaign
            rows.append(CaseRow(**base, **_empty("error", f"{type(exc).__name__}: {exc}", p.duration)))
            continue
        e = run.e
        outside = (e >= run.eps_hi) | (e <= -run.eps_lo)
        mx = run.max_abs_e
        rows.append(CaseRow(
            **base, status="flown", duration=float(duration), plan_duration=float(p.duration),
            samples=int(len(run.t)), max_e_x=float(mx[0]), max_e_y=float(mx[1]), max_e_z=float(mx[2]),
            max_e=float(mx.max()), rms_e=float(np.sqrt(np.mean(np.sum(e**2, axis=1)))),
            margin=float(run.margin.min()), violation_samples=int(np.any(outside, axis=1).sum()),
            inside=bool(run.inside), collided=bool(run.collided), min_distance=float(run.min_distance),
            diverged=bool(run.diverged), saturated=int(run.saturated), message=""))
    return rows


def _recorder(mcap_dir: str, cid: str, spec: CampaignSpec, sc: Scenario, world):
    """An MCAP recorder for one case and the harness callback that writes the shared topics into it."""
    from spgc_drone.log.recorder import Recorder

    meta = {"campaign": spec.name, "case_id": cid, "scenario": asdict(sc), "campaign_text": spec.text}
    rec = Recorder.create(mcap_dir, cid, meta)
    rec.scene(0.0, world)
    eps = [sc.eps] * 3

    def on_step(t, meas, step, state):
        o = step.position
        rec.signal("/control/position", t, e1=[float(x) for x in o.e1], violation=bool(o.violation),
                   eps_lo=eps, eps_hi=eps)
        rec.signal("/truth", t, p=state.p.tolist(), v=state.v.tolist(), q=state.q.tolist(), w=state.w.tolist())
        rec.pose(t, state.p, state.q)

    return rec, on_step


# -- rows on disk ---------------------------------------------------------------------------------------------

def _encode(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _decode(name: str, s: str):
    tp = _TYPES[name]
    if tp in ("bool", bool):
        return s == "true"
    if tp in ("int", int):
        return int(s)
    if tp in ("float", float):
        return float(s)
    return s


def format_rows(rows: Iterable[CaseRow]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow([_encode(getattr(r, f)) for f in FIELDS])
    return buf.getvalue()


def read_rows(path) -> list[CaseRow]:
    """Rows of a rows.csv (header checked). A torn last line (no newline: a crash mid-write) is ignored."""
    path = Path(path)
    text = path.read_text()
    if not text:
        return []
    lines = text.split("\n")
    complete = lines[:-1]  # the part after the last newline is either empty or torn
    if not complete or complete[0] != ",".join(FIELDS):
        raise CampaignError(f"{path}:1: expected the header {','.join(FIELDS)!r}, found {lines[0][:80]!r}")
    rows = []
    for n, rec in enumerate(csv.reader(complete[1:]), start=2):
        if len(rec) != len(FIELDS):
            raise CampaignError(f"{path}:{n}: expected {len(FIELDS)} fields, found {len(rec)}")
        try:
            rows.append(CaseRow(**{f: _decode(f, v) for f, v in zip(FIELDS, rec, strict=True)}))
        except ValueError as exc:
            raise CampaignError(f"{path}:{n}: {exc}") from None
    return rows


class RowStore:
    """rows.csv of a results folder: what is done, append (crash-safe), and the final sorted rewrite."""

    def __init__(self, out: Path, spec: CampaignSpec) -> None:
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        spec_path = self.out / SPEC
        if spec_path.exists():
            try:
                old = load_campaign(spec_path)
            except ValueError as exc:
                raise CampaignError(f"{spec_path}: cannot read the campaign of this folder: {exc}") from None
            if old.digest != spec.digest:
                raise CampaignError(f"{self.out} holds the results of another campaign ({spec_path} differs from "
                                    f"{spec.path}); use another --out folder")
        else:
            spec_path.write_text(spec.text)
        self.path = self.out / ROWS
        self.rows: dict[int, CaseRow] = {}
        if self.path.exists() and self.path.stat().st_size:
            for r in read_rows(self.path):
                self.rows[r.case] = r
            self._rewrite()  # drops a torn tail so appends start on a fresh line
        else:
            self._rewrite()

    def _rewrite(self) -> None:
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w") as f:
            f.write(",".join(FIELDS) + "\n" + format_rows(sorted(self.rows.values(), key=lambda r: r.case)))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)

    def done(self, case: int) -> bool:
        return case in self.rows

    def add(self, rows: list[CaseRow]) -> None:
        with open(self.path, "a") as f:
            f.write(format_rows(rows))
            f.flush()
            os.fsync(f.fileno())
        for r in rows:
            self.rows[r.case] = r

    def finish(self) -> list[CaseRow]:
        self._rewrite()
        return sorted(self.rows.values(), key=lambda r: r.case)


# -- the campaign ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Task:
    """One work unit for a backend: a scenario and the controllers still to fly on it."""

    spec: CampaignSpec
    scenario: Scenario
    controllers: tuple[str, ...]
    mcap_dir: str | None = None


def run_task(task: Task) -> list[CaseRow]:
    """What a worker runs (module level, so process pools and Ray can ship it)."""
    return run_scenario(task.spec, task.scenario, task.controllers, task.mcap_dir)


class Progress:
    """A one-line progress bar on a stream (stderr): done/total cases, rate, time left."""

    def __init__(self, total: int, done: int = 0, stream=None, width: int = 28) -> None:
        self.total, self.done, self.stream, self.width = total, done, stream, width
        self.start_done = done
        self.t0 = time.monotonic()

    def update(self, n: int) -> None:
        self.done += n
        if self.stream is None:
            return
        frac = self.done / self.total if self.total else 1.0
        fill = int(round(frac * self.width))
        dt = time.monotonic() - self.t0
        rate = (self.done - self.start_done) / dt if dt > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        eta = f"{left:5.0f} s left" if math.isfinite(left) else "     "
        self.stream.write(f"\r[{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.total} cases "
                          f"{rate * 60:6.1f}/min {eta}")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def run_campaign(spec: CampaignSpec, out, backend=None, mcap: bool = False, progress=sys.stderr) -> list[CaseRow]:
    """Run every case of ``spec`` not yet in ``out``/rows.csv on ``backend`` (default: serial); all rows."""
    from spgc_drone.evaluation.backends import SerialBackend

    backend = backend or SerialBackend()
    store = RowStore(Path(out), spec)
    mcap_dir = str(Path(out) / "mcap") if mcap else None
    tasks = []
    for sc in scenarios(spec):
        todo = tuple(c for i, c in enumerate(spec.controllers)
                     if not store.done(sc.index * len(spec.controllers) + i))
        if todo:
            tasks.append(Task(spec, sc, todo, mcap_dir))
    total = len(scenarios(spec)) * len(spec.controllers)
    bar = Progress(total, len(store.rows), progress)
    for rows in backend.map(run_task, tasks):
        store.add(rows)
        bar.update(len(rows))
    return store.finish()
