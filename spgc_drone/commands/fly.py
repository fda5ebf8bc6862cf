"""``spgc fly MISSION.yaml``: plan, certify, fly over MAVLink, log, and print the safety report."""

from __future__ import annotations

import math
import sys

from spgc_drone.commands.flags import controller_name, fraction, mavlink_url, preset
from spgc_drone.control.config import PRESETS, ControlMode


def register(subparsers) -> None:
    p = subparsers.add_parser("fly", help="plan, fly and prove a mission (starts the bundled simulator)")
    p.add_argument("mission", help="mission YAML file")
    p.add_argument("--connect", metavar="URL", type=mavlink_url,
                   help="fly an already running autopilot (udpin://, udpout://, tcp:, serial) instead of starting "
                        "the simulator; in real time, as a PX4 runs, unless --lockstep (or a connection block "
                        "with a url that sets lockstep)")
    p.add_argument("--realtime", action="store_true", help="pace the simulator to the wall clock "
                   "(default: the mission's connection.lockstep, true; with --connect: real time)")
    p.add_argument("--lockstep", action="store_true",
                   help="step-locked simulator even if the mission says not; with --connect: an autopilot that "
                        "steps only on the companion's setpoints (python -m sim --lockstep)")
    p.add_argument("--inprocess", action="store_true",
                   help="run the simulator's autopilot inside this process (lockstep, no sockets)")
    p.add_argument("--mode", choices=[m.value for m in ControlMode], default=None,
                   help="how to command the autopilot (default: the mission's controller.mode)")
    p.add_argument("--preset", default=None, type=preset,
                   help=f"controller preset ({', '.join(PRESETS)})")
    p.add_argument("--controller", default=None, metavar="NAME", type=controller_name,
                   help="a registry controller in torque mode instead of the mission's SP-PGC "
                        "(spgc, spgc-no-barrier, spgc-paper, px4, se3, indi, px4-tuned, se3-tuned, indi-tuned)")
    p.add_argument("--log-dir", default=None, help="where to write the MCAP log (default: the mission's)")
    p.add_argument("--safety-response", choices=["log", "hold", "land"], default="log",
                   help="what a violated or predicted violation triggers (default: log it)")
    p.add_argument("--margin-threshold", type=fraction, default=0.2, metavar="F",
                   help="predicted violation: margin under F x eps on an axis (default 0.2)")
    p.add_argument("--control-rate", type=float, default=None, metavar="HZ",
                   help="with --realtime or --connect: the rate the law is built for and asked of the autopilot "
                        "before arming (default: the mission's connection.control_rate_hz, else 250; lockstep "
                        "flights run at the physics rate)")
    p.add_argument("--telemetry-rate", type=float, default=None, metavar="HZ",
                   help="with --realtime: the simulator streams the vehicle's state at HZ until the companion "
                        "asks for its control rate, as a PX4 does (default 250)")
    p.add_argument("--telemetry-jitter", type=float, default=None, metavar="S",
                   help="with --realtime: each sample taken up to S seconds late (e.g. 0.002)")
    p.add_argument("--latency", type=float, default=None, metavar="S",
                   help="with --realtime: one-way link latency in seconds, each way")
    p.add_argument("--telemetry-timeout", type=float, default=None, metavar="S",
                   help="end the flight after S wall seconds without telemetry once it has started (default: "
                        "the mission's connection.telemetry_timeout, else 10 in lockstep, 2 in real time, 5 with "
                        "--connect); the first telemetry may take up to max(S, 60) s, the autopilot's start-up")
    p.add_argument("--measurement-timeout", type=float, default=None, metavar="S",
                   help="end the flight before arming when no complete measurement (HIGHRES_IMU, ODOMETRY and "
                        "ACTUATOR_OUTPUT_STATUS) came S wall seconds after the autopilot's first frame (default: "
                        "the mission's connection.measurement_timeout, else 10; at least the telemetry timeout), "
                        "e.g. longer for an estimator that takes a while to align")
    p.add_argument("--max-flight-time", type=float, default=None, metavar="S",
                   help="land along the certified path after S s of sim time since the offboard switch "
                        "(default: the mission's max_flight_time, else 2 x the whole flight + 30 s)")
    p.add_argument("--no-priority", action="store_true",
                   help="fly at this process's priority (default: the companion and the simulator it starts run "
                        "10 nice steps above the machine's other work, where the user may raise it, and a "
                        "real-time flight under SCHED_RR)")
    p.add_argument("--nice-only", action="store_true",
                   help="in real time, raise the nice value only (default: a real-time flight also runs under the "
                        "real-time policy SCHED_RR, as a PX4 on Linux does, where permitted)")
    p.add_argument("--separate-cores", action="store_true",
                   help="in lockstep, let the scheduler place the companion and the simulator on any CPUs "
                        "(default: both on the idlest CPU, where handing the step over is a context switch, "
                        "unless a UDP round trip across two CPUs, timed first, costs under 30 us more than on "
                        "one)")
    p.add_argument("--one-core", action="store_true",
                   help="in lockstep, the companion and the simulator on the idlest CPU without timing the "
                        "round trips first")
    p.add_argument("--inline-log", action="store_true",
                   help="record the log in the flight's process (default: a recorder in a writer process of its "
                        "own, on the CPUs a lockstep flight does not run on, takes the flight's calls)")
    p.add_argument("--quiet", action="store_true", help="no progress lines (the verdict and the log path stay)")
    p.set_defaults(func=fly)


