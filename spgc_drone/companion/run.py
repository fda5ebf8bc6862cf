"""``spgc fly`` end to end: mission -> plan and certificate -> simulator -> flight -> log -> report.

``fly_mission`` is a chain of stages: load, plan, build the controller, connect, fly, report. A stage that
cannot go on raises ``_Stop`` with the outcome to return; the exit codes are ``ExitCode``.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np

from sim.physics.collision import without_floor  # resting on the floor is not a collision
from spgc_drone.companion.collector import LOCKSTEP_YOUNG, young_collections_only
from spgc_drone.companion.cores import Placement, shared_core
from spgc_drone.companion.flight import FlightOptions, FlightResult, FlightRunner, SafetyResponse
from spgc_drone.companion.inprocess import InProcessLink, inprocess_server
from spgc_drone.companion.launcher import SimProcess, start_sim
from spgc_drone.companion.link import LinkError, MavlinkLink
from spgc_drone.companion.measurewatch import FIRST_MEASUREMENT_TIMEOUT
from spgc_drone.companion.priority import Priority, flight_priority
from spgc_drone.companion.streamrate import control_rate
from spgc_drone.control.config import ControllerConfig, ControlMode, controller_preset
from spgc_drone.control.position import GainError
from spgc_drone.control.quad import SPGCQuadController
from spgc_drone.log.events import FLIGHT_END
from spgc_drone.log.metadata import collect_metadata
from spgc_drone.log.reader import open_log
from spgc_drone.log.recorder import Recorder
from spgc_drone.log.recorder_process import RecorderProcess, WriterProcessError
from spgc_drone.log.report import safety_report
from spgc_drone.mission import MissionError, load_mission
from spgc_drone.mission.limits import control_rate_problem, log_dir_error
from spgc_drone.mission.schema import Mission
from spgc_drone.planning import PlanError, plan_mission, plan_mission_flight
from spgc_drone.planning.tvbound import corridor_bound

LOCKSTEP_TELEMETRY_TIMEOUT = 10.0
"""Lockstep: the vehicle waits for the companion, so a long gap (a busy machine) is harmless (wall s)."""
REALTIME_TELEMETRY_TIMEOUT = 2.0
"""Real time: the vehicle flies on without commands; the autopilot's own offboard-loss failsafe acts at 1 s."""
EXTERNAL_TELEMETRY_TIMEOUT = 5.0
"""--connect to another autopilot over a real link."""
STARTUP_TIMEOUT = 60.0
"""Wall seconds the bundled simulator may take to send its first heartbeat (seconds on a loaded machine)."""
CAPTURE_TIME = 1.0
"""Settling time at the start between the certified climb and the track (s)."""

class ExitCode(IntEnum):
    """What ``spgc fly`` exits with."""

    OK = 0  # the run kept its guarantee
    BROKEN = 1  # it broke it (or collided)
    BAD_MISSION = 2  # bad mission file (or flags that do not fit it)
    REFUSED = 3  # the plan was refused before arming
    ABORTED = 4  # the flight was aborted (telemetry lost, simulator died, autopilot refused)
    INCOMPLETE = 5  # the evidence is incomplete (interrupted, capped or unfinished flight): no PASS


EXIT_OK, EXIT_BROKEN, EXIT_BAD_MISSION, EXIT_REFUSED, EXIT_ABORTED, EXIT_INCOMPLETE = ExitCode


