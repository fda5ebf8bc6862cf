"""Small helpers to run the simulator as a process and talk to it with plain pymavlink (tests, bench, examples).

``SimProcess`` starts ``python -m sim`` on free loopback ports and always stops it; ``MavClient`` is a raw-socket
pymavlink peer (no mavutil) that listens where the simulator sends.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import time
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path

from sim.autopilot.transport import LinkStats, mavlink, split_frames

ROOT = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class SimProcess:
    """``python -m sim`` as a child process on its own ports; a context manager that always stops it."""

    def __init__(self, *args: str, sim_port: int | None = None, client_port: int | None = None,
                 root: Path | None = None) -> None:
        """``root``: the source tree to run the simulator from (default: this one; a benchmark passes another
        checkout to compare the code before a change with it in the same run)."""
        from sim.cli import setup_from_argv

        self.root = ROOT if root is None else Path(root)

        self.sim_port = sim_port or free_udp_port()
        self.client_port = client_port or free_udp_port()
        # The flags given win over the ports chosen here, as they would on the command line.
        self.setup = setup_from_argv(
            ["--bind", f"127.0.0.1:{self.sim_port}", "--remote", f"127.0.0.1:{self.client_port}", *args]
        )
        self.proc: subprocess.Popen[str] | None = None
        self.output = ""

    def start(self, timeout: float = 120.0) -> SimProcess:
        """Start it and wait for its ready line (a busy machine can take a minute to import and build it)."""
        from sim.setup import spawn

        env = dict(os.environ)
        env["PYTHONPATH"] = str(self.root) + os.pathsep + env.get("PYTHONPATH", "")
        self.proc = spawn(self.setup, cwd=self.root, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True)
        assert self.proc.stdout is not None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.2)
            if ready:
                line = self.proc.stdout.readline()
                self.output += line
                if line.startswith("sim: sysid"):
                    return self
            if self.proc.poll() is not None:
                self.output += self.proc.stdout.read()
                raise RuntimeError(f"simulator exited with {self.proc.returncode}:\n{self.output}")
        self.stop()
        raise RuntimeError(f"simulator did not start within {timeout} s:\n{self.output}")

    def stop(self, timeout: float = 5.0) -> int | None:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout is not None:
            self.output += self.proc.stdout.read()
            self.proc.stdout.close()
        return self.proc.returncode

    def __enter__(self) -> SimProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


WALL_BACKSTOP = 120.0
"""Wall s a wait on the vehicle's clock gives a simulator that sends nothing at all (stopped, or starved)."""


class MavClient:
    """A pymavlink peer on a raw UDP socket: listens on ``listen_port`` and sends to the simulator.

    ``speed`` (the simulator's --speed) judges every wait on the vehicle's clock, the time_boot_ms its telemetry
    carries: a timeout of T s is T * speed s of simulated time, what T s of wall time is while the simulator keeps
    its speed. On a busy machine real time slips (the simulator runs slower rather than skip its loop), and a
    claim about the vehicle ("an ACK within 1 s", "no ACK within 1 s") holds or fails as on a quiet one; without
    ``speed`` timeouts are wall seconds."""

    def __init__(
        self, listen_port: int, sim_port: int, sysid: int = 255, compid: int = 190, signing_key: bytes | None = None,
        speed: float | None = None,
    ) -> None:
        self.speed = speed
        self.sim_ms = -1  # the latest vehicle time seen (ms), from the autopilot's time_boot_ms
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", listen_port))
        self.sim = ("127.0.0.1", sim_port)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
        self._decoder = mavlink.MAVLink(None)
        self._stats = LinkStats()
        self.log: list[mavlink.MAVLink_message] = []
        self._pending: deque[mavlink.MAVLink_message] = deque()  # received, not yet looked at by wait_for
        self.keep_log = False

    def send(self, *msgs: mavlink.MAVLink_message) -> None:
        self.sock.sendto(b"".join(m.pack(self.mav) for m in msgs), self.sim)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.sim)

    def recv_raw(self, timeout: float) -> bytes | None:
        """One datagram as received (waiting up to timeout); None on timeout."""
        ready, _, _ = select.select([self.sock], [], [], timeout)
        return self.sock.recv(65536) if ready else None

    def recv(self, timeout: float) -> list[mavlink.MAVLink_message]:
        """Messages of one datagram (waiting up to timeout); [] on timeout."""
        ready, _, _ = select.select([self.sock], [], [], timeout)
        if not ready:
            return []
        data = self.sock.recv(65536)
        out = []
        for frame in split_frames(data, self._stats):
            try:
                msg = self._decoder.decode(bytearray(frame))
            except mavlink.MAVError:
                continue
            out.append(msg)
            t = getattr(msg, "time_boot_ms", None)
            if t is not None and t > self.sim_ms and msg.get_srcComponent() == 1:
                self.sim_ms = t
        if self.keep_log:
            self.log.extend(out)
        return out

    def wait_for(
        self, predicate: Callable[[mavlink.MAVLink_message], bool], timeout: float = 5.0, what: str = "message"
    ) -> mavlink.MAVLink_message:
        """The first message, pending or arriving, that satisfies ``predicate``; TimeoutError after ``timeout`` s
        (of the vehicle's clock with ``speed``, wall seconds without)."""
        budget = self._vehicle_budget(timeout, what) if self.speed is not None else self._wall_budget(timeout, what)
        while True:
            while self._pending:
                msg = self._pending.popleft()
                if predicate(msg):
                    return msg
            self._pending.extend(self.recv(budget()))

    @staticmethod
    def _wall_budget(timeout: float, what: str) -> Callable[[], float]:
        """Wall seconds left to wait (raises TimeoutError when none are)."""
        deadline = time.monotonic() + timeout

        def left() -> float:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"no {what} within {timeout} s")
            return remaining

        return left

    def _vehicle_budget(self, timeout: float, what: str) -> Callable[[], float]:
        """Wall seconds to wait next while ``timeout * speed`` s of vehicle time have not passed since the first
        vehicle time seen (raises TimeoutError when they have, or at the wall backstop)."""
        assert self.speed is not None
        budget_ms = timeout * self.speed * 1000.0
        start = self.sim_ms
        wall = WALL_BACKSTOP + 20.0 * timeout
        wall_deadline = time.monotonic() + wall

        def left() -> float:
            nonlocal start
            if start < 0:
                start = self.sim_ms
            if start >= 0 and self.sim_ms - start > budget_ms:
                raise TimeoutError(f"no {what} within {budget_ms / 1000:.1f} s of vehicle time")
            remaining = wall_deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"no {what}, and no vehicle time passed, in {wall:.0f} s")
            return min(remaining, 0.5)

        return left

    def wait_type(
        self, name: str, timeout: float = 5.0, cond: Callable[[mavlink.MAVLink_message], bool] | None = None
    ) -> mavlink.MAVLink_message:
        return self.wait_for(lambda m: m.get_type() == name and (cond is None or cond(m)), timeout, name)

    def command(self, command: int, params: Sequence[float] = (), timeout: float = 3.0, target: int = 1) -> int:
        """COMMAND_LONG (unset params NaN, as MAVSDK sends them); returns the ACK result."""
        p = list(params) + [float("nan")] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(target, 1, command, 0, *p))
        ack = self.wait_type("COMMAND_ACK", timeout, lambda m: m.command == command)
        return int(ack.result)

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> MavClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
