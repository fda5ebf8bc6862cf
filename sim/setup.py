"""One typed description of a simulator run, and the one place it becomes a ``Server``.

``SimSetup`` holds everything ``python -m sim`` can be told: the mission (a file or a ``Mission`` already
validated), the clock (lockstep or real time), the emulated link timing, the ports, the seed, the logs. The CLI
parses its flags into one (``setup_from_args``), the launcher turns one back into the flags of a child process
(``sim_argv``), and the in-process harness and campaigns build their ``Server`` from one (``build_server``) on
in-memory queues, so every way of running the simulator builds the same vehicle from the same values.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from sim.params import SimConfig

if TYPE_CHECKING:
    from sim.autopilot.params import ParamStore
    from sim.autopilot.server import Server
    from sim.autopilot.transport import Address, Transport
    from spgc_drone.mission.schema import Mission

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SimSetup:
    """A simulator run: the mission first, the other fields override it where they are set (not None)."""

    mission: Mission | str | Path | None = None  # a mission file, or a Mission (its world, plant, start, seed)
    lockstep: bool = False  # one physics step per received setpoint, else paced to the wall clock
    sysid: int = 1
    bind: Address = ("127.0.0.1", 14580)  # where the simulator receives and sends from
    remote: Address | None = ("127.0.0.1", 14540)  # where it sends (None: only to peers that sent to it)
    allow_remote: bool = False  # allow a non-loopback bind
    rate_hz: float | None = None  # physics rate (None: the mission's, else 1000 Hz)
    seed: int | None = None  # noise seed (None: the mission's, else 0)
    start: Vec3 | None = None  # start position NED, m (None: the mission's, else the origin)
    yaw_deg: float = 0.0  # start heading
    wind: Vec3 | None = None  # steady wind NED, m/s
    mass_scale: float | None = None  # true mass / nominal mass
    accel_noise: float | None = None  # accelerometer noise, m/s^2 (1 sigma)
    gyro_noise: float | None = None  # gyro noise, rad/s (1 sigma)
    origin: Vec3 | None = None  # geodetic LAT, LON, ALT_AMSL of local NED (None: PX4 SITL's Zurich)
    params: tuple[tuple[str, float], ...] = ()  # autopilot parameters set at start, in order
    signing_key: bytes | None = None  # MAVLink 2 signing key (32 bytes)
    duration: float | None = None  # stop after this many sim seconds
    speed: float = 1.0  # real time only: sim seconds per wall second
    unix_epoch_us: int | None = None  # SYSTEM_TIME at sim t = 0 (None: the wall clock at start)
    lockstep_timeout: float | None = None  # lockstep: give up after this many wall seconds without a setpoint
    telemetry_rate: float | None = None  # real time only: rate of the fast trio, Hz (None: SIM_FAST_RATE_HZ)
    telemetry_jitter: float = 0.0  # real time only: sampling jitter of the fast trio, s
    latency: float = 0.0  # real time only: one-way link latency each way, s
    log_dir: str | None = None  # record a .tlog there and serve the logs over MAVLink
    parent_pid: int | None = None  # stop when this process is no longer the parent
    quiet: bool = False  # the CLI prints nothing but errors


def problem(setup: SimSetup) -> str | None:
    """Why a setup is refused before anything starts (out-of-range speed, sysid, link timing), or None."""
    if not (math.isfinite(setup.speed) and 0.01 <= setup.speed <= 100):
        return f"--speed must be in [0.01, 100], got {setup.speed}"
    if not 1 <= setup.sysid <= 250:
        return f"--sysid must be in 1..250, got {setup.sysid}"
    return timing_problem(setup)


def timing_problem(setup: SimSetup) -> str | None:
    """Why the emulated real-time link (telemetry rate, jitter, latency) is refused, or None."""
    rate, jitter, latency = setup.telemetry_rate, setup.telemetry_jitter, setup.latency
    if setup.lockstep and (rate is not None or jitter or latency):
        return "--telemetry-rate, --telemetry-jitter and --latency emulate a real-time link: not with --lockstep"
    if rate is not None and not (math.isfinite(rate) and 1.0 <= rate <= 1000.0):
        return f"--telemetry-rate must be in [1, 1000] Hz, got {rate}"
    for name, value in (("--telemetry-jitter", jitter), ("--latency", latency)):
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            return f"{name} must be in [0, 1] s, got {value}"
    return None


# -- the one factory ---------------------------------------------------------------------------------------


def build_server(setup: SimSetup, transport: Transport | None = None) -> Server:
    """The Server (autopilot, physics, protocol) of a setup; on ``transport`` if given (no socket is opened),
    else on a UDP socket at ``setup.bind``. Raises SystemExit with the reason for a mission or parameter that
    cannot be flown."""
    from sim.autopilot.core import Autopilot, AutopilotConfig, GeoOrigin
    from sim.autopilot.server import Server, ServerConfig

    sim_config, world, start = _plant(setup)
    origin = GeoOrigin(*setup.origin) if setup.origin else GeoOrigin()
    ap_config = AutopilotConfig(sysid=setup.sysid, origin=origin, start=start, start_yaw=math.radians(setup.yaw_deg))
    autopilot = Autopilot(sim_config, ap_config, world=world, params=_param_store(setup, sim_config))
    server_config = ServerConfig(
        bind=setup.bind, remote=setup.remote, lockstep=setup.lockstep, signing_key=setup.signing_key,
        allow_remote=setup.allow_remote, unix_epoch_us=setup.unix_epoch_us, duration=setup.duration,
        speed=setup.speed, lockstep_timeout=setup.lockstep_timeout, telemetry_jitter=setup.telemetry_jitter,
        latency=setup.latency, log_dir=setup.log_dir, parent_pid=setup.parent_pid,
    )
    return Server(autopilot, server_config, transport)


def load(mission: Mission | str | Path) -> Mission:
    """The Mission of a setup's ``mission`` field (read and validated if it is a file)."""
    from spgc_drone.mission import load_mission
    from spgc_drone.mission.schema import Mission

    m = mission if isinstance(mission, Mission) else load_mission(mission)
    if m.kind != "quadrotor":
        raise SystemExit(f"{m.path}: the simulator flies quadrotor missions, this one is kind '{m.kind}'")
    return m