@dataclass(frozen=True)
class FlyRequest:
    mission: str | Path | Mission  # a mission file, or a Mission already validated (a campaign case)
    connect: str | None = None  # None: the mission's connection.url
    lockstep: bool | None = None  # None: the mission's connection.lockstep
    mode: str | None = None
    preset: str | None = None
    log_dir: str | None = None
    safety_response: str = "log"
    quiet: bool = False
    inprocess: bool = False
    telemetry_timeout: float | None = None  # None: connection.telemetry_timeout, else a default per link
    measurement_timeout: float | None = None  # None: connection.measurement_timeout, else 10 s
    control_rate_hz: float | None = None  # real time and --connect: None: connection.control_rate_hz, else 250
    max_flight_time: float | None = None  # None: the mission's max_flight_time, else 2 x the plan + 30 s
    startup_timeout: float = STARTUP_TIMEOUT
    margin_threshold: float = 0.2
    controller: str | None = None
    record: bool = True  # False only to measure what logging costs (spgc bench): no log, no report
    sim_args: tuple[str, ...] = ()  # extra `python -m sim` flags for the bundled simulator (stream timing)
    # Raise the flight stack's priority for the flight (spgc_drone.companion.priority): `spgc fly` does; a
    # campaign's parallel workers do not (they would only compete with each other above the machine's work).
    priority: bool = False
    # With priority, a real-time flight also asks for the real-time policy (SCHED_RR); False: the nice value only.
    realtime_policy: bool = True
    # Lockstep with the bundled simulator: the companion and the simulator share one CPU core
    # (spgc_drone.companion.cores); False: the scheduler places each.
    share_core: bool = True
    # With share_core: only where this machine hands a step over to another core slowly (cores.shared_core's
    # round trips, timed before the simulator starts); False: one CPU without the measurement (--one-core).
    measure_placement: bool = True
    # Who records the log: "process", a recorder in a writer process of its own (off the flight's CPU when it has
    # one: spgc_drone.log.recorder_process), or "inline", the flight's process.
    log_writer: str = "process"


@dataclass
class FlyOutcome:
    exit_code: int
    error: str = ""
    log_path: Path | None = None
    report: object | None = None
    flight: FlightResult | None = None
    priority: Priority | None = None  # the nice value and policy it ran at (None: it stopped before it flew)
    placement: Placement | None = None  # where a lockstep flight and its simulator ran (None: it stopped first)


class _Stop(Exception):
    """A stage ends the run early with this outcome."""

    def __init__(self, outcome: FlyOutcome) -> None:
        super().__init__(outcome.error)
        self.outcome = outcome


def _stop(code: ExitCode, error: str, log_path: Path | None = None) -> _Stop:
    return _Stop(FlyOutcome(code, error, log_path))


@dataclass
class _Flight:
    """What the stages build up for one flight."""

    mission: Mission
    config: ControllerConfig
    mode: ControlMode
    plan: Any = None  # a planning Plan once planned
    flight_plan: Any = None  # its whole-flight FlightPlan
    controller: Any = None  # SP-PGC, a registry controller, or None (baseline mode)
    options: FlightOptions | None = None
    connect: str | None = None
    lockstep: bool = True
    timeout: float = REALTIME_TELEMETRY_TIMEOUT
    rate_hz: float = 1000.0  # the control rate the law is built for (spgc_drone.companion.streamrate)
    rec: Recorder | RecorderProcess | None = None
    sim: SimProcess | None = None
    link: MavlinkLink | None = None
    pending: list = field(default_factory=list)
    runner: FlightRunner | None = None
    bound: Any = None  # `bound: corridor`: the proved eps(t) schedule (spgc_drone.planning.tvbound)
    placement: Placement | None = None  # lockstep: the CPU the companion shares with its simulator
    log_failure: str = ""  # why the log's writer process ended before the flight did ("" if it did not)


def _say(req: FlyRequest, text: str) -> None:
    if not req.quiet:
        print(text, flush=True)


