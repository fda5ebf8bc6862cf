"""The in-process MAVLink harness: the companion and the simulator's autopilot in one process, no sockets.

``InProcessLink`` has the companion link's interface; behind it runs the same ``sim.autopilot`` Server (physics,
PX4 emulation, telemetry) as ``python -m sim --lockstep``, on an in-memory transport, stepping one physics step
per setpoint. The bytes exchanged are those of a UDP lockstep flight, so the two give the same trajectory.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from spgc_drone.companion.link import COMPANION_COMPID, MavlinkLink

if TYPE_CHECKING:
    from spgc_drone.mission.schema import Mission


class InProcessLink(MavlinkLink):
    """A MavlinkLink whose far end is a lockstep ``sim.autopilot.server.Server`` in this process."""

    def __init__(self, server, on_frame: Callable[[str, bytes], None] | None = None, source_system: int = 1,
                 source_component: int = COMPANION_COMPID, target_system: int = 1) -> None:
        from sim.autopilot.memory_transport import MemoryTransport

        self._init_codec("inprocess", source_system, source_component, target_system, on_frame)
        self._sock = None
        self._mavutil = None
        self._peer = ("inprocess", 1)
        self.server = server
        tr = server.transport
        self.transport = tr if isinstance(tr, MemoryTransport) else MemoryTransport(server.sysid, 1)
        server.attach(self.transport)

    @property
    def connected(self) -> bool:
        return True

    def _emit(self, raw: bytes) -> bytes:
        self.stats.sent += 1
        if self.on_frame is not None:
            self.on_frame("out", raw)
        self.transport.inbox.append(raw)
        self.server.poll()
        self.server.step_if_commanded()  # lockstep: one setpoint, one physics step
        return raw

    def receive(self, timeout: float) -> list:
        out: list = []
        box = self.transport.outbox
        while box:
            data = box.popleft()
            self.stats.bytes_in += len(data)
            self._take(data, out)
        return out

    def close(self) -> None:
        self.transport.close()


def inprocess_server(mission: Mission | str | Path, unix_epoch_us: int | None = None):  # noqa: ANN201 - Server
    """A lockstep simulator Server for a mission (a file or a Mission object), on in-memory queues (no socket):
    the vehicle ``python -m sim --mission FILE --lockstep`` flies, from the same ``SimSetup``."""
    from sim.autopilot.memory_transport import MemoryTransport
    from sim.setup import SimSetup, build_server

    setup = SimSetup(mission=mission, lockstep=True, remote=None, bind=("127.0.0.1", 0), quiet=True,
                     unix_epoch_us=unix_epoch_us)
    return build_server(setup, MemoryTransport(setup.sysid, 1))
