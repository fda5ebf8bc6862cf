"""MAVLink 2 over UDP: one socket, frame splitting, decoding, optional signing, and packing for sending.

Hot-path notes: pymavlink's generated ``MAVLink`` class is used directly (no mavutil), each datagram is split
into frames here and each frame goes through ``MAVLink.decode`` (CRC checked; with ``fastcrc`` installed
pymavlink uses it automatically). Every frame due in one step goes out in one datagram, as PX4 batches them.

Signing (MAVLink 2, optional): with a key, incoming frames must carry a valid signature whose timestamp
increases per (link, sysid, compid) stream; the signature is verified *before* a timestamp is recorded, so a
forged frame with a huge timestamp cannot lock a legitimate stream out. Outgoing frames are signed.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import select
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from sim.autopilot.fast_decoder import decode as fast_decode  # noqa: E402

Address = tuple[str, int]
SIGNING_EPOCH_S = 1420070400  # 2015-01-01, MAVLink signing timestamps count 10 us from here
_V2_HEADER = 10
_SIG_LEN = 13
_MAX_PEERS = 8
LOOPBACK_NETS = ("127.", "::1", "localhost")
_HEADER = struct.Struct("<BBBBBBBHB")
_DONTWAIT = getattr(socket, "MSG_DONTWAIT", 0)
RECEIVE_TIMEOUT = 0.1  # s, the kernel receive timeout of a Transport's socket (how often a lockstep wait looks up)
RECEIVE_BUFFER = 65536  # bytes: the largest UDP datagram; received into one buffer allocated once
_CRC = struct.Struct("<H")


def is_loopback(host: str) -> bool:
    return host.startswith(LOOPBACK_NETS)


@dataclass
class LinkStats:
    """Counters a test or the log can read: nothing bad is dropped silently."""

    datagrams: int = 0
    frames: int = 0
    bad_frames: int = 0
    bad_crc: int = 0
    unknown_ids: int = 0
    unsigned_rejected: int = 0
    bad_signature: int = 0
    replayed: int = 0
    sent_datagrams: int = 0
    send_errors: int = 0
    by_id: dict[int, int] = field(default_factory=dict)


class Received(NamedTuple):
    """One decoded frame with where it came from and whether it was signed (a tuple: one per frame received)."""

    msg: mavlink.MAVLink_message
    addr: Address
    signed: bool
    raw: bytes


class Signing:
    """MAVLink 2 message signing with a 32-byte secret key (HMAC-like SHA-256, 48-bit signature)."""

    def __init__(self, key: bytes, link_id: int = 0) -> None:
        if len(key) != 32:
            raise ValueError(f"signing key must be 32 bytes, got {len(key)}")
        self.key = key
        self.link_id = link_id
        self.stream_timestamps: dict[tuple[int, int, int], int] = {}
        self._tx_timestamp = 0

    @staticmethod
    def now_timestamp() -> int:
        return int((time.time() - SIGNING_EPOCH_S) * 1e5)

    @staticmethod
    def key_from_passphrase(passphrase: str) -> bytes:
        """The same derivation as MAVProxy's ``signing setup``: SHA-256 of the passphrase."""
        return hashlib.sha256(passphrase.encode()).digest()

    def sign(self, frame: bytes, crc_extra: int) -> bytes:
        """Turn an unsigned MAVLink 2 frame into a signed one (flag, CRC, 13-byte signature block)."""
        if frame[0] != 0xFD:
            return frame
        body = bytearray(frame[:-2])
        body[2] |= mavlink.MAVLINK_IFLAG_SIGNED
        crc = x25(bytes(body[1:]) + bytes((crc_extra,)))
        self._tx_timestamp = max(self._tx_timestamp + 1, self.now_timestamp())
        head = bytes(body) + struct.pack("<H", crc) + bytes((self.link_id,)) + self._tx_timestamp.to_bytes(6, "little")
        return head + hashlib.sha256(self.key + head).digest()[:6]

    def verify(self, frame: bytes, stats: LinkStats) -> bool:
        """True if the frame is signed with our key and its timestamp moves its stream forward."""
        if frame[0] != 0xFD or not frame[2] & mavlink.MAVLINK_IFLAG_SIGNED:
            stats.unsigned_rejected += 1
            return False
        digest = hashlib.sha256(self.key + frame[:-6]).digest()[:6]
        if digest != frame[-6:]:
            stats.bad_signature += 1
            return False
        link_id = frame[-13]
        timestamp = int.from_bytes(frame[-12:-6], "little")
        key = (link_id, frame[5], frame[6])
        last = self.stream_timestamps.get(key)
        if last is None:
            if timestamp + 6_000_000 < self.now_timestamp():  # new stream more than a minute old: a replay
                stats.replayed += 1
                return False
        elif timestamp <= last:
            stats.replayed += 1
            return False
        self.stream_timestamps[key] = timestamp
        return True