def resolve_connection(req: FlyRequest, mission) -> tuple[str | None, bool, float]:
    """(url, lockstep, telemetry timeout): the flags first, then the mission's ``connection`` keys, then defaults.

    Lockstep: ``--lockstep``/``--realtime``; else for the bundled simulator ``connection.lockstep`` (default
    true); for an autopilot at a url (``--connect`` or ``connection.url``) real time, as a real autopilot runs,
    unless the mission's connection block names a url and sets ``lockstep`` itself."""
    conn = mission.connection
    connect = req.connect if req.connect is not None else conn.url
    if req.lockstep is not None:
        lockstep = req.lockstep
    elif connect is None:
        lockstep = conn.lockstep is not False
    else:
        lockstep = conn.url is not None and bool(conn.lockstep)
    timeout = req.telemetry_timeout or getattr(conn, "telemetry_timeout", None) or (
        (LOCKSTEP_TELEMETRY_TIMEOUT if lockstep else REALTIME_TELEMETRY_TIMEOUT) if connect is None
        else EXTERNAL_TELEMETRY_TIMEOUT)
    return connect, bool(lockstep), float(timeout)


def _source(req: FlyRequest, mission) -> str:
    return mission.name if isinstance(req.mission, Mission) else str(req.mission)


def _auto_eps(req: FlyRequest, mission) -> tuple[Mission, str]:
    """``eps: auto``: the mission with the envelope search's bound (cached per mission text), or why not."""
    if not getattr(mission, "eps_auto", False):
        return mission, ""
    from spgc_drone.evaluation.envelope import resolve_eps
    from spgc_drone.planning import PlanError

    try:
        return resolve_eps(mission, progress=lambda text: _say(req, text)), ""
    except (ValueError, PlanError) as exc:
        return mission, str(exc)


def _log_auto_eps(rec, mission) -> None:
    """An event at the start of the log saying where an automatic eps came from (the metadata holds the search)."""
    search = getattr(mission, "envelope_search", None)
    if rec is not None and search:
        rec.event(0.0, "info", f"eps auto: {mission.eps_hi[0] * 1e3:.2f} mm from the envelope search "
                  f"({search['flights']} flights; metadata envelope_search)")


def fly_mission(req: FlyRequest) -> FlyOutcome:
    """Fly one mission: load, plan, build the controller, connect, fly, report."""
    try:
        mission = _load(req)
        if str(mission.kind) == "arm":
            return _fly_arm(req, mission)
        f = _choose_controller(req, mission)
        _plan(req, f)
        _build_controller(req, f)
        _options(req, f)
        # Raised before the simulator starts, so that it inherits it; restored when the flight is over.
        realtime = req.realtime_policy and not (f.lockstep or req.inprocess)
        share = req.share_core and f.lockstep and not req.inprocess and f.connect is None
        with flight_priority(req.priority, realtime=realtime) as priority, \
                shared_core(share, measure=req.measure_placement) as placement:
            if priority.requested and not priority.obtained:
                print(f"priority: {priority.text()}", file=sys.stderr, flush=True)
            f.placement = placement
            _open_log(req, f, priority)
            try:
                _connect(req, f)
                result = _fly(req, f)
            finally:
                if f.sim is not None:
                    f.sim.stop()
                if f.rec is not None:
                    try:
                        f.rec.close()
                    except WriterProcessError as exc:  # said on stderr when it happened; the report shows the cut
                        f.log_failure = str(exc)
        if f.rec is not None and f.rec.writer_cpu_s is not None:
            result.stats["writer_cpu_per_step_us"] = round(f.rec.writer_cpu_s / max(result.samples, 1) * 1e6, 1)
        outcome = _report(req, f, result)
        outcome.priority, outcome.placement = priority, placement
        return outcome
    except _Stop as stop:
        return stop.outcome


# --- the stages -------------------------------------------------------------------------------------------
def _load(req: FlyRequest) -> Mission:
    try:
        mission = req.mission if isinstance(req.mission, Mission) else load_mission(req.mission)
    except (MissionError, OSError) as exc:
        raise _stop(ExitCode.BAD_MISSION, str(exc)) from exc
    mission, problem = _auto_eps(req, mission)
    if problem:
        raise _stop(ExitCode.REFUSED, problem)
    return mission


