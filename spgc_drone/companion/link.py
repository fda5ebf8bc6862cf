"""The companion's MAVLink 2 endpoint: one socket, pymavlink's generated codec, every frame counted and logged.

URLs as MAVSDK and mavutil spell them: ``udpin://HOST:PORT`` (listen; reply to whoever talks to us, as PX4 SITL's
peer does on 14540), ``udpout://HOST:PORT`` (send there from an ephemeral port), and, through pymavlink's
mavutil, ``tcp:HOST:PORT`` and serial devices (``/dev/ttyUSB0:921600``). The fast path (UDP) parses with
pymavlink's MAVLink class directly: mavutil's per-message bookkeeping costs too much at 1 kHz.
"""

from __future__ import annotations

import select
import socket
import struct
from collections.abc import Callable
from dataclasses import dataclass, field

from fastcrc.crc16 import mcrf4xx

from spgc_drone.companion.codec import mavlink
from spgc_drone.companion.fastmav import FastDecoder, keep

COMPANION_COMPID = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
AUTOPILOT_COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1


class _Packer:
    """Packs one setpoint type as pymavlink does, byte for byte, without its per-call header objects."""

    _HEAD = struct.Struct("<BBBBBBBHB")
    _CRC = struct.Struct("<H")

    def __init__(self, cls: type) -> None:
        self.fields = tuple(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        self.payload = cls.unpacker
        self.crc_extra = bytes((cls.crc_extra,))
        self.msgid = cls.id
        self.cls = cls

    def pack(self, msg: mavlink.MAVLink_message, mav: mavlink.MAVLink) -> bytes:
        values: list = []
        for name, n in self.fields:
            if n:
                values.extend(getattr(msg, name)[:n])
            else:
                values.append(getattr(msg, name))
        return self.pack_values(values, mav)

    def message(self, values) -> mavlink.MAVLink_message:
        """The pymavlink message of ``values`` (the wire order, arrays flattened), for the slow paths."""
        kwargs, k = {}, 0
        for name, n in self.fields:
            kwargs[name] = list(values[k:k + n]) if n else values[k]
            k += n or 1
        return self.cls(**kwargs)

    def pack_values(self, values, mav: mavlink.MAVLink) -> bytes:
        """The frame of a message given as its payload values in wire order (no message object built)."""
        payload = self.payload.pack(*values).rstrip(b"\0") or b"\0"  # MAVLink 2 trims trailing zeros
        body = self._HEAD.pack(0xFD, len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                               self.msgid & 0xFFFF, self.msgid >> 16) + payload
        return body + self._CRC.pack(mcrf4xx(self.crc_extra, mcrf4xx(body[1:])))


_PACKERS = {cls: _Packer(cls) for cls in (mavlink.MAVLink_set_actuator_control_target_message,
                                          mavlink.MAVLink_set_attitude_target_message,
                                          mavlink.MAVLink_set_position_target_local_ned_message)}


class LinkError(RuntimeError):
    """The link could not be opened (bad URL, port in use, device missing)."""


@dataclass
class LinkStats:
    """What came in and what was dropped, so a user sees a noisy or hostile link."""

    received: int = 0
    sent: int = 0
    bad_frames: int = 0
    other_system: int = 0
    bytes_in: int = 0
    by_type: dict[str, int] = field(default_factory=dict)


def parse_url(url: str) -> tuple[str, str, int]:
    """(kind, host, port) of a udpin/udpout URL; kind 'mavutil' for anything else (host = the URL)."""
    for kind in ("udpin", "udpout"):
        prefix = f"{kind}://"
        if url.startswith(prefix):
            host, sep, port = url[len(prefix):].rpartition(":")
            if not sep or not port.isdigit():
                raise LinkError(f"bad MAVLink URL {url!r}: expected {prefix}HOST:PORT")
            return kind, host or "0.0.0.0", int(port)
    return "mavutil", url, 0


class MavlinkLink:
    """Send and receive MAVLink 2 as (source_system, source_component); keep only ``target_system``'s frames.

    ``on_frame(direction, raw)`` sees every raw frame in ('in') and out ('out'), for the log.
    """

    def __init__(
        self,
        url: str,
        source_system: int = 1,
        source_component: int = COMPANION_COMPID,
        target_system: int = 1,
        on_frame: Callable[[str, bytes], None] | None = None,
    ) -> None:
        self._init_codec(url, source_system, source_component, target_system, on_frame)
        kind, host, port = parse_url(url)
        self._mavutil = None
        self._peer: tuple[str, int] | None = None
        if kind == "mavutil":
            from pymavlink import mavutil

            try:
                self._mavutil = mavutil.mavlink_connection(url, source_system=source_system,
                                                           source_component=source_component)
            except Exception as exc:  # pymavlink raises many kinds for a bad device or address
                raise LinkError(f"cannot open MAVLink connection {url!r}: {exc}") from exc
            self._sock = None
            return
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        try:
            if kind == "udpin":
                self._sock.bind((host, port))
            else:
                self._sock.bind(("127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
                self._peer = (host, port)
        except OSError as exc:
            self._sock.close()
            raise LinkError(f"cannot open {url!r}: {exc}") from exc
        self._sock.setblocking(False)
        # recvfrom(65535) allocates and shrinks a 64 KiB bytes object per datagram: every datagram is received
        # into this one buffer instead and copied out at its own length (as the simulator's transport does).
        self._rx = bytearray(65535)
        self._rx_view = memoryview(self._rx)
        self._poll = select.poll()  # registered once: select() builds its descriptor sets on every call
        self._poll.register(self._sock, select.POLLIN)

    def _init_codec(self, url, source_system, source_component, target_system, on_frame) -> None:
        self.url = url
        self.target_system = target_system
        self.stats = LinkStats()
        self.on_frame = on_frame
        self.mav = mavlink.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True
        self._parser = mavlink.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self._parser.robust_parsing = True
        self._decoder = FastDecoder(self._parser)

    def decode_later(self, component: int) -> None:
        """Frames from ``component`` are checked on arrival and unpacked when first read (see fastmav)."""
        self._decoder.lazy_components = self._decoder.lazy_components | {component}

    @property
    def local_port(self) -> int:
        return self._sock.getsockname()[1] if self._sock else 0

    def pack(self, msg: mavlink.MAVLink_message) -> bytes:
        """One frame with this link's next sequence number (MAVLink counts every frame sent, mod 256)."""
        mav = self.mav
        packer = _PACKERS.get(type(msg))
        raw = msg.pack(mav) if packer is None or mav.signing.sign_outgoing else packer.pack(msg, mav)
        mav.seq = (mav.seq + 1) & 0xFF
        return raw

    def send(self, msg: mavlink.MAVLink_message) -> bytes:
        """Pack and send one message; returns the raw frame (also given to on_frame)."""
        if self._mavutil is None and self._peer is None:
            return msg.pack(self.mav)  # udpin with nobody heard yet: nowhere to send, no sequence number used
        return self._emit(self.pack(msg))

    def send_values(self, cls: type, values) -> bytes:
        """Send a setpoint given as its payload values in wire order (``cls.ordered_fieldnames``, arrays
        flattened): the bytes ``send(cls(...))`` sends, without building the message (the 1 kHz path)."""
        packer = _PACKERS[cls]
        mav = self.mav
        if mav.signing.sign_outgoing or (self._mavutil is None and self._peer is None):
            return self.send(packer.message(values))
        raw = packer.pack_values(values, mav)
        mav.seq = (mav.seq + 1) & 0xFF
        return self._emit(raw)

    def _emit(self, raw: bytes) -> bytes:
        """Put one packed frame on the wire, count it and log it."""
        if self._mavutil is not None:
            self._mavutil.write(raw)
        else:
            self._sock.sendto(raw, self._peer)
        self.stats.sent += 1
        if self.on_frame is not None:
            self.on_frame("out", raw)
        return raw

    @property
    def connected(self) -> bool:
        return self._mavutil is not None or self._peer is not None

    def receive(self, timeout: float) -> list[mavlink.MAVLink_message]:
        """Messages from the target system that arrived within ``timeout`` s (all that are queued)."""
        if self._mavutil is not None:
            return self._receive_mavutil(timeout)
        out: list[mavlink.MAVLink_message] = []
        # Read first, and wait (one poll with the deadline) only when nothing is queued: in lockstep the simulator
        # usually stepped while this process finished its own step (nine steps in ten of paper_world_1), so its
        # datagram is there. Waiting, the process sleeps in the kernel until the autopilot's next datagram, so a
        # waiting companion costs no CPU (in lockstep the two processes hand the CPU to each other, neither
        # spins). Each datagram read is followed by a poll(0), not by a read that fails (an exception), to learn
        # that the queue is empty.
        poll, sock, rx, view = self._poll, self._sock, self._rx, self._rx_view
        waited = False
        while True:
            try:
                n, addr = sock.recvfrom_into(rx)
            except BlockingIOError:
                if waited:
                    break
                waited = True
                try:
                    if not poll.poll(timeout * 1e3):
                        break
                except InterruptedError:
                    break
                continue
            data = bytes(view[:n])
            self.stats.bytes_in += len(data)
            before = len(out)
            self._take(data, out)
            if self._peer is None and len(out) > before:
                # Learn where to reply only from a valid frame of the target system, never from noise.
                self._peer = addr
            if not poll.poll(0):
                break
            waited = True  # draining: a read that fails now ends it
        return out

    def _take(self, data: bytes, out: list) -> None:
        """Keep the target system's frames of one datagram, counted (fastmav.keep's rule); log them as one record
        (cheaper at 1 kHz): the datagram itself when every frame was kept."""
        before = len(out)
        whole = self._decoder.take(data, out, self.target_system, self.stats)
        if self.on_frame is not None and len(out) > before:
            self.on_frame("in", data if whole else b"".join([msg.get_msgbuf() for msg in out[before:]]))

    def _accept(self, msgs: list, out: list) -> None:
        """Keep the target system's messages of ``msgs`` (pymavlink's, off mavutil), counted; log them as one
        record."""
        before = len(out)
        keep(msgs, out, self.target_system, self.stats)
        if self.on_frame is not None and len(out) > before:
            self.on_frame("in", b"".join([msg.get_msgbuf() for msg in out[before:]]))

    def _receive_mavutil(self, timeout: float) -> list:
        out: list = []
        msg = self._mavutil.recv_msg()
        if msg is None:
            self._mavutil.select(timeout)
            msg = self._mavutil.recv_msg()
        while msg is not None:
            self._accept([msg], out)
            msg = self._mavutil.recv_msg()
        return out

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
        if self._mavutil is not None:
            self._mavutil.close()
