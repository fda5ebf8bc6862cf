"""Start the bundled simulator as a child process for a mission, on free loopback ports, and stop it."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass

from sim.autopilot.client import free_udp_port


@dataclass
class SimProcess:
    """A running ``python -m sim`` child; ``url`` is what the companion connects to."""

    process: subprocess.Popen
    url: str
    sim_port: int

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL after ``timeout``; returns the exit code."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout)
        return self.process.returncode


def start_sim(mission_path: str, lockstep: bool = True, extra: list[str] | None = None) -> SimProcess:
    """Launch the simulator for ``mission_path``: it sends to the companion's port and listens on its own."""
    companion_port = free_udp_port()
    sim_port = free_udp_port()
    cmd = [sys.executable, "-m", "sim", "--mission", str(mission_path), "--bind", f"127.0.0.1:{sim_port}",
           "--remote", f"127.0.0.1:{companion_port}", "--quiet"]
    if lockstep:
        cmd.append("--lockstep")
    cmd += extra or []
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
    return SimProcess(process=proc, url=f"udpin://127.0.0.1:{companion_port}", sim_port=sim_port)