def _fly_arm(req: FlyRequest, mission: Mission) -> FlyOutcome:
    """An arm mission: the arm module flies it from its file."""
    if isinstance(req.mission, Mission):
        return FlyOutcome(ExitCode.BAD_MISSION, f"{mission.name}: an arm mission is flown from its file")
    from spgc_drone.arm.api import run_arm_mission  # arm stack: 1.6 s of imports (load 36), arm only

    problem = log_dir_error(mission, req.log_dir)
    if problem:
        return FlyOutcome(ExitCode.BAD_MISSION, problem)
    arm = run_arm_mission(req.mission, log_dir=req.log_dir or mission.logging.dir,
                          say=(lambda *_: None) if req.quiet else print)
    if arm.metrics is not None:  # the table `spgc arm` prints, and the verdict line it stands for
        from spgc_drone.arm.metrics import HEADER

        print(f"{HEADER}\n{arm.metrics.row(arm.mission.name)}", flush=True)
    if req.quiet and arm.log_path is not None:
        print(f"log: {arm.log_path}", flush=True)
    if not arm.certified:  # refused before the run, as a drone's refused plan
        return FlyOutcome(ExitCode.REFUSED, f"{mission.name}: refused before the run: {arm.certificate_text}")
    return FlyOutcome(ExitCode.OK if arm.ok else ExitCode.BROKEN, "", arm.log_path)


def _choose_controller(req: FlyRequest, mission: Mission) -> _Flight:
    """The controller preset and the control mode: the flags first, then the mission's."""
    config = mission.controller if req.preset is None else controller_preset(req.preset)
    mode = ControlMode(req.mode or config.mode)
    if mode is ControlMode.ATTITUDE and config.preset == "default":
        # The torque-mode default is too stiff for an autopilot's own, slower attitude loop.
        config = controller_preset("attitude")
        _say(req, "attitude mode: using the 'attitude' controller preset (see spgc_drone/control/config.py)")
    return _Flight(mission, config, mode)


def _plan(req: FlyRequest, f: _Flight) -> None:
    """The certified track and the whole flight around it (climb, capture, track, hold, descent)."""
    mission = f.mission
    t0 = time.perf_counter()
    try:
        plan = plan_mission(mission)
        flight_plan = plan_mission_flight(mission, plan, CAPTURE_TIME)
        if mission.bound is not None:
            f.bound = corridor_bound(flight_plan, mission.bound, mission.sim.rate_hz)
    except PlanError as exc:
        raise _stop(ExitCode.REFUSED, str(exc)) from exc
    _say(req, f"plan: {plan.length:.1f} m in {plan.duration:.1f} s, min tube margin per axis "
              f"{np.round(plan.min_tube_margin * 1e3, 1).tolist()} mm, certified in "
              f"{(time.perf_counter() - t0) * 1e3:.0f} ms")
    columns = min(flight_plan.climb_certificate.min_margin, flight_plan.descent_certificate.min_margin)
    _say(req, f"whole flight: {flight_plan.duration:.1f} s (climb, capture, track, hold, descent to the landing "
              f"spot {(np.round(flight_plan.landing_spot, 2) + 0.0).tolist()}), take-off and landing columns certified "
              f"(margin >= {columns:.3f} m)")
    if f.bound is not None:
        lo, hi = f.bound.track_min(flight_plan.tracking_start, flight_plan.tracking_end)
        _say(req, f"bound: corridor, eps(t) on the track from {min(lo.min(), hi.min()):.3f} to "
                  f"{max(f.bound.lo.max(), f.bound.hi.max()):.3f} m ({f.bound.message})")
    f.plan, f.flight_plan = plan, flight_plan


