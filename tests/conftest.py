"""Shared test fixtures."""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from spgc_drone.companion.priority import raise_priority, restore_priority

# A small valid mission (ENU, one box): what the loader's and the CLI's bad-input tests break one key of.
GOOD_MISSION = """version: 1
name: good
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
"""


HOVER_MISSION = Path(__file__).resolve().parents[1] / "missions" / "hover.yaml"


def hover_flown_inprocess(log_dir: Path) -> Any:
    """The hover mission flown in-process (lockstep, no sockets), quietly: a real log and its report, what the
    report tests read and rewrite."""
    from spgc_drone.companion.run import FlyRequest, fly_mission

    out = fly_mission(FlyRequest(mission=str(HOVER_MISSION), log_dir=str(log_dir), inprocess=True, quiet=True))
    assert out.log_path is not None and out.report is not None, out.error
    return out


FLIGHT_STACK_LOCK = Path(tempfile.gettempdir()) / "spgc-drone-flight-stack.lock"
_flight_stack_depth = 0


@contextlib.contextmanager
def flight_stack_priority() -> Iterator[None]:
    """Run this process and the simulators it starts (they inherit it) above the machine's other work, as a flight
    stack is deployed on a shared computer; where the user may not raise priority, nothing changes.

    One flight stack at a time on the machine (a lock file every test process shares): a computer flies one
    vehicle, and the suite's workers (and any other checkout's suite) would otherwise run several real-time
    simulators and clients at once, each at the raised priority, starving one another of the real time each one
    is judged in, while the machine's other work goes on beside them. Re-entrant within a process."""
    global _flight_stack_depth
    if _flight_stack_depth:
        _flight_stack_depth += 1
        try:
            yield
        finally:
            _flight_stack_depth -= 1
        return
    with open(FLIGHT_STACK_LOCK, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        _flight_stack_depth = 1
        priority = raise_priority()  # the product's own raise (`spgc fly`): never raises, restored below
        try:
            yield
        finally:
            _flight_stack_depth = 0
            restore_priority(priority)
            fcntl.flock(lock, fcntl.LOCK_UN)


def mavsdk_session(make_drone: Callable[[asyncio.AbstractEventLoop, Any], Any], *sim_args: str) -> Iterator[Any]:
    """A module's simulator process (``spgc sim`` with sim_args) and MAVSDK client on their own event loop
    (``yield from`` it in a fixture); the client, the simulator and the loop are closed after."""
    from sim.autopilot.client import SimProcess

    loop = asyncio.new_event_loop()
    sim = SimProcess(*sim_args)
    sim.start()
    d = None
    try:
        d = make_drone(loop, sim)
        yield d
    finally:
        if d is not None:
            d.mavsdk.destroy()
        sim.stop()
        loop.close()


def simulator_child(pid: int) -> int | None:
    """The pid of ``pid``'s `python -m sim` child, if it has one now (read from /proc)."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid and b"\0-m\0sim\0" in cmdline:
            return int(entry.name)
    return None


def fly_and_watch(log_dir: Path, read: Callable[[int, int], Any], *flags: str) -> tuple[int, Any, Path]:
    """A real `spgc fly` of the hover mission with ``flags``: (its exit code, ``read(its pid, its simulator's
    pid)`` taken while both run, its log)."""
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen([sys.executable, "-m", "spgc_drone", "fly", str(root / "missions" / "hover.yaml"),
                             "--quiet", "--log-dir", str(log_dir), *flags], cwd=root, stdout=subprocess.PIPE,
                            text=True)
    seen = None
    try:
        deadline = time.monotonic() + 120.0
        while seen is None and proc.poll() is None and time.monotonic() < deadline:
            child = simulator_child(proc.pid)
            if child is not None:
                with contextlib.suppress(ProcessLookupError):
                    seen = read(proc.pid, child)
            time.sleep(0.01)
        out, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert seen is not None, "no simulator child seen while spgc fly ran"
    return proc.returncode, seen, Path(out.strip().splitlines()[-1].removeprefix("log: "))