def _plant(setup: SimSetup) -> tuple[SimConfig, object | None, Vec3]:
    """(physics config, world, start) from the mission, then the setup's overrides."""
    sim_config, world, start = SimConfig(), None, (0.0, 0.0, 0.0)
    if setup.mission is not None:
        mission = load(setup.mission)
        sim_config, world = mission.sim, mission.world
        if mission.start is not None:
            start = tuple(float(c) for c in mission.start)  # type: ignore[assignment]
    dist, sens = sim_config.disturbances, sim_config.sensors
    if setup.wind is not None:
        dist = replace(dist, wind=setup.wind)
    if setup.mass_scale is not None:
        dist = replace(dist, mass_scale=setup.mass_scale)
    if setup.accel_noise is not None:
        sens = replace(sens, accel=setup.accel_noise)
    if setup.gyro_noise is not None:
        sens = replace(sens, gyro=setup.gyro_noise)
    sim_config = replace(sim_config, disturbances=dist, sensors=sens)
    if setup.rate_hz is not None:
        sim_config = replace(sim_config, rate_hz=setup.rate_hz)
    if setup.seed is not None:
        sim_config = replace(sim_config, seed=setup.seed)
    return sim_config, world, setup.start if setup.start is not None else start


def _param_store(setup: SimSetup, sim_config: SimConfig) -> ParamStore:
    """The autopilot's parameters: the setup's, then the SIM_* ones mirroring the plant (what a client reads)."""
    from sim.autopilot.params import ParamStore

    store = ParamStore()
    for name, value in setup.params:
        if name not in store:
            raise SystemExit(f"--param {name}={value:g}: unknown parameter {name!r} (e.g. MIS_TAKEOFF_ALT=5)")
        store.set(name, float(value))
    if setup.telemetry_rate is not None:
        store.set("SIM_FAST_RATE_HZ", setup.telemetry_rate)
    dist = sim_config.disturbances
    store.set("SIM_WIND_N", dist.wind[0])
    store.set("SIM_WIND_E", dist.wind[1])
    store.set("SIM_WIND_D", dist.wind[2])
    store.set("SIM_MASS_SCALE", dist.mass_scale)
    store.set("SIM_ACC_NOISE", sim_config.sensors.accel)
    store.set("SIM_GYRO_NOISE", sim_config.sensors.gyro)
    return store


# -- the CLI's flags, both ways ----------------------------------------------------------------------------