def _control_rate(req: FlyRequest, f: _Flight) -> None:
    """The link (lockstep or not) and the control rate: the physics rate in lockstep, else the flag's, the
    mission's connection.control_rate_hz or the default."""
    mission = f.mission
    f.connect, f.lockstep, f.timeout = resolve_connection(req, mission)
    physics = mission.sim.rate_hz
    if req.control_rate_hz is not None:
        if f.lockstep or req.inprocess:
            raise _stop(ExitCode.BAD_MISSION, f"control rate {req.control_rate_hz:g} Hz: a lockstep flight runs at "
                                              f"the physics rate (sim.rate_hz = {physics:g} Hz); the control rate "
                                              "is for real time and --connect")
        problem = control_rate_problem(req.control_rate_hz, physics)
        if problem:
            raise _stop(ExitCode.BAD_MISSION, f"control rate: expected {problem}, found {req.control_rate_hz:g}")
    asked = req.control_rate_hz if req.control_rate_hz is not None else mission.connection.control_rate_hz
    f.rate_hz = control_rate(f.lockstep or req.inprocess, physics, asked)  # in-process: step-locked


def _build_controller(req: FlyRequest, f: _Flight) -> None:
    """SP-PGC with the chosen preset, a registry controller (--controller), or none (baseline mode)."""
    _control_rate(req, f)
    mission, rate = f.mission, f.rate_hz
    if req.controller is not None:
        from spgc_drone.evaluation.registry import make_controller  # baselines: 0.5 s of imports, on request

        if f.mode is not ControlMode.TORQUE:
            raise _stop(ExitCode.BAD_MISSION, f"--controller {req.controller} flies in torque mode only")
        try:
            f.controller = make_controller(req.controller, mission.eps_lo, mission.eps_hi, rate)
        except ValueError as exc:
            raise _stop(ExitCode.BAD_MISSION, str(exc)) from exc
    elif f.mode is not ControlMode.BASELINE:
        try:
            f.controller = SPGCQuadController(f.config, mission.eps_lo, mission.eps_hi, rate)
        except GainError as exc:
            raise _stop(ExitCode.BAD_MISSION, f"{_source(req, mission)}: controller: {exc}") from exc


def _options(req: FlyRequest, f: _Flight) -> None:
    """The flight's options: rates, the take-off altitude, the safety response and every timeout."""
    mission = f.mission
    rate, timeout = mission.sim.rate_hz, f.timeout
    ground_z = float(np.asarray(mission.world.bounds_hi)[2]) if mission.world is not None else 0.0
    assert mission.start is not None  # a quadrotor mission has one
    max_flight_time = req.max_flight_time or getattr(mission, "max_flight_time", None)
    asked = None if f.lockstep or req.inprocess else f.rate_hz  # real time: asked of the autopilot, and checked
    f.options = FlightOptions(mode=f.mode, rate_hz=f.rate_hz, stream_rate_hz=asked, grid_rate_hz=rate,
                              takeoff_altitude=ground_z - float(mission.start[2]),
                              ground_z=ground_z, capture_time=CAPTURE_TIME, hold_time=mission.duration_hold,
                              safety_response=SafetyResponse(req.safety_response), truth_rate_hz=rate,
                              margin_threshold=req.margin_threshold, telemetry_timeout=timeout,
                              connect_timeout=max(req.startup_timeout, timeout), max_flight_time=max_flight_time,
                              measurement_timeout=(req.measurement_timeout or mission.connection.measurement_timeout
                                                   or FIRST_MEASUREMENT_TIMEOUT))


