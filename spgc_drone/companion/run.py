"""``spgc fly`` end to end: mission -> plan and certificate -> simulator -> flight -> log -> report.

Exit codes: 0 the run kept its guarantee; 1 it broke it (or collided); 2 bad mission file; 3 the plan was refused
before arming; 4 the flight was aborted (telemetry lost, simulator died, autopilot refused); 5 the evidence is
incomplete (interrupted, capped or otherwise unfinished flight), so no PASS can be given.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

EXIT_OK, EXIT_BROKEN, EXIT_BAD_MISSION, EXIT_REFUSED, EXIT_ABORTED, EXIT_INCOMPLETE = 0, 1, 2, 3, 4, 5


@dataclass(frozen=True)
class FlyRequest:
    mission: str
    connect: str | None = None
    lockstep: bool = True
    mode: str | None = None
    preset: str | None = None
    log_dir: str | None = None
    safety_response: str = "log"
    quiet: bool = False
    inprocess: bool = False
    telemetry_timeout: float | None = None
    margin_threshold: float = 0.2
    controller: str | None = None
    record: bool = True  # False only to measure what logging costs (spgc bench): no log, no report


@dataclass
class FlyOutcome:
    exit_code: int
    error: str = ""
    log_path: Path | None = None
    report: object | None = None
    flight: object | None = None


def _say(req: FlyRequest, text: str) -> None:
    if not req.quiet:
        print(text, flush=True)


def fly_mission(req: FlyRequest) -> FlyOutcome:

    import numpy as np

    from spgc_drone.companion.flight import FlightOptions, FlightRunner, SafetyResponse
    from spgc_drone.companion.launcher import start_sim
    from spgc_drone.companion.link import LinkError, MavlinkLink
    from spgc_drone.companion.setpoints import ControlMode
    from spgc_drone.control.config import controller_preset
    from spgc_drone.control.position import GainError
    from spgc_drone.control.quad import SPGCQuadController
    from spgc_drone.log.metadata import collect_metadata
    from spgc_drone.log.reader import open_log
    from spgc_drone.log.recorder import Recorder
    from spgc_drone.log.report import safety_report
    from spgc_drone.mission import MissionError, load_mission
    from spgc_drone.planning import PlanError, plan_mission

    try:
        mission = load_mission(req.mission)
    except (MissionError, OSError) as exc:
        return FlyOutcome(EXIT_BAD_MISSION, str(exc))
    if str(mission.kind) == "arm":
        from spgc_drone.arm.api import run_arm_mission

        arm = run_arm_mission(req.mission, log_dir=req.log_dir or "logs", say=(lambda *_: None) if req.quiet else print)
        return FlyOutcome(EXIT_OK if arm.ok else EXIT_BROKEN, "", arm.log_path)
    config = mission.controller if req.preset is None else controller_preset(req.preset)
    mode = ControlMode(req.mode or config.mode)
    if mode is ControlMode.ATTITUDE and config.preset == "default":
        # The torque-mode default is too stiff for an autopilot's own, slower attitude loop.
        config = controller_preset("attitude")
        _say(req, "attitude mode: using the 'attitude' controller preset (see spgc_drone/control/config.py)")
    t0 = time.perf_counter()
    try:
        plan = plan_mission(mission)
    except PlanError as exc:
        return FlyOutcome(EXIT_REFUSED, str(exc))
    _say(req, f"plan: {plan.length:.1f} m in {plan.duration:.1f} s, min tube margin per axis "
              f"{np.round(plan.min_tube_margin * 1e3, 1).tolist()} mm, certified in "
              f"{(time.perf_counter() - t0) * 1e3:.0f} ms")
    rate = mission.sim.rate_hz
    controller = None
    if req.controller is not None:
        from spgc_drone.evaluation.registry import make_controller

        if mode is not ControlMode.TORQUE:
            return FlyOutcome(EXIT_BAD_MISSION, f"--controller {req.controller} flies in torque mode only")
        try:
            controller = make_controller(req.controller, mission.eps_lo, mission.eps_hi, rate)
        except ValueError as exc:
            return FlyOutcome(EXIT_BAD_MISSION, str(exc))
    elif mode is not ControlMode.BASELINE:
        try:
            controller = SPGCQuadController(config, mission.eps_lo, mission.eps_hi, rate)
        except GainError as exc:
            return FlyOutcome(EXIT_BAD_MISSION, f"{req.mission}: controller: {exc}")
    ground_z = float(np.asarray(mission.world.bounds_hi)[2]) if mission.world is not None else 0.0
    timeout = req.telemetry_timeout or (2.0 if req.connect is None else 5.0)
    options = FlightOptions(mode=mode, rate_hz=rate, takeoff_altitude=ground_z - float(mission.start[2]),
                            ground_z=ground_z, hold_time=mission.duration_hold,
                            safety_response=SafetyResponse(req.safety_response), truth_rate_hz=rate,
                            margin_threshold=req.margin_threshold,
                            telemetry_timeout=timeout)
    meta = collect_metadata(mission, controller_mode=mode.value, controller_preset=config.preset,
                            controller_name=req.controller or f"spgc ({config.preset})",
                            lockstep=req.lockstep, connect=req.connect or "bundled simulator")
    log_dir = req.log_dir or getattr(mission.logging, "dir", None) or "logs"
    rec = Recorder.create(log_dir, mission.name, meta) if req.record else None
    sim = None
    runner: FlightRunner | None = None
    try:
        if rec is not None:
            rec.scene(0.0, mission.world, plan.reference.evaluate(np.linspace(0, plan.duration, 200))[0])
        def log_frame(direction: str, raw: bytes) -> None:
            rec.mavlink(runner.t if runner else 0.0, direction, raw)

        if req.inprocess:
            from spgc_drone.companion.inprocess import InProcessLink, inprocess_server

            link = InProcessLink(inprocess_server(mission.path), on_frame=log_frame if rec else None)
            _say(req, "simulator in-process (lockstep, no sockets)")
        else:
            url = req.connect
            if url is None:
                sim = start_sim(mission.path, lockstep=req.lockstep)
                url = sim.url
                _say(req, f"simulator started ({'lockstep' if req.lockstep else 'real time'}), companion on {url}")
            try:
                link = MavlinkLink(url, on_frame=log_frame if rec else None)
            except LinkError as exc:
                return FlyOutcome(EXIT_ABORTED, str(exc), rec.path if rec else None)
        from sim.physics.collision import without_floor  # resting on the floor is not a collision

        runner = FlightRunner(link, mission, plan, controller, rec, options, world=without_floor(mission.world),
                              progress=None if req.quiet else (lambda s: print(s, flush=True)))
        main_thread = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, lambda *_: runner.interrupt()) if main_thread else None
        try:
            wall, cpu = time.perf_counter(), time.process_time()
            result = runner.run()
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            result.stats["process_cpu_per_step_us"] = round(cpu / max(result.samples, 1) * 1e6, 1)
            result.stats["wall_s"] = round(wall, 2)
        finally:
            if main_thread:
                signal.signal(signal.SIGINT, previous)
            link.close()
        if sim is not None and not sim.alive() and result.phase.value != "done":
            result.reason = f"the simulator exited (code {sim.process.returncode}) mid-flight; {result.reason}"
        _say(req, f"flight: {result.reason}; {result.sim_time:.1f} s of sim time in {wall:.1f} s wall "
                  f"({result.sim_time / max(wall, 1e-9):.1f}x real time), companion "
                  f"{result.stats['process_cpu_per_step_us']:.0f} us CPU per control step "
                  f"(busy {cpu / max(wall, 1e-9) * 100:.0f} % of the wall time)")
    finally:
        if sim is not None:
            sim.stop()
        if rec is not None:
            rec.close()
    if rec is None:
        return FlyOutcome(EXIT_OK if result.ok else EXIT_ABORTED, result.reason if not result.ok else "", None,
                          None, result)
    report = safety_report(open_log(rec.path))
    _say(req, report.text())
    _say(req, f"log: {rec.path}")
    if not result.ok:
        return FlyOutcome(EXIT_ABORTED, result.reason, rec.path, report, result)
    return FlyOutcome(EXIT_OK if report.ok else EXIT_BROKEN, "", rec.path, report, result)


def main() -> None:  # pragma: no cover - convenience for `python -m spgc_drone.companion.run`
    sys.exit(fly_mission(FlyRequest(mission=sys.argv[1])).exit_code)