def setup_from_args(args: argparse.Namespace) -> SimSetup:
    """The setup of parsed ``python -m sim`` flags (see ``sim.cli.add_arguments``)."""
    return SimSetup(
        mission=args.mission, lockstep=args.lockstep, sysid=args.sysid, bind=args.bind,
        remote=None if args.no_remote else args.remote, allow_remote=args.allow_remote, rate_hz=args.rate,
        seed=args.seed, start=args.start, yaw_deg=args.yaw, wind=args.wind, mass_scale=args.mass_scale,
        accel_noise=args.accel_noise, gyro_noise=args.gyro_noise, origin=args.origin,
        params=tuple(_param_flag(item) for item in args.param), signing_key=args.signing_key,
        duration=args.duration, speed=args.speed, unix_epoch_us=args.unix_epoch_us,
        lockstep_timeout=args.lockstep_timeout, telemetry_rate=args.telemetry_rate,
        telemetry_jitter=args.telemetry_jitter, latency=args.latency, log_dir=args.log_dir,
        parent_pid=args.parent_pid, quiet=args.quiet,
    )


def _param_flag(item: str) -> tuple[str, float]:
    name, sep, value = item.partition("=")
    if not sep or not name:
        raise SystemExit(f"--param {item!r}: expected NAME=VALUE with a known NAME (e.g. MIS_TAKEOFF_ALT=5)")
    try:
        return name, float(value)
    except ValueError:
        raise SystemExit(f"--param {item!r}: value {value!r} is not a number") from None


def spawn(setup: SimSetup, **popen: object) -> subprocess.Popen:
    """Start ``python -m sim`` for a setup as a child process (the one place a simulator process is started);
    a Mission without a file goes to the child's stdin. ``popen``: subprocess.Popen's other arguments."""
    text = _stdin_text(setup)
    proc = subprocess.Popen(  # noqa: S603 - our own interpreter and module
        [sys.executable, "-m", "sim", *sim_argv(setup)],
        stdin=subprocess.PIPE if text is not None else subprocess.DEVNULL, **popen,  # type: ignore[call-overload]
    )
    if text is not None:
        assert proc.stdin is not None
        proc.stdin.write(text if popen.get("text") else text.encode())
        proc.stdin.close()
    return proc


def _stdin_text(setup: SimSetup) -> str | None:
    """The mission document a child reads on stdin (``--mission -``): a Mission that has no file."""
    from spgc_drone.mission.schema import Mission

    m = setup.mission
    return m.text if isinstance(m, Mission) and not Path(m.path).is_file() else None


def sim_argv(setup: SimSetup) -> list[str]:
    """The ``python -m sim`` flags of a setup (for a child process): ``sim.cli.setup_from_argv(sim_argv(s)) == s``
    for every setup whose mission is a file; a Mission without one is ``--mission -`` (read from stdin)."""
    from spgc_drone.mission.schema import Mission

    s, d = setup, SimSetup()
    mission = s.mission.path if isinstance(s.mission, Mission) else s.mission
    if _stdin_text(s) is not None:
        mission = "-"
    out: list[str] = []
    flag = out.append
    if mission is not None:
        out += ["--mission", str(mission)]
    out += ["--bind", _address(s.bind), "--sysid", str(s.sysid)]
    out += ["--no-remote"] if s.remote is None else ["--remote", _address(s.remote)]
    value: object  # the loops below pass flags of every type, with their defaults
    default: object
    for name, value, default in (("--lockstep", s.lockstep, d.lockstep), ("--allow-remote", s.allow_remote, False),
                                 ("--quiet", s.quiet, False)):
        if value != default:
            flag(name)
    for name, value in (
        ("--rate", s.rate_hz), ("--seed", s.seed), ("--mass-scale", s.mass_scale), ("--accel-noise", s.accel_noise),
        ("--gyro-noise", s.gyro_noise), ("--duration", s.duration), ("--unix-epoch-us", s.unix_epoch_us),
        ("--lockstep-timeout", s.lockstep_timeout), ("--telemetry-rate", s.telemetry_rate),
        ("--log-dir", s.log_dir), ("--parent-pid", s.parent_pid),
        ("--start", _vec(s.start)), ("--wind", _vec(s.wind)), ("--origin", _vec(s.origin)),
        ("--signing-key", s.signing_key.hex() if s.signing_key is not None else None),
    ):
        if value is not None:
            out += [name, value if isinstance(value, str) else repr(value)]
    for name, value, default in (("--yaw", s.yaw_deg, d.yaw_deg), ("--speed", s.speed, d.speed),
                                 ("--telemetry-jitter", s.telemetry_jitter, d.telemetry_jitter),
                                 ("--latency", s.latency, d.latency)):
        if value != default:
            out += [name, repr(value)]
    for name, value in s.params:
        out += ["--param", f"{name}={value!r}"]
    return out


def _address(addr: Address) -> str:
    return f"{addr[0]}:{addr[1]}"


def _vec(v: Vec3 | None) -> str | None:
    return None if v is None else ",".join(repr(float(c)) for c in v)