def _open_log(req: FlyRequest, f: _Flight, priority: Priority) -> None:
    """The MCAP log with the run's metadata and scene, after checking its folder (no log file on bad input)."""
    if not req.record:
        return
    mission, plan = f.mission, f.plan
    rate = mission.sim.rate_hz
    problem = log_dir_error(mission, req.log_dir, plan.duration + mission.duration_hold, rate)
    if problem:  # before the simulator starts or a log file exists
        raise _stop(ExitCode.BAD_MISSION, problem)
    meta = collect_metadata(mission, controller_mode=f.mode.value, controller_preset=f.config.preset,
                            controller_name=req.controller or f"spgc ({f.config.preset})",
                            lockstep=f.lockstep or req.inprocess, connect=f.connect or "bundled simulator",
                            controller_P_max=_effective_cap(f.controller), priority=priority.to_dict(),
                            placement=f.placement.to_dict() if f.placement else None, control_rate_hz=f.rate_hz)
    log_dir = req.log_dir or getattr(mission.logging, "dir", None) or "logs"
    cpus = _writer_cpus(req, f.placement)
    if cpus is None:
        f.rec = Recorder.create(log_dir, mission.name, meta)
    else:
        f.rec = RecorderProcess.create(log_dir, mission.name, meta, cpus=cpus)
    _log_auto_eps(f.rec, mission)
    try:
        f.rec.scene(0.0, mission.world, plan.reference.evaluate(np.linspace(0, plan.duration, 200))[0])
    except BaseException:
        f.rec.close()
        raise


def _writer_cpus(req: FlyRequest, placement: Placement | None) -> set[int] | None:
    """Where the log is recorded: the CPUs of a writer process, those the flight does not run on (empty: the
    scheduler's choice), or None for this process (asked for, or where the flight has one CPU only: a writer
    process there would take its time from the flight's)."""
    if req.log_writer not in ("process", "inline"):
        raise ValueError(f"log_writer must be 'process' or 'inline', got {req.log_writer!r}")
    if req.log_writer == "inline":
        return None
    if placement is not None and placement.cpu is not None:
        cpus = set(placement.allowed) - {placement.cpu}
        return cpus or None
    allowed = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else range(os.cpu_count() or 1)
    return set() if len(allowed) >= 2 else None


