"""A pymavlink peer wired to a real-time ``Server`` in this process: the same protocol code, no sockets, sim time.

The server runs on in-memory queues; ``run(seconds)`` steps physics while delivering what
the peer sent and collecting what the autopilot sent, so protocol tests fly real flights in a fraction of the wall
time and never depend on wall-clock timing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from sim.autopilot.memory_transport import MemoryTransport
from sim.autopilot.transport import LinkStats, mavlink, split_frames

M = mavlink
NAN = float("nan")


def build_server(*argv: str):  # noqa: ANN201 - sim.autopilot.server.Server
    """A real-time Server set up exactly as ``python -m sim ARGV`` sets it up, on in-memory queues (no socket)."""
    from dataclasses import replace

    from sim.cli import setup_from_argv
    from sim.setup import build_server as build

    setup = replace(setup_from_argv([*argv]), quiet=True, remote=None, bind=("127.0.0.1", 0))
    return build(setup, MemoryTransport(setup.sysid, 1))


class InProcessPeer:
    """A GCS (sysid 255, compid 190 by default) talking to an in-process Server."""

    def __init__(self, *argv: str, sysid: int = 255, compid: int = 190, server=None) -> None:  # noqa: ANN001
        self.server = server if server is not None else build_server(*argv)
        tr = self.server.transport
        self.transport = tr if isinstance(tr, MemoryTransport) else MemoryTransport(self.server.sysid, 1)
        self.server.attach(self.transport)
        self.ap = self.server.ap
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._decoder = M.MAVLink(None)
        self._stats = LinkStats()
        self.received: list[mavlink.MAVLink_message] = []
        self.stream: mavlink.MAVLink_message | None = None  # resent every stream_period sim seconds
        self.stream_period = 0.05
        self._next_stream = 0.0

    def send(self, *msgs: mavlink.MAVLink_message) -> None:
        self.transport.inbox.append(b"".join(m.pack(self.mav) for m in msgs))
        self.server.poll()
        self._collect()

    def _collect(self) -> None:
        box = self.transport.outbox
        while box:
            for frame in split_frames(box.popleft(), self._stats):
                try:
                    self.received.append(self._decoder.decode(bytearray(frame)))
                except M.MAVError:
                    continue

    def run(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Step for up to ``seconds`` of sim time (streaming ``stream``); True if ``until`` became true."""
        steps = int(round(seconds / self.ap.dt))
        for _ in range(steps):
            if self.stream is not None and self.ap.t + 1e-9 >= self._next_stream:
                self._next_stream = self.ap.t + self.stream_period
                self.transport.inbox.append(self.stream.pack(self.mav))
            self.server.poll()
            self.server.step()
            self._collect()
            if until is not None and until():
                return True
        return until is None

    def take(self, name: str,
             cond: Callable[[mavlink.MAVLink_message], bool] | None = None) -> list[mavlink.MAVLink_message]:
        """Received messages of a type (and condition), removed from the buffer."""
        hit = [m for m in self.received if m.get_type() == name and (cond is None or cond(m))]
        self.received = [m for m in self.received if not (m.get_type() == name and (cond is None or cond(m)))]
        return hit

    def command(self, command: int, params: Sequence[float] = (), use_int: bool = False, frame: int = 0) -> int:
        """COMMAND_LONG (or COMMAND_INT with params 5, 6 as degrees scaled 1e7); the ACK's result."""
        p = list(params) + [NAN] * (7 - len(params))
        if use_int:
            x = int(round(p[4] * 1e7)) if p[4] == p[4] else 0
            y = int(round(p[5] * 1e7)) if p[5] == p[5] else 0
            self.send(M.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *p[:4], x, y, p[6]))
        else:
            self.send(M.MAVLink_command_long_message(1, 1, command, 0, *p))
        acks = self.take("COMMAND_ACK", lambda m: m.command == command)
        if not acks:
            raise AssertionError(f"no COMMAND_ACK for command {command}")
        return int(acks[-1].result)

    def texts(self) -> list[str]:
        """STATUSTEXTs received, chunks of one text (same id) joined."""
        out: list[str] = []
        last_id = None
        for m in self.take("STATUSTEXT"):
            if m.id and m.id == last_id:
                out[-1] += m.text
            else:
                out.append(m.text)
            last_id = m.id
        return out
