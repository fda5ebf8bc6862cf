"""Run a campaign: every scenario x every controller, one compact row per case, resumable, on any backend.

Layout of a results folder ``OUT``:
- ``campaign.yaml``: the campaign file as given (a folder belongs to one campaign: its digest is checked);
- ``rows.csv``: one row per finished case (CaseRow fields), appended and fsynced as cases finish, rewritten
  sorted by case index when the campaign completes, so an interrupted-then-resumed campaign ends with the
  same file, byte for byte, as an uninterrupted one; floats are written with repr (exact round trip);
- ``mcap/``: with ``mcap=True``, the full log of each case (``<case_id>`` in the file name).

Work unit: one scenario (plan once, fly each controller still missing). A case that was finished (flown, or
refused by the planner) is never run again; a case that crashed in code (status ``error``) is run again on
resume, its new row replacing the old; a torn last line (a crash while writing) is dropped and that case re-run.
"""

from __future__ import annotations

import csv
import io
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, fields
from pathlib import Path

from spgc_drone.evaluation.rows import (  # noqa: F401  (CaseRow, FIELDS, world_of: this module's public names)
    FIELDS,
    CaseRow,
    case_id,
    case_row,
    plan_scenario,
    sim_config,
    world_of,
)
from spgc_drone.evaluation.spec import CampaignSpec, Runner, Scenario, load_campaign, scenarios

ROWS = "rows.csv"
SPEC = "campaign.yaml"


class CampaignError(ValueError):
    """A results folder that cannot take this campaign (another campaign's rows, unreadable rows)."""


_TYPES = {f.name: f.type for f in fields(CaseRow)}


# -- the flight of one case --------------------------------------------------------------------------------

def run_scenario(spec: CampaignSpec, sc: Scenario, controllers: Iterable[str], mcap_dir: str | None = None
                 ) -> list[CaseRow]:
    """Plan the scenario's world once and fly each named controller on it, case by case (in-process
    harness, or the full MAVLink stack when the campaign's runner is lockstep)."""
    if spec.runner is Runner.LOCKSTEP:
        from spgc_drone.evaluation.lockstep import run_scenario_lockstep

        return run_scenario_lockstep(spec, sc, controllers, mcap_dir)
    names = list(controllers)
    planned = plan_scenario(spec, sc)
    if planned.plan is None:
        return [case_row(spec, sc, c, "refused", message=planned.refusal) for c in names]
    from spgc_drone.evaluation.single import run_planned

    return run_planned(spec, sc, names, planned, mcap_dir)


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
        """A case is done once it has a row that is not a crash: a crashed case is flown again on resume."""
        row = self.rows.get(case)
        return row is not None and row.status != "error"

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
    """One work unit for a backend: scenarios, each with the controllers still to fly on it."""

    spec: CampaignSpec
    items: tuple[tuple[Scenario, tuple[str, ...]], ...]
    mcap_dir: str | None = None
    batched: bool = True  # False: every case alone, as campaigns were once flown (the benchmark's baseline)


def _fly_batched(task: Task) -> list[CaseRow]:
    """In-process: controllers with a batched form fly together (evaluation.batch); the others, and every
    case when full MCAP logs are asked for (the batched runner keeps no traces), case by case."""
    from spgc_drone.evaluation.batch import scenario_rows

    if task.mcap_dir or not task.batched:
        return [r for sc, names in task.items for r in run_scenario(task.spec, sc, names, task.mcap_dir)]
    return scenario_rows(task.spec, list(task.items))


def _fly_each(task: Task) -> list[CaseRow]:
    """Case by case (the MAVLink lockstep runner flies one mission per case)."""
    return [r for sc, names in task.items for r in run_scenario(task.spec, sc, names, task.mcap_dir)]


@dataclass(frozen=True)
class RunnerEntry:
    """How a campaign runner flies a work unit, and how many scenarios make one."""

    fly: Callable[[Task], list[CaseRow]]
    batched: bool  # True: many scenarios per task (one batch); False: one scenario per task


RUNNERS: dict[Runner, RunnerEntry] = {
    Runner.INPROCESS: RunnerEntry(_fly_batched, batched=True),
    Runner.LOCKSTEP: RunnerEntry(_fly_each, batched=False),
}
"""The one place that says which runner flies which cases (see _fly_batched for the exceptions)."""

MAX_BATCH = 256
"""Scenarios per batched task at most (the batched runner's gain levels off by N = 256)."""
MIN_BATCH = 64
"""Scenarios per batched task at least, when there are enough for every worker."""


def run_task(task: Task) -> list[CaseRow]:
    """What a worker runs (module level, so process pools and Ray can ship it)."""
    return RUNNERS[task.spec.runner].fly(task)


def make_tasks(spec: CampaignSpec, todo: list[tuple[Scenario, tuple[str, ...]]], workers: int,
               mcap_dir: str | None = None, batched: bool = True, batch: int | None = None) -> list[Task]:
    """Split the cases still to fly into work units: one scenario each (case-by-case runners), or batches
    of scenarios (a batched runner): ``batch`` each if given, else sized so that every worker gets several."""
    if not todo:
        return []
    if not (batched and RUNNERS[spec.runner].batched) or mcap_dir:
        size = 1
    elif batch is not None:
        size = max(1, batch)
    else:
        workers = max(workers, 1)
        # Several batches per worker (the last ones balance the load), but not so small that batching stops
        # paying (MIN_BATCH), unless that would leave a worker idle.
        size = min(MAX_BATCH, max(math.ceil(len(todo) / (6 * workers)), min(MIN_BATCH, math.ceil(len(todo) / workers))))
    return [Task(spec, tuple(todo[i:i + size]), mcap_dir, batched) for i in range(0, len(todo), size)]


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


def run_campaign(spec: CampaignSpec, out, backend=None, mcap: bool = False, progress=sys.stderr,
                 batched: bool = True, batch: int | None = None) -> list[CaseRow]:
    """Run every case of ``spec`` not yet in ``out``/rows.csv on ``backend`` (default: serial); all rows.

    ``batched=False`` flies every case alone (the same rows, to the batched runner's rounding; slower).
    ``batch``: scenarios per work unit (default: 64-256, fewer if a worker would be idle); rows are saved
    per work unit, so a smaller batch loses less to a crash."""
    from spgc_drone.evaluation.backends import SerialBackend

    backend = backend or SerialBackend()
    store = RowStore(Path(out), spec)
    mcap_dir = str(Path(out) / "mcap") if mcap else None
    todo = []
    for sc in scenarios(spec):
        names = tuple(c for i, c in enumerate(spec.controllers)
                      if not store.done(sc.index * len(spec.controllers) + i))
        if names:
            todo.append((sc, names))
    workers = getattr(backend, "jobs", 1)  # LocalBackend, RayBackend: batches cut so every worker gets several
    tasks = make_tasks(spec, todo, workers, mcap_dir, batched, batch)
    total = len(scenarios(spec)) * len(spec.controllers)
    bar = Progress(total, total - sum(len(names) for _, names in todo), progress)
    for rows in backend.map(run_task, tasks):
        store.add(rows)
        bar.update(len(rows))
    return store.finish()
