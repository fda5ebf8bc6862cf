"""Read a run log once, for all topics: ``open_log(path) -> RunLog``.

    run = open_log("logs/20250101T120000.000000Z_forest_1.mcap")
    pos = run.series("/control/position")      # {"t": (N,), "e1": (N, 3), "violation": (N,), ...}
    run.events                                  # [Event(t, level, text, kind), ...]
    run.mavlink("in")                           # MavlinkFrames(t, seq, frames)
    run.metadata["seed"], run.world             # metadata record; world as a dict

The file is mapped and scanned once (spgc_drone.log.scan: where every message is, all topics at once);
a topic is decoded on first use and cached, and ``load([...])`` decodes several topics in one pass over
the chunks (what the report does). Truncated files (a killed writer) open too, with ``complete`` False:
every fully written chunk is there.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from spgc_drone.log import decode
from spgc_drone.log.events import EventKind, LogLevel, classify
from spgc_drone.log.metadata import METADATA_NAME, MISSION_ATTACHMENT, decode_metadata
from spgc_drone.log.recorder import TOPIC_EVENTS, TOPIC_MAVLINK
from spgc_drone.log.scan import PAYLOAD_OFFSET, LogFormatError, ScanResult, scan

_PAYLOAD = PAYLOAD_OFFSET

__all__ = ["Event", "LogFormatError", "MavlinkFrames", "RunLog", "TopicInfo", "open_log"]


@dataclass(frozen=True)
class TopicInfo:
    topic: str
    schema_name: str
    message_encoding: str
    count: int
    channel_id: int


@dataclass(frozen=True)
class Event:
    t: float
    level: LogLevel
    text: str
    kind: EventKind


@dataclass(frozen=True)
class MavlinkFrames:
    """Raw MAVLink frames of one direction, in recorded order; ``seq`` is the recorder-wide counter."""

    t: np.ndarray
    seq: np.ndarray
    frames: list[bytes]

    def __len__(self) -> int:
        return len(self.frames)


class _Selection:
    """Where one channel's messages are: per chunk, the indices of its messages in the chunk's arrays."""

    def __init__(self, result: ScanResult, cid: int) -> None:
        self.parts: list[tuple[int, np.ndarray]] = []
        for k, ref in enumerate(result.chunks):
            idx = np.flatnonzero(ref.channel == cid)
            if idx.size:
                self.parts.append((k, idx))
        chunks = result.chunks

        def cat(name: str, dtype) -> np.ndarray:
            if not self.parts:
                return np.zeros(0, dtype)
            return np.concatenate([getattr(chunks[k], name)[idx] for k, idx in self.parts])

        self.log_time = cat("log_time", np.uint64)
        self.sequence = cat("sequence", np.uint32)
        self.length = cat("length", np.int64)


class RunLog:
    """A decoded view of one MCAP run log (see module docstring)."""

    def __init__(self, result: ScanResult) -> None:
        self._r = result
        self.path = result.path
        self.complete = result.complete
        self._cache: dict[str, dict[str, np.ndarray]] = {}
        self._payload_cache: dict[str, list[bytes]] = {}
        self._selections: dict[int, _Selection] = {}
        self._by_topic: dict[str, int] = {}
        for cid, ch in sorted(result.channels.items()):
            if ch.topic in self._by_topic and result.counts.get(cid):
                raise LogFormatError(f"{self.path}: topic {ch.topic!r} is on two channels; not a spgc log")
            self._by_topic.setdefault(ch.topic, cid)

    def _select(self, cid: int) -> _Selection:
        sel = self._selections.get(cid)
        if sel is None:
            sel = self._selections[cid] = _Selection(self._r, cid)
        return sel

    def _count(self, cid: int) -> int:
        return self._r.counts.get(cid, 0)

    # -- overview -----------------------------------------------------------------------------------------
    @cached_property
    def topics(self) -> dict[str, TopicInfo]:
        out = {}
        for topic, cid in sorted(self._by_topic.items()):
            ch = self._r.channels[cid]
            schema = self._r.schemas.get(ch.schema_id)
            out[topic] = TopicInfo(topic, schema.name if schema else "", ch.message_encoding, self._count(cid), cid)
        return out

    @property
    def message_count(self) -> int:
        return self._r.message_count

    @cached_property
    def _time_range(self) -> tuple[float, float]:
        times = [(int(c.log_time.min()), int(c.log_time.max())) for c in self._r.chunks if c.log_time.size]
        if not times:
            return 0.0, 0.0
        return min(a for a, _ in times) / 1e9, max(b for _, b in times) / 1e9

    @property
    def start_time(self) -> float:
        return self._time_range[0]

    @property
    def end_time(self) -> float:
        return self._time_range[1]

    @property
    def duration(self) -> float:
        return self.end_time - self.start_time

    @property
    def chunks(self) -> int:
        return sum(1 for c in self._r.chunks if c.compression or c.raw is None)

    @property
    def stopped(self) -> str:
        return self._r.stopped

    @cached_property
    def metadata(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for record in self._r.metadata:
            if record.name == METADATA_NAME:
                out.update(decode_metadata(record.metadata))
        return out

    @cached_property
    def other_metadata(self) -> dict[str, dict[str, str]]:
        return {m.name: dict(m.metadata) for m in self._r.metadata if m.name != METADATA_NAME}

    @property
    def world(self) -> dict[str, Any] | None:
        return self.metadata.get("world")

    @property
    def mission_text(self) -> str | None:
        for att in self._r.attachments:
            if att.name == MISSION_ATTACHMENT:
                return att.data.decode()
        text = self.metadata.get("mission_text")
        return text if isinstance(text, str) else None

    def has(self, topic: str) -> bool:
        return topic in self._by_topic and self._count(self._by_topic[topic]) > 0

    # -- decoding -----------------------------------------------------------------------------------------
    def _channel(self, topic: str) -> int:
        cid = self._by_topic.get(topic)
        if cid is None:
            known = ", ".join(sorted(self._by_topic)) or "none"
            raise KeyError(f"{self.path}: no topic {topic!r} (topics: {known})")
        return cid

    def _message_class(self, cid: int) -> Any:
        ch = self._r.channels[cid]
        schema = self._r.schemas.get(ch.schema_id)
        if ch.message_encoding != "protobuf" or schema is None or schema.encoding != "protobuf":
            raise LogFormatError(
                f"{self.path}: topic {ch.topic!r} is not protobuf-encoded ({ch.message_encoding!r}); cannot decode"
            )
        return decode.message_class(schema.name, schema.data)

    def log_times(self, topic: str) -> np.ndarray:
        """MCAP log_time of each message, seconds."""
        return self._select(self._channel(topic)).log_time / 1e9

    def sequences(self, topic: str) -> np.ndarray:
        """MCAP sequence of each message (the recorder's run-wide counter)."""
        return self._select(self._channel(topic)).sequence.astype(np.int64)

    def load(self, topics: list[str]) -> None:
        """Decode several topics in one pass over the chunks (what the report does); unknown or empty
        topics are skipped. series() and payloads() then answer from the cache."""
        todo: dict[str, tuple[Any, _Selection, int | None]] = {}
        for topic in topics:
            if topic in self._cache or not self.has(topic):
                continue
            cid = self._channel(topic)
            sel = self._select(cid)
            fixed = int(sel.length[0]) if np.all(sel.length == sel.length[0]) else None
            todo[topic] = (self._message_class(cid), sel, fixed)
        if not todo:
            return
        rows = {t: np.empty((s.length.size, fixed), np.uint8) for t, (_, s, fixed) in todo.items() if fixed is not None}
        varying: dict[str, list[bytes]] = {t: [] for t, (_, _, fixed) in todo.items() if fixed is None}
        cursor = dict.fromkeys(todo, 0)
        by_chunk: dict[int, list[tuple[str, np.ndarray]]] = {}
        for topic, (_, sel, _) in todo.items():
            for k, idx in sel.parts:
                by_chunk.setdefault(k, []).append((topic, idx))
        for k in sorted(by_chunk):
            ref = self._r.chunks[k]
            raw = self._r.raw(k)
            arr = np.frombuffer(raw, np.uint8)
            for topic, idx in by_chunk[k]:
                offs = ref.offset[idx]
                if topic in rows:
                    n = _copy_rows(arr, raw, offs, rows[topic], cursor[topic])
                    cursor[topic] += n
                else:
                    lens = ref.length[idx]
                    varying[topic] += [
                        raw[o + _PAYLOAD : o + _PAYLOAD + n] for o, n in zip(offs.tolist(), lens.tolist(), strict=True)
                    ]
        for topic, (cls, sel, fixed) in todo.items():
            out = decode.decode_fixed(cls.DESCRIPTOR, rows[topic]) if fixed is not None else None
            if out is None:
                payloads = varying.get(topic)
                if payloads is None:
                    payloads = [r.tobytes() for r in rows[topic]]
                self._payload_cache[topic] = payloads
                out = decode.decode_each(cls, payloads)
            if "t" not in out or np.asarray(out["t"]).dtype.kind != "f":
                out["t"] = sel.log_time / 1e9
            self._cache[topic] = out
            if topic in varying:
                self._payload_cache[topic] = varying[topic]

    def payloads(self, topic: str) -> list[bytes]:
        """Raw message payloads of a topic, in file order."""
        cached = self._payload_cache.get(topic)
        if cached is not None:
            return cached
        cid = self._channel(topic)
        sel = self._select(cid)
        out: list[bytes] = []
        for k, idx in sel.parts:
            ref = self._r.chunks[k]
            raw = self._r.raw(k)
            out += [
                raw[o + _PAYLOAD : o + _PAYLOAD + n]
                for o, n in zip(ref.offset[idx].tolist(), ref.length[idx].tolist(), strict=True)
            ]
        return out

    def series(self, topic: str) -> dict[str, np.ndarray]:
        """Every field of a topic as numpy arrays (N,) or (N, k), plus 't' (seconds): the message's own t
        field for signal topics, else its log time. Arrays are shared with the cache: do not modify."""
        cached = self._cache.get(topic)
        if cached is not None:
            return cached
        cid = self._channel(topic)
        if not self._count(cid):
            return {"t": np.zeros(0)}
        self.load([topic])
        return self._cache[topic]

    def messages(self, topic: str) -> list[tuple[float, Any]]:
        """(log time s, decoded protobuf message) for every message of a topic."""
        cls = self._message_class(self._channel(topic))
        out = []
        for t, payload in zip(self.log_times(topic).tolist(), self.payloads(topic), strict=True):
            m = cls()
            m.ParseFromString(payload)
            out.append((t, m))
        return out

    @cached_property
    def events(self) -> list[Event]:
        if not self.has(TOPIC_EVENTS):
            return []
        out = []
        for t, m in self.messages(TOPIC_EVENTS):
            ts = m.timestamp.seconds + m.timestamp.nanos * 1e-9 if m.HasField("timestamp") else t
            level = LogLevel(m.level) if m.level in LogLevel._value2member_map_ else LogLevel.UNKNOWN
            out.append(Event(ts, level, m.message, classify(m.message)))
        return out

    def mavlink(self, direction: str) -> MavlinkFrames:
        """Raw frames recorded in one direction ('in' received by the companion, 'out' sent)."""
        topic = TOPIC_MAVLINK.get(direction)
        if topic is None:
            raise ValueError(f"direction must be 'in' or 'out', got {direction!r}")
        if not self.has(topic):
            return MavlinkFrames(np.zeros(0), np.zeros(0, np.int64), [])
        frames: list[bytes] = []
        ts: list[float] = []
        owner: list[int] = []  # the record each frame came from (a record may hold a datagram's frames)
        unpack = struct.Struct("<d").unpack_from
        for k, p in enumerate(self.payloads(topic)):
            if len(p) > 11 and p[0] == 0x09 and p[9] == 0x12:  # our field order: t, then data
                data = p[11:] if p[10] < 0x80 else p[12:]
                t_k = unpack(p, 1)[0]
            else:
                fields = {num: (a, b) for num, _, a, b in (decode.wire_layout(p) or [])}
                a, b = fields.get(2, (0, 0))
                data = p[a:b]
                t_k = unpack(p, fields[1][0])[0] if 1 in fields else float("nan")
            for frame in split_mavlink(data):
                frames.append(frame)
                ts.append(t_k)
                owner.append(k)
        t = np.asarray(ts, dtype=float)
        idx = np.asarray(owner, dtype=np.int64)
        missing = np.isnan(t)
        t[missing] = self.log_times(topic)[idx[missing]]
        return MavlinkFrames(t, self.sequences(topic)[idx] if len(idx) else np.zeros(0, np.int64), frames)

    def mavlink_sequence(self) -> Iterator[tuple[float, str, bytes]]:
        """(t, 'in'|'out', raw frame) for every recorded frame, in the exact order they were recorded."""
        streams = [(d, self.mavlink(d)) for d in ("in", "out")]
        seqs = np.concatenate([s.seq for _, s in streams])
        which = np.concatenate([np.full(len(s), k) for k, (_, s) in enumerate(streams)])
        index = np.concatenate([np.arange(len(s)) for _, s in streams])
        for k in np.argsort(seqs, kind="stable").tolist():
            direction, frames = streams[which[k]]
            i = index[k]
            yield float(frames.t[i]), direction, frames.frames[i]


def split_mavlink(data: bytes) -> list[bytes]:
    """The MAVLink 1/2 frames of a record's bytes (one frame, or a datagram's worth recorded together).

    Bytes that start no frame stay one piece, so nothing recorded is ever dropped.
    """
    out: list[bytes] = []
    i, n = 0, len(data)
    while i < n:
        stx = data[i]
        if stx == 0xFD and i + 3 <= n:
            size = 12 + data[i + 1] + (13 if data[i + 2] & 0x01 else 0)
        elif stx == 0xFE and i + 2 <= n:
            size = 8 + data[i + 1]
        else:
            size = n - i
        if i + size > n:
            size = n - i
        out.append(bytes(data[i:i + size]))
        i += size
    return out


def _copy_rows(arr: np.ndarray, raw: bytes, offs: np.ndarray, out: np.ndarray, at: int) -> int:
    """Copy the payloads of equal-length records at ``offs`` into out[at:]; returns how many.

    The recorder groups a channel's records inside a chunk, so they sit at a constant stride and each
    run is one reshaped view of the chunk; anything else is copied record by record.
    """
    length = out.shape[1]
    stride = _PAYLOAD + length
    breaks = np.flatnonzero(np.diff(offs) != stride) + 1
    bounds = [0, *breaks.tolist(), offs.size]
    if len(bounds) - 1 > offs.size // 4 + 1:
        joined = b"".join([raw[o + _PAYLOAD : o + stride] for o in offs.tolist()])
        out[at : at + offs.size] = np.frombuffer(joined, np.uint8).reshape(-1, length)
        return offs.size
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        start = int(offs[a])
        out[at + a : at + b] = arr[start : start + (b - a) * stride].reshape(b - a, stride)[:, _PAYLOAD:]
    return offs.size


def open_log(path: str | Path, validate_crcs: bool = False) -> RunLog:
    """Read an MCAP run log once. Raises LogFormatError (naming the file) if it is not MCAP."""
    return RunLog(scan(path, validate_crcs=validate_crcs))
