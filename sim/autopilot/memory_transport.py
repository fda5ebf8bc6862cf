"""A Transport without a socket: datagrams pass through two in-memory queues.

The in-process harness runs the very same Server and protocol modules as ``python -m sim``, so a flight through
it sends the same bytes as one over UDP, minus the kernel; the two can be compared sample for sample.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from sim.autopilot.transport import Address, LinkStats, Received, Transport, mavlink, split_frames

PEER: Address = ("inprocess", 0)


class MemoryTransport(Transport):
    """``inbox`` holds datagrams for the autopilot; ``outbox`` what it sent, for the peer to take."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.sock = None  # type: ignore[assignment]  # no socket: the queues below carry the datagrams
        self.local: Address = ("inprocess", 1)
        self.remote = PEER
        self.peers: list[Address] = [PEER]
        self.stats = LinkStats()
        self.sysid = sysid
        self.signing = None
        self._decoder = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._decoder.robust_parsing = True
        self._encoders: dict[int, mavlink.MAVLink] = {}
        self.encoder(compid)
        self.compid = compid
        self.inbox: deque[bytes] = deque()
        self.outbox: deque[bytes] = deque()
        self.hot: Callable[[bytes | bytearray, int, Address], bool] | None = None  # as Transport.hot

    def send(self, data: bytes, to: Address | None = None) -> None:
        if data:
            self.outbox.append(bytes(data))  # the server may pass a view of a buffer it reuses
            self.stats.sent_datagrams += 1

    def wait(self, timeout: float) -> bool:
        return bool(self.inbox)

    def receive_bounded(self, max_datagrams: int = 1 << 30) -> list[Received]:
        out: list[Received] = []
        hot = self.hot
        while self.inbox and max_datagrams > 0:
            max_datagrams -= 1
            data = self.inbox.popleft()
            # The step's plain setpoint datagram goes the way a socket's lockstep wait takes it (straight from its
            # bytes), when nothing received before it still waits for dispatch: arrival order is kept.
            if hot is not None and not out and hot(data, len(data), PEER):
                self._hot_taken(data, PEER)
                continue
            self.stats.datagrams += 1
            for frame in split_frames(data, self.stats):
                rec = self._decode(frame, PEER)
                if rec is not None:
                    out.append(rec)
        return out

    def receive_datagram(self, timeout: float = 0.1) -> list[Received] | None:
        if not self.inbox:
            return None
        out: list[Received] = []
        self._frames_of(self.inbox.popleft(), PEER, out)
        return out

    def _learn(self, addr: Address) -> None:
        pass  # the one peer is known from the start

    def close(self) -> None:
        self.inbox.clear()
        self.outbox.clear()