def _sim_args(args) -> tuple[str, ...]:
    out: list[str] = []
    for flag, value in (("--telemetry-rate", args.telemetry_rate), ("--telemetry-jitter", args.telemetry_jitter),
                        ("--latency", args.latency)):
        if value is not None:
            out += [flag, repr(float(value))]
    return tuple(out)


def _exclusive(args) -> str | None:
    """Two flags that cannot go together, and why (a usage error before anything is planned)."""
    for a, b, why in (("realtime", "lockstep", ""),
                      ("inprocess", "realtime", " (the in-process simulator is step-locked)"),
                      ("inprocess", "connect", " (--inprocess runs the bundled simulator in this process)"),
                      ("separate_cores", "inprocess", " (the in-process simulator is this process)"),
                      ("separate_cores", "realtime", " (a real-time flight's processes go where the scheduler "
                                                     "puts them)"),
                      ("separate_cores", "connect", " (it places the bundled simulator)"),
                      ("one_core", "separate_cores", ""),
                      ("one_core", "inprocess", " (the in-process simulator is this process)"),
                      ("one_core", "realtime", " (a real-time flight's processes go where the scheduler puts "
                                               "them)"),
                      ("one_core", "connect", " (it places the bundled simulator)")):
        if getattr(args, a) and getattr(args, b):
            return f"--{a.replace('_', '-')} and --{b.replace('_', '-')} exclude each other{why}"
    return None


def fly(args) -> int:
    from spgc_drone.companion.run import FlyRequest, fly_mission

    for flag, value in (("--telemetry-timeout", args.telemetry_timeout), ("--max-flight-time", args.max_flight_time),
                        ("--measurement-timeout", args.measurement_timeout)):
        if value is not None and not (math.isfinite(value) and value > 0):
            print(f"spgc fly: {flag}: expected a positive number of seconds, found {value}", file=sys.stderr)
            return 2
    lockstep = False if args.realtime else (True if args.lockstep else None)
    sim_args = _sim_args(args)
    if sim_args and (not args.realtime or args.connect or args.inprocess):
        print("spgc fly: --telemetry-rate, --telemetry-jitter and --latency set the bundled simulator's "
              "real-time link: they need --realtime (and no --connect or --inprocess)", file=sys.stderr)
        return 2
    problem = _exclusive(args)  # after the stream flags: their message names what the user added
    if problem:
        print(f"spgc fly: {problem}", file=sys.stderr)
        return 2
    if sim_args:
        from argparse import Namespace

        from sim.cli import timing_error

        problem = timing_error(Namespace(lockstep=False, telemetry_rate=args.telemetry_rate,
                                          telemetry_jitter=args.telemetry_jitter or 0.0,
                                          latency=args.latency or 0.0))
        if problem:
            print(f"spgc fly: {problem}", file=sys.stderr)
            return 2
    if args.control_rate is not None and not (args.realtime or args.connect):
        print("spgc fly: --control-rate sets the real-time law's rate: it needs --realtime or --connect (a "
              "lockstep flight runs at the physics rate)", file=sys.stderr)
        return 2
    req = FlyRequest(mission=args.mission, connect=args.connect, lockstep=lockstep, mode=args.mode,
                     preset=args.preset, log_dir=args.log_dir, safety_response=args.safety_response,
                     quiet=args.quiet, inprocess=args.inprocess, margin_threshold=args.margin_threshold,
                     controller=args.controller, telemetry_timeout=args.telemetry_timeout,
                     measurement_timeout=args.measurement_timeout,
                     max_flight_time=args.max_flight_time, sim_args=sim_args, priority=not args.no_priority,
                     realtime_policy=not args.nice_only, control_rate_hz=args.control_rate,
                     share_core=not args.separate_cores, measure_placement=not args.one_core,
                     log_writer="inline" if args.inline_log else "process")
    outcome = fly_mission(req)
    if outcome.error:
        print(f"spgc fly: {outcome.error}", file=sys.stderr)
    return outcome.exit_code
