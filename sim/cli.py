"""``python -m sim`` / ``spgc sim``: one simulated PX4-like vehicle per process, MAVLink 2 over UDP.

PX4 SITL's conventions by default: the simulator binds 127.0.0.1:14580 and sends to 127.0.0.1:14540 (where
MAVSDK/the companion listen with ``udpin://0.0.0.0:14540``), receiving on the same socket. Several vehicles:
start several processes with their own ``--sysid`` and ports.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys


def _address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT (e.g. 127.0.0.1:14540), got {text!r}")
    return host or "127.0.0.1", int(port)


def _vec3(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected three finite numbers N,E,D (e.g. 1.0,0,0), got {text!r}")
    return values


def _key(text: str) -> bytes:
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    from sim.autopilot.transport import Signing

    return Signing.key_from_passphrase(text)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--mission", help="mission YAML: vehicle, world, disturbances, sensors, start, seed ('-': read it from stdin)"
    )
    parser.add_argument(
        "--bind",
        type=_address,
        default=("127.0.0.1", 14580),
        help="local HOST:PORT to receive on and send from (default 127.0.0.1:14580)",
    )
    parser.add_argument(
        "--remote",
        type=_address,
        default=("127.0.0.1", 14540),
        help="HOST:PORT to send to (default PX4 SITL's onboard 127.0.0.1:14540)",
    )
    parser.add_argument("--no-remote", action="store_true", help="send only to peers that have sent to us")
    parser.add_argument(
        "--allow-remote", action="store_true", help="allow --bind on a non-loopback address (off: loopback only)"
    )
    parser.add_argument("--sysid", type=int, default=1, help="MAVLink system id (default 1)")
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="advance physics one step per received setpoint (deterministic, faster than real time)",
    )
    parser.add_argument("--rate", type=float, default=None, help="physics rate in Hz (default 1000 or mission)")
    parser.add_argument("--seed", type=int, default=None, help="noise seed (default 0 or mission)")
    parser.add_argument("--start", type=_vec3, default=None, help="start position N,E,D in m (default 0,0,0)")
    parser.add_argument("--yaw", type=float, default=0.0, help="start heading (deg)")
    parser.add_argument("--wind", type=_vec3, default=None, help="steady wind N,E,D in m/s")
    parser.add_argument("--mass-scale", type=float, default=None, help="true mass / nominal mass")
    parser.add_argument("--accel-noise", type=float, default=None, help="accelerometer noise (m/s^2, 1 sigma)")
    parser.add_argument("--gyro-noise", type=float, default=None, help="gyro noise (rad/s, 1 sigma)")
    parser.add_argument(
        "--origin",
        type=_vec3,
        default=None,
        help="geodetic origin LAT,LON,ALT_AMSL of local NED (default PX4 SITL's Zurich)",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set an autopilot parameter at start (repeatable), e.g. COM_OF_LOSS_T=0.5",
    )
    parser.add_argument(
        "--signing-key",
        type=_key,
        default=None,
        help="MAVLink 2 signing: 64 hex digits or a passphrase (SHA-256, as MAVProxy)",
    )
    parser.add_argument("--duration", type=float, default=None, help="stop after this many sim seconds")
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="real time only: sim seconds per wall second, like PX4_SIM_SPEED_FACTOR (default 1; "
        "keep 1 for MAVSDK, whose timers are wall-clock)",
    )
    parser.add_argument(
        "--unix-epoch-us",
        type=int,
        default=None,
        help="SYSTEM_TIME at sim t=0 (default: wall clock at start); fix it for bit-identical runs",
    )
    parser.add_argument(
        "--lockstep-timeout",
        type=float,
        default=None,
        help="in lockstep, exit with code 3 after this many wall seconds without a setpoint",
    )
    parser.add_argument(
        "--telemetry-rate",
        type=float,
        default=None,
        metavar="HZ",
        help="real time only: HIGHRES_IMU/ODOMETRY/ACTUATOR_OUTPUT_STATUS rate, as a PX4 streams them "
        "(default 250, the SIM_FAST_RATE_HZ parameter)",
    )
    parser.add_argument(
        "--telemetry-jitter",
        type=float,
        default=0.0,
        metavar="S",
        help="real time only: each of those samples is taken up to S seconds late (uniform), e.g. 0.002",
    )
    parser.add_argument(
        "--latency",
        type=float,
        default=0.0,
        metavar="S",
        help="real time only: one-way link latency in seconds, each way (telemetry out, commands in)",
    )
    parser.add_argument(
        "--log-dir",
        default=None,
        help="record this run as a MAVLink .tlog in DIR and serve DIR's logs over MAVLink (LOG_REQUEST_LIST)",
    )
    parser.add_argument(
        "--parent-pid",
        type=int,
        default=None,
        metavar="PID",
        help="exit when process PID (the one that started us) dies, by any signal (Linux PR_SET_PDEATHSIG, "
        "plus a poll elsewhere)",
    )
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")


def build(args: argparse.Namespace):  # noqa: ANN201 - returns sim.autopilot.server.Server
    """The Server for parsed arguments (mission first, flags override)."""
    from sim.setup import build_server, setup_from_args

    return build_server(_stdin_mission(setup_from_args(args)))


def _stdin_mission(setup):  # noqa: ANN001, ANN202 - sim.setup.SimSetup
    """``--mission -``: the mission document comes on stdin (a launcher's Mission that has no file)."""
    if setup.mission != "-":
        return setup
    from dataclasses import replace

    from spgc_drone.mission import mission_from_text

    return replace(setup, mission=mission_from_text(sys.stdin.read(), "mission on stdin"))


def timing_error(args: argparse.Namespace) -> str | None:
    """Why the real-time stream options are refused, or None (``args`` needs only those options)."""
    from sim.setup import SimSetup, timing_problem

    return timing_problem(SimSetup(lockstep=args.lockstep, telemetry_rate=getattr(args, "telemetry_rate", None),
                                   telemetry_jitter=args.telemetry_jitter, latency=args.latency))


def setup_from_argv(argv: list[str]):  # noqa: ANN201 - sim.setup.SimSetup
    """The setup of ``python -m sim ARGV`` (argparse errors exit, as the CLI's do)."""
    from sim.setup import setup_from_args

    parser = argparse.ArgumentParser(prog="python -m sim")
    add_arguments(parser)
    return setup_from_args(parser.parse_args(argv))


def die_with_parent(pid: int) -> bool:
    """Ask the kernel for SIGTERM when our parent dies (Linux); False if ``pid`` is no longer our parent."""
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    return os.getppid() == pid  # checked after prctl: a parent that died before it is caught here


def run(args: argparse.Namespace) -> int:
    """Entry point shared by ``python -m sim`` and ``spgc sim``."""
    from sim.setup import problem, setup_from_args

    why = problem(setup_from_args(args))
    if why:
        print(why, file=sys.stderr)
        return 2
    if args.parent_pid is not None and not die_with_parent(args.parent_pid):
        print(f"sim: parent process {args.parent_pid} is gone; not starting", file=sys.stderr)
        return 4
    try:
        server = build(args)
    except (OSError, ValueError) as exc:
        print(f"sim: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGINT, server.stop)
    signal.signal(signal.SIGTERM, server.stop)
    if not args.quiet:
        host, port = server.address
        mode = "lockstep" if args.lockstep else "real time"
        to = "the peers that send to it (--no-remote)" if args.no_remote else f"{args.remote[0]}:{args.remote[1]}"
        print(
            f"sim: sysid {args.sysid} on udp {host}:{port} -> {to} ({mode}, "
            f"{server.ap.sim_config.rate_hz:g} Hz physics)",
            flush=True,
        )
    try:
        code = server.run()
    finally:
        server.close()
    if not args.quiet:
        c, s = server.counters, server.transport.stats
        print(
            f"sim: stopped at t={server.ap.t:.3f} s; datagrams {s.datagrams}, frames {s.frames}, "
            f"bad {s.bad_frames + s.bad_crc}, unknown {s.unknown_ids}, not for us {c.not_for_us}, "
            f"rejected setpoints {server.ap.offboard.rejected}, unsigned/bad signature "
            f"{s.unsigned_rejected + s.bad_signature + s.replayed}, handler errors {c.handler_errors}, "
            f"overruns {c.overruns}",
            flush=True,
        )
    return code


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))
