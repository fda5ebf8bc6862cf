"""Start the bundled simulator as a child process for a mission, on free loopback ports, wait for it, stop it.

The child never outlives its parent: it asks the kernel for SIGTERM when the parent dies (``--parent-pid``,
PR_SET_PDEATHSIG), and in lockstep it also exits after ``LOCKSTEP_IDLE_TIMEOUT`` wall seconds without a
setpoint (a frozen companion leaves no frozen vehicle behind).
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

from sim.autopilot.client import free_udp_port
from sim.setup import SimSetup, spawn

if TYPE_CHECKING:
    from spgc_drone.mission.schema import Mission

LOCKSTEP_IDLE_TIMEOUT = 30.0
"""Lockstep: the child exits after this many wall seconds without a setpoint from the companion."""


@dataclass
class SimProcess:
    """A running ``python -m sim`` child; ``url`` is what the companion connects to."""

    process: subprocess.Popen
    url: str
    sim_port: int
    stderr: object = field(default=None, repr=False)  # a temporary file with the child's stderr

    def alive(self) -> bool:
        return self.process.poll() is None

    def error_tail(self, lines: int = 5) -> str:
        """The last lines the child wrote to stderr (why it exited)."""
        if self.stderr is None:
            return ""
        try:
            self.stderr.seek(0)
            text = self.stderr.read().decode("utf-8", errors="replace").strip()
        except (OSError, ValueError):
            return ""
        return " | ".join(text.splitlines()[-lines:])

    def wait_ready(self, link, timeout: float = 60.0) -> list:
        """Read ``link`` until the simulator's first HEARTBEAT; returns every message read (the flight's
        first). Raises LinkError if the child exits first, or after ``timeout`` wall seconds."""
        from spgc_drone.companion.link import AUTOPILOT_COMPID, LinkError

        t0 = time.monotonic()
        got: list = []
        while True:
            msgs = link.receive(0.1)
            got += msgs
            if any(m.get_type() == "HEARTBEAT" and m.get_srcComponent() == AUTOPILOT_COMPID for m in msgs):
                return got
            if not self.alive():
                tail = self.error_tail()
                raise LinkError(f"the simulator exited (code {self.process.returncode}) before its first "
                                f"heartbeat{': ' + tail if tail else ''}")
            if time.monotonic() - t0 > timeout:
                raise LinkError(f"the simulator sent no heartbeat in {timeout:.0f} s (start-up timeout)")

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL after ``timeout``; returns the exit code."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout)
        if self.stderr is not None:
            self.stderr.close()
            self.stderr = None
        return self.process.returncode


def start_sim(mission: Mission | str | Path, lockstep: bool = True, extra: list[str] | None = None,
              idle_timeout: float | None = LOCKSTEP_IDLE_TIMEOUT) -> SimProcess:
    """Launch the simulator for a mission (a file, or a Mission: it then reads the document on stdin): it sends
    to the companion's port and listens on its own. ``extra``: more ``python -m sim`` flags (stream timing)."""
    from sim.cli import setup_from_argv

    return launch(replace(setup_from_argv(list(extra or [])), mission=mission, lockstep=lockstep),
                  idle_timeout=idle_timeout)


def launch(setup: SimSetup, idle_timeout: float | None = LOCKSTEP_IDLE_TIMEOUT) -> SimProcess:
    """Start a simulator child for ``setup`` on free loopback ports, tied to this process (``--parent-pid``)."""
    companion_port = free_udp_port()
    sim_port = free_udp_port()
    setup = replace(setup, bind=("127.0.0.1", sim_port), remote=("127.0.0.1", companion_port), quiet=True,
                    parent_pid=os.getpid(), lockstep_timeout=idle_timeout if setup.lockstep else None)
    err = tempfile.TemporaryFile()  # noqa: SIM115 - closed by SimProcess.stop()
    proc = spawn(setup, stderr=err)
    return SimProcess(process=proc, url=f"udpin://127.0.0.1:{companion_port}", sim_port=sim_port, stderr=err)
