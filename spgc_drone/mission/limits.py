"""The loader's stated limits: file size and encoding, coordinates, obstacle count, grid size, sim plant, URL.

Each check raises MissionError ('file:line: key: expected ..., found ...') before anything slow or unsafe runs:
a 50 MB file or 10^8 generated obstacles would otherwise keep the loader or the planner busy for minutes, and a
zero mass would only fail inside the simulator, mid-flight.
"""

from __future__ import annotations

import codecs
import errno
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import yaml

from spgc_drone.mission.nodes import MissionError, child, fail
from spgc_drone.planning.frontend import MAX_GRID_NODES, grid_nodes

MAX_MISSION_BYTES = 2_000_000
"""A mission file is YAML for a person to read; 2 MB holds about 30,000 listed obstacles."""
MAX_OBSTACLES = 5_000
"""Listed plus generated obstacles in one world (5,000 in a 100 m world: about 1.2 s of planning CPU here)."""
MAX_COORDINATE = 1.0e6
"""Every coordinate and size of the world (m): beyond this, float arithmetic on the grid loses the centimetre."""

MAX_LIMITS = {"v_max": 50.0, "a_max": 100.0, "j_max": 1000.0}
"""Upper bounds of the reference's limits (m/s, m/s^2, m/s^3): far above any multirotor; beyond them the plan
would be a path flown in no time, which no vehicle tracks."""
MAX_HOLD_S = 3600.0
"""Longest hover at the goal (s)."""

_BOMS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"), (codecs.BOM_UTF8, "utf-8-sig"),
         (codecs.BOM_UTF16_LE, "utf-16"), (codecs.BOM_UTF16_BE, "utf-16"))
URL_FORMS = ("udpin://HOST:PORT", "udpout://HOST:PORT", "udp:HOST:PORT", "udpin:HOST:PORT", "udpout:HOST:PORT",
             "tcp:HOST:PORT", "tcpin:HOST:PORT", "a serial device (/dev/ttyUSB0 or COM3)")
_URL = re.compile(r"^(?:(?:udpin|udpout)://|(?:udp|udpin|udpout|tcp|tcpin):)(?P<host>[^:/\s]*):(?P<port>\d+)$")
_SERIAL = re.compile(r"^(?:/dev/[^:\s]+|COM\d+)$")


def decode_text(src: str, raw: bytes) -> str:
    """The mission text: UTF-8, or UTF-16/32 with a byte-order mark (as editors write them); else one error."""
    if len(raw) > MAX_MISSION_BYTES:
        raise MissionError(src, None, "", f"a mission file of at most {MAX_MISSION_BYTES / 1e6:.0f} MB (generate "
                           "large worlds with world.generator)", f"{len(raw) / 1e6:.1f} MB")
    encoding = next((enc for bom, enc in _BOMS if raw.startswith(bom)), "utf-8")
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise MissionError(src, line, "", "a YAML text file (UTF-8, or UTF-16 with a byte-order mark)",
                           f"binary data (byte 0x{raw[exc.start]:02x} at offset {exc.start})") from None
    if "\x00" in text:
        at = text.index("\x00")
        hint = " (UTF-16 without a byte-order mark?)" if raw[1::2].count(0) > len(raw) // 4 else ""
        raise MissionError(src, text[:at].count("\n") + 1, "", "a YAML text file (UTF-8, or UTF-16 with a "
                           "byte-order mark)", f"a NUL byte at offset {raw.find(0)}{hint}")
    return text


def within_coordinates(src: str, node: yaml.Node, key: str, values) -> tuple:
    """values unchanged if every |v| <= MAX_COORDINATE, else MissionError at the node."""
    v = np.asarray(values, float)
    if v.size and np.abs(v).max() > MAX_COORDINATE:
        fail(src, node, key, f"coordinates and sizes within +-{MAX_COORDINATE:.0e} m",
             f"{v.flat[int(np.abs(v).argmax())]:.4g}")
    return values


def obstacle_count(src: str, node: yaml.Node | None, key: str, n: int) -> None:
    if n > MAX_OBSTACLES:
        fail(src, node, key, f"at most {MAX_OBSTACLES} obstacles in a world (listed and generated)", f"{n}")


def check_grid(src: str, pnode: yaml.Node | None, planner, world) -> None:
    """The planner's grids must fit MAX_GRID_NODES over this world: say which grid would, instead of hanging."""
    for name in ("grid", "fine_grid"):
        h = getattr(planner, name)
        n = grid_nodes(world.bounds_lo, world.bounds_hi, h)
        if n > MAX_GRID_NODES:
            size = " x ".join(f"{e:g}" for e in world.bounds_hi - world.bounds_lo)
            h_min = float(np.prod(world.bounds_hi - world.bounds_lo) / MAX_GRID_NODES) ** (1 / 3)
            fail(src, child(pnode, name), f"planner.{name}", f"a grid of at most {MAX_GRID_NODES:,} nodes over "
                 f"this {size} m world (a spacing of {1.05 * h_min:.3g} m or more)", f"{h:g} m ({n:.3g} nodes)")


def url_ok(url: str) -> bool:
    """True for a MAVLink URL of one of URL_FORMS (port 1-65535)."""
    m = _URL.match(url)
    return bool((m and 0 < int(m["port"]) < 65536) or _SERIAL.match(url))