def _connect(req: FlyRequest, f: _Flight) -> None:
    """The link to the autopilot: the in-process simulator, the bundled one, or --connect's URL."""
    rec = f.rec

    def log_frame(direction: str, raw: bytes) -> None:
        assert rec is not None
        runner = f.runner
        if runner is not None and runner.rec_held is not None:  # a step's frames wait with its other writes
            runner.rec_held.mavlink(runner.t, direction, raw)
        else:
            rec.mavlink(0.0, direction, raw)

    on_frame = log_frame if rec is not None else None
    if req.inprocess:
        # One epoch for the simulator's SYSTEM_TIME and the log's times.
        server = inprocess_server(f.mission, unix_epoch_us=rec.unix_epoch_ns // 1000 if rec is not None else None)
        f.link = InProcessLink(server, on_frame=on_frame)
        _say(req, "simulator in-process (lockstep, no sockets)")
        return
    url = f.connect
    if url is None:
        epoch = ["--unix-epoch-us", str(rec.unix_epoch_ns // 1000)] if rec is not None else []
        f.sim = start_sim(f.mission, lockstep=f.lockstep, extra=list(req.sim_args) + epoch)
        url = f.sim.url
        how = ("real time" if not f.lockstep else "lockstep" if f.placement is None
               else f"lockstep; {f.placement.text()}")
        _say(req, f"simulator started ({how}), companion on {url}")
    else:  # an autopilot already running, or nothing there: say what is awaited, and for how long
        assert f.options is not None
        _say(req, f"connecting to {url}: waiting up to {f.options.connect_timeout:.0f} s for the autopilot")
    try:
        f.link = MavlinkLink(url, on_frame=on_frame)
        if f.sim is not None:
            f.pending = f.sim.wait_ready(f.link, req.startup_timeout)
    except LinkError as exc:
        if rec is not None:
            rec.event(0.0, "error", f"{FLIGHT_END}: aborted: {exc}")
        raise _stop(ExitCode.ABORTED, str(exc), rec.path if rec else None) from exc


def _fly(req: FlyRequest, f: _Flight) -> FlightResult:
    """The flight itself, with SIGINT and SIGTERM landing along the certified path."""
    mission, link = f.mission, f.link
    assert link is not None and f.options is not None  # connected, with the options built
    runner = f.runner = FlightRunner(link, mission, f.flight_plan, f.controller, f.rec, f.options,
                                     world=without_floor(mission.world),
                                     progress=None if req.quiet else (lambda s: print(s, flush=True)),
                                     bound=f.bound)
    runner.pending = f.pending
    previous = {}
    if threading.current_thread() is threading.main_thread():
        # SIGTERM behaves as Ctrl-C: land along the certified path, disarm, complete the log.
        for signum, name in ((signal.SIGINT, "SIGINT (Ctrl-C)"), (signal.SIGTERM, "SIGTERM")):
            previous[signum] = signal.signal(signum, lambda *_, n=name: runner.interrupt(f"interrupted by {n}"))
    try:
        wall, cpu = time.perf_counter(), time.process_time()
        with young_collections_only(LOCKSTEP_YOUNG if f.lockstep or req.inprocess else None):
            result = runner.run()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        result.stats["process_cpu_per_step_us"] = round(cpu / max(result.samples, 1) * 1e6, 1)
        result.stats["wall_s"] = round(wall, 2)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        link.close()
    sim = f.sim
    if sim is not None and not sim.alive() and result.phase.value != "done":
        result.reason = f"the simulator exited (code {sim.process.returncode}) mid-flight; {result.reason}"
    steps = (f"companion {result.stats['process_cpu_per_step_us']:.0f} us CPU per control step" if result.samples
             else "no control step")
    _say(req, f"flight: {result.reason}; {result.sim_time:.1f} s of sim time in {wall:.1f} s wall "
              f"({result.sim_time / max(wall, 1e-9):.1f}x real time), {steps} "
              f"(busy {cpu / max(wall, 1e-9) * 100:.0f} % of the wall time)")
    return result


def _report(req: FlyRequest, f: _Flight, result: FlightResult) -> FlyOutcome:
    """The safety report from the log just written, and the exit code it and the flight's outcome give."""
    rec = f.rec
    if rec is None:
        return FlyOutcome(ExitCode.OK if result.ok else ExitCode.ABORTED, result.reason if not result.ok else "",
                          None, None, result)
    report = safety_report(open_log(rec.path))
    text = report.text()
    if req.quiet:  # quiet hides progress, never the evidence: the verdict line and where the log is
        text = next((ln for ln in text.splitlines() if ln.startswith("VERDICT")), text.splitlines()[-1])
    print(text, flush=True)
    print(f"log: {rec.path}", flush=True)
    if f.log_failure:  # the log ends before the flight did: it cannot show the flight whole
        print(f"log: {f.log_failure}; the log ends where it stopped", flush=True)
        return FlyOutcome(ExitCode.INCOMPLETE if report.verdict != "FAIL" else ExitCode.BROKEN, f.log_failure,
                          rec.path, report, result)
    if not result.ok:
        code = ExitCode.INCOMPLETE if result.outcome in ("interrupted", "time cap") else ExitCode.ABORTED
        return FlyOutcome(code, result.reason, rec.path, report, result)
    if report.ok:
        code = ExitCode.OK
    else:
        code = ExitCode.INCOMPLETE if report.verdict == "INCOMPLETE" else ExitCode.BROKEN
    return FlyOutcome(code, "", rec.path, report, result)


def _effective_cap(controller) -> float | None:
    """The barrier cap the position law flies with (derived from the loop where the preset says so)."""
    gains = getattr(getattr(controller, "position", None), "gains", None)
    return None if gains is None or gains.P_max is None else float(gains.P_max)


def main() -> None:  # pragma: no cover - convenience for `python -m spgc_drone.companion.run`
    sys.exit(fly_mission(FlyRequest(mission=sys.argv[1])).exit_code)