_MCRF4XX = getattr(mavlink, "mcrf4xx", None)


def x25(data: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX (fastcrc's when installed, as pymavlink picks it)."""
    if _MCRF4XX is not None:
        return _MCRF4XX(data, 0xFFFF)
    return mavlink.x25crc(data).crc


@dataclass(frozen=True)
class FastSpec:
    """A message type packed straight from field values in wire order (the per-step hot path)."""

    msgid: int
    crc_extra: int
    fmt: struct.Struct

    @classmethod
    def of(cls, msg_cls: type) -> FastSpec:
        return cls(msg_cls.id, msg_cls.crc_extra, struct.Struct(msg_cls.unpacker.format))


def _set_receive_timeout(sock: socket.socket, seconds: float) -> bool:
    """SO_RCVTIMEO on a blocking socket; False where the platform cannot (then waits go through select())."""
    if not _DONTWAIT:
        sock.setblocking(False)
        return False
    try:
        sec = int(seconds)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", sec, int((seconds - sec) * 1e6)))
    except (OSError, struct.error):
        sock.setblocking(False)
        return False
    return True


def _payload_only(mav: object, crc_extra: int, payload: bytes, force_mavlink1: bool = False) -> bytes:
    return payload


def split_frames(data: bytes, stats: LinkStats) -> list[bytes]:
    """Cut a datagram into candidate MAVLink 1/2 frames; bytes that start no frame are skipped and counted."""
    frames: list[bytes] = []
    i, n = 0, len(data)
    while i < n:
        stx = data[i]
        if stx == 0xFD and i + 3 <= n:
            size = _V2_HEADER + data[i + 1] + 2 + (_SIG_LEN if data[i + 2] & mavlink.MAVLINK_IFLAG_SIGNED else 0)
        elif stx == 0xFE and i + 2 <= n:
            size = 6 + data[i + 1] + 2
        else:
            nxt = min((j for j in (data.find(b"\xfd", i + 1), data.find(b"\xfe", i + 1)) if j >= 0), default=n)
            stats.bad_frames += 1
            i = nxt
            continue
        if i + size > n:
            stats.bad_frames += 1
            i += 1
            continue
        frames.append(bytes(data[i : i + size]))
        i += size
    return frames


class Transport:
    """A UDP socket speaking MAVLink 2 as one component (sysid, compid), with extra sender components."""

    def __init__(
        self,
        bind: Address,
        remote: Address | None,
        sysid: int,
        compid: int,
        signing: Signing | None = None,
        allow_remote_bind: bool = False,
    ) -> None:
        if not is_loopback(bind[0]) and not allow_remote_bind:
            raise ValueError(f"refusing to bind {bind[0]}: not loopback (pass --allow-remote to bind it anyway)")
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        self.sock.bind(bind)
        # Blocking, with a kernel receive timeout: a lockstep wait is one recvfrom, no select() before it. Every
        # other receive and send passes MSG_DONTWAIT, so nothing else ever blocks.
        self.sock.setblocking(True)
        self._blocking_wait = _set_receive_timeout(self.sock, RECEIVE_TIMEOUT)
        # recvfrom(65536) allocates and shrinks a 64 KiB bytes object per datagram (in a tight loop here 21 us a
        # call against 7 us for recvfrom_into); every receive goes into this buffer and copies out the datagram.
        self._rx = bytearray(RECEIVE_BUFFER)
        self._rx_view = memoryview(self._rx)
        # An empty drain asks poll(), which answers without raising, instead of a recvfrom that fails with
        # BlockingIOError.
        self._poller = select.poll() if hasattr(select, "poll") else None
        if self._poller is not None:
            self._poller.register(self.sock, select.POLLIN)
        self.local = self.sock.getsockname()
        self.remote = remote
        self.peers: list[Address] = []
        self.stats = LinkStats()
        self.sysid = sysid
        self.signing = signing
        self._decoder = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._decoder.robust_parsing = True
        self._encoders: dict[int, mavlink.MAVLink] = {}
        self.encoder(compid)
        self.compid = compid
        # The lockstep wait's shortcut for the one datagram every step brings (see receive_datagram).
        self.hot: Callable[[bytes | bytearray, int, Address], bool] | None = None

    def encoder(self, compid: int) -> mavlink.MAVLink:
        """The packer for messages sent as (sysid, compid); each keeps its own sequence number."""
        enc = self._encoders.get(compid)
        if enc is None:
            # Unsigned: signing is applied here (one timestamp counter for every stream we send).
            enc = mavlink.MAVLink(None, srcSystem=self.sysid, srcComponent=compid)
            self._encoders[compid] = enc
        return enc

    def _finish(self, enc: mavlink.MAVLink, raw: bytes, crc_extra: int) -> bytes:
        enc.seq = (enc.seq + 1) & 0xFF
        return raw if self.signing is None else self.signing.sign(raw, crc_extra)

    def pack(self, msg: mavlink.MAVLink_message, compid: int | None = None) -> bytes:
        """The frame of a message (the same bytes as ``msg.pack``): the generated ``pack`` builds the payload, and
        the framing is this module's (``_frame``), not pymavlink's slower ``_pack``."""
        comp = self.compid if compid is None else compid
        enc = self.encoder(comp)
        msg._pack = _payload_only  # an instance attribute shadows MAVLink_message._pack for this one call
        try:
            payload = msg.pack(enc)
        finally:
            del msg._pack
        cls = type(msg)  # its class's id: STATUSTEXT has a field named id
        return self._finish(enc, self._frame(enc, comp, cls.id, cls.crc_extra, payload), cls.crc_extra)

    def _frame(self, enc: mavlink.MAVLink, comp: int, msgid: int, crc_extra: int, payload: bytes) -> bytes:
        """An unsigned MAVLink 2 frame: header, payload without its trailing zeros (one byte at least), CRC."""
        payload = payload.rstrip(b"\0") or payload[:1]
        body = _HEADER.pack(0xFD, len(payload), 0, 0, enc.seq, self.sysid, comp, msgid & 0xFFFF, msgid >> 16) + payload
        return body + _CRC.pack(x25(body[1:] + bytes((crc_extra,))))

    def pack_payload(self, msg: mavlink.MAVLink_message, payload: bytes, compid: int | None = None) -> bytes:
        """Pack with a payload given as bytes (PARAM_VALUE from raw param bytes: no float round trip)."""
        enc = self.encoder(self.compid if compid is None else compid)
        return self._finish(enc, msg._pack(enc, msg.crc_extra, payload), msg.crc_extra)

    def pack_fields(self, spec: FastSpec, values: tuple, compid: int | None = None) -> bytes:
        """Pack a FastSpec message from its field values in wire order, without building a message object."""
        comp = self.compid if compid is None else compid
        enc = self.encoder(comp)
        raw = self._frame(enc, comp, spec.msgid, spec.crc_extra, spec.fmt.pack(*values))
        return self._finish(enc, raw, spec.crc_extra)

    def destinations(self) -> list[Address]:
        dests = list(self.peers)
        if self.remote is not None and self.remote not in dests:
            dests.append(self.remote)
        return dests

    def send(self, data: bytes, to: Address | None = None) -> None:
        if not data:
            return
        if to is None:
            peers, remote = self.peers, self.remote
            # Every step sends to the one peer that is also the remote: no list built for it.
            addrs = (remote,) if len(peers) == 1 and peers[0] == remote else self.destinations()
        else:
            addrs = (to,)
        sendto, stats = self.sock.sendto, self.stats
        for addr in addrs:
            try:
                sendto(data, _DONTWAIT, addr)
                stats.sent_datagrams += 1
            except OSError:
                # ICMP port-unreachable from a peer that went away, or a full buffer: not fatal for a UDP link.
                stats.send_errors += 1

    def wait(self, timeout: float) -> bool:
        try:
            readable, _, _ = select.select([self.sock], [], [], max(timeout, 0.0))
        except InterruptedError:
            return False
        return bool(readable)

    def receive_bounded(self, max_datagrams: int = 1 << 30) -> list[Received]:
        """What is waiting on the socket (up to max_datagrams), decoded; bad frames are counted, never raised."""
        out: list[Received] = []
        poller, sock, rx, view = self._poller, self.sock, self._rx, self._rx_view
        for _ in range(max_datagrams):
            if poller is not None and not poller.poll(0):
                return out
            try:
                n, addr = sock.recvfrom_into(rx, 0, _DONTWAIT)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                self.stats.send_errors += 1  # e.g. ECONNREFUSED reported for an earlier send
                continue
            self._frames_of(bytes(view[:n]), addr, out)
        return out

    def receive_datagram(self, timeout: float = 0.1) -> list[Received] | None:
        """Wait up to about ``timeout`` for one datagram and decode it; None when none came (the lockstep wait:
        one blocking recvfrom with the socket's kernel timeout, RECEIVE_TIMEOUT, where it has one)."""
        try:
            if self._blocking_wait and timeout >= RECEIVE_TIMEOUT:
                n, addr = self.sock.recvfrom_into(self._rx)
            elif self.wait(timeout):
                n, addr = self.sock.recvfrom_into(self._rx, 0, _DONTWAIT)
            else:
                return None
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:
            self.stats.send_errors += 1  # e.g. ECONNREFUSED reported for an earlier send
            return []
        out: list[Received] = []
        hot = self.hot
        if hot is not None and self.signing is None and hot(self._rx, n, addr):
            self._hot_taken(self._rx, addr)
            return out
        self._frames_of(bytes(self._rx_view[:n]), addr, out)
        return out

    def _hot_taken(self, buf: bytes | bytearray, addr: Address) -> None:
        """The datagram in ``buf`` was one valid frame, taken whole by ``hot`` (a setpoint): counted as a decoded
        one, and its sender learnt as a decoded frame's is."""
        stats = self.stats
        stats.datagrams += 1
        stats.frames += 1
        mid = buf[7] | (buf[8] << 8) | (buf[9] << 16)
        stats.by_id[mid] = stats.by_id.get(mid, 0) + 1
        if addr not in self.peers:
            self._learn(addr)

    def _frames_of(self, data: bytes, addr: Address, out: list[Received]) -> None:
        self.stats.datagrams += 1
        good = False
        for frame in split_frames(data, self.stats):
            rec = self._decode(frame, addr)
            if rec is not None:
                out.append(rec)
                good = True
        if good:
            self._learn(addr)  # only a sender of valid (and, with a key, signed) MAVLink becomes a peer

    def _learn(self, addr: Address) -> None:
        if addr in self.peers:
            return
        self.peers.append(addr)
        if len(self.peers) > _MAX_PEERS:
            self.peers.pop(0)

    def _decode(self, frame: bytes, addr: Address) -> Received | None:
        signed = frame[0] == 0xFD and bool(frame[2] & mavlink.MAVLINK_IFLAG_SIGNED)
        if self.signing is not None and not self.signing.verify(frame, self.stats):
            return None
        try:
            msg = fast_decode(frame) if not signed else None
            if msg is None:
                msg = self._decoder.decode(bytearray(frame))
        except mavlink.MAVError as exc:
            if "CRC" in str(exc):
                self.stats.bad_crc += 1
            else:
                self.stats.bad_frames += 1
            return None
        except Exception:  # noqa: BLE001 - a malformed frame must never take the autopilot down
            self.stats.bad_frames += 1
            return None
        if isinstance(msg, mavlink.MAVLink_unknown):
            self.stats.unknown_ids += 1
            return None
        self.stats.frames += 1
        mid = msg.get_msgId()
        self.stats.by_id[mid] = self.stats.by_id.get(mid, 0) + 1
        return Received(msg, addr, signed, frame)

    def close(self) -> None:
        if self._poller is not None:
            with contextlib.suppress(KeyError, ValueError):  # already closed
                self._poller.unregister(self.sock)
        self.sock.close()


def payload_of(raw: bytes, length: int) -> bytes:
    """The zero-padded payload of a raw frame (pymavlink's get_payload() is wrong for MAVLink 2)."""
    header = _V2_HEADER if raw[0] == 0xFD else 6
    mlen = raw[1]
    payload = raw[header : header + mlen]
    return payload + bytes(max(0, length - len(payload)))