def check_connection(src: str, cnode: yaml.Node | None, connection, physics_rate_hz: float = 1000.0) -> None:
    if connection.url is not None and not url_ok(connection.url):
        fail(src, child(cnode, "url"), "connection.url", "a MAVLink URL: " + ", ".join(URL_FORMS),
             repr(connection.url))
    rate = connection.control_rate_hz
    problem = None if rate is None else control_rate_problem(rate, physics_rate_hz)
    if problem:
        fail(src, child(cnode, "control_rate_hz"), "connection.control_rate_hz", problem, f"{rate:g}")


MIN_CONTROL_RATE_HZ = 10.0


def control_rate_problem(rate_hz: float, physics_rate_hz: float) -> str | None:
    """What a control rate for a vehicle simulated at ``physics_rate_hz`` must be ('expected ...'), or None when
    ``rate_hz`` is one. The samples are stamped on the physics step, so a control period is a whole number of
    steps."""
    if not MIN_CONTROL_RATE_HZ <= rate_hz <= physics_rate_hz:  # NaN fails too
        return f"a rate from {MIN_CONTROL_RATE_HZ:g} Hz to sim.rate_hz = {physics_rate_hz:g} Hz"
    steps = physics_rate_hz / rate_hz
    if abs(steps - round(steps)) > 1e-9:
        return f"a rate that divides sim.rate_hz = {physics_rate_hz:g} Hz (a whole number of physics steps)"
    return None


LOG_BYTES_PER_S = 0.5e6
"""Upper estimate of a flight log's growth at 1 kHz (every topic; measured about 0.25 MB/s)."""
MIN_LOG_BYTES = 50e6


def log_dir_problem(path: str, need_bytes: float = MIN_LOG_BYTES) -> str | None:
    """Why the flight log cannot go into folder ``path`` ('expected ..., found ...'), or None.

    Checked before the simulator starts or a log file exists: a folder that is a file, cannot be created,
    is read-only (a probe file is written and removed) or has less than ``need_bytes`` free.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        return f"expected a folder for the flight log, found a file ({str(p)!r})"
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"expected a folder that can be created, found {str(p)!r} ({exc.strerror})"
    try:
        with tempfile.TemporaryFile(dir=p) as probe:  # root ignores permissions, not a read-only mount
            probe.write(b"\0" * 65536)
            probe.flush()
            os.fsync(probe.fileno())
    except OSError as exc:
        what = "full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else "not writable"
        return f"expected a writable folder, found {str(p)!r} {what} ({exc.strerror})"
    free = shutil.disk_usage(p).free
    if free < need_bytes:
        return f"expected {need_bytes / 1e6:.0f} MB free for this flight's log, found {free / 1e6:.1f} MB in {str(p)!r}"
    return None


def check_sim(src: str, node: yaml.Node, cfg) -> None:
    """What the plant divides by or takes the root of must be positive (else the simulator dies mid-flight)."""
    v, d = cfg.vehicle, cfg.disturbances
    positive = [
        ("vehicle.mass", v.mass), ("vehicle.arm_length", v.arm_length), ("vehicle.radius", v.radius),
        ("vehicle.rotor_thrust_max", v.rotor_thrust_max), ("vehicle.gravity", v.gravity),
        ("vehicle.thrust_coeff", v.thrust_coeff), ("disturbances.mass_scale", d.mass_scale),
        ("disturbances.inertia_scale", d.inertia_scale), ("disturbances.motor_efficiency", d.motor_efficiency),
    ] + [(f"vehicle.inertia[{i}]", x) for i, x in enumerate(v.inertia)]
    for key, x in positive:
        if not x > 0:
            fail(src, child(node, *key.split("[")[0].split(".")), f"sim.{key}", "a positive number", f"{x:g}")
    at_least_zero = [
        ("vehicle.motor_tau", v.motor_tau), ("vehicle.drag_coeff", v.drag_coeff),
        ("disturbances.motor_tau", d.motor_tau if d.motor_tau is not None else 0.0),
        ("disturbances.payload.mass", d.payload.mass if d.payload is not None else 0.0),
    ] + [(f"sensors.{k}", getattr(cfg.sensors, k)) for k in ("accel", "gyro", "position", "velocity",
                                                               "rotor_speed")]
    for key, x in at_least_zero:
        if x < 0:
            fail(src, child(node, *key.split(".")), f"sim.{key}", "a number >= 0", f"{x:g}")


def log_dir_error(mission, flag_dir: str | None, flight_s: float = 0.0, rate_hz: float = 1000.0) -> str | None:
    """log_dir_problem for the folder a flight will log into (``--log-dir``, else ``logging.dir``), as one line
    naming the flag or the mission key; None when the folder is fine."""
    folder = flag_dir or mission.logging.dir
    need = max(MIN_LOG_BYTES, LOG_BYTES_PER_S * rate_hz / 1000.0 * (flight_s + 60.0))
    problem = log_dir_problem(folder, need)
    if problem is None:
        return None
    if flag_dir:
        return f"--log-dir: {problem}"
    line = mission.key_line("logging.dir")
    return f"{mission.path}:{line}: logging.dir: {problem}" if line else f"{mission.path}: logging.dir: {problem}"
