"""Read a run log once, for all topics: ``open_log(path) -> RunLog``.

    run = open_log("logs/20250101T120000.000000Z_forest_1.mcap")
    pos = run.series("/control/position")      # {"t": (N,), "e1": (N, 3), "violation": (N,), ...}
    run.events                                  # [Event(t, level, text, kind), ...]
    run.mavlink("in")                           # MavlinkFrames(t, seq, frames)
    run.metadata["seed"], run.world             # metadata record; world as a dict

The file is read and decompressed once; each topic is decoded on first use and cached. Truncated files
(a killed writer) open too, with ``complete`` False: every fully written chunk is there.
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
from spgc_drone.log.scan import LogFormatError, ScanResult, _gather_u64, message_fields, scan

_PAYLOAD = 31  # message record header bytes before the payload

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


class RunLog:
    """A decoded view of one MCAP run log (see module docstring)."""

    def __init__(self, result: ScanResult) -> None:
        self._r = result
        self.path = result.path
        self.complete = result.complete
        self._cache: dict[str, dict[str, np.ndarray]] = {}
        self._by_topic: dict[str, int] = {}
        for cid, ch in result.channels.items():
            if ch.topic in self._by_topic and result.offsets.get(cid) is not None:
                raise LogFormatError(f"{self.path}: topic {ch.topic!r} is on two channels; not a spgc log")
            self._by_topic.setdefault(ch.topic, cid)
        self._field_cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}

    def _fields(self, cid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(record offsets, log_time ns, sequence, payload length) of a channel, gathered on first use."""
        out = self._field_cache.get(cid)
        if out is None:
            out = self._field_cache[cid] = message_fields(self._r, cid)
        return out

    def _count(self, cid: int) -> int:
        offs = self._r.offsets.get(cid)
        return 0 if offs is None else int(offs.size)

    # -- overview -----------------------------------------------------------------------------------------
    @cached_property
    def topics(self) -> dict[str, TopicInfo]:
        out = {}
        for topic, cid in sorted(self._by_topic.items()):
            ch = self._r.channels[cid]
            schema = self._r.schemas.get(ch.schema_id)
            out[topic] = TopicInfo(
                topic, schema.name if schema else "", ch.message_encoding, self._count(cid), cid
            )
        return out

    @property
    def message_count(self) -> int:
        return int(sum(o.size for o in self._r.offsets.values()))

    @cached_property
    def _time_range(self) -> tuple[float, float]:
        # messages are written in time order per channel: its first and last record bound its times
        lo, hi = None, None
        buf = self._r.buffer
        for offs in self._r.offsets.values():
            if offs.size:
                ends = offs[[0, -1]]
                t = _gather_u64(buf, ends + 15)
                lo = int(t[0]) if lo is None else min(lo, int(t[0]))
                hi = int(t[1]) if hi is None else max(hi, int(t[1]))
        return (0.0, 0.0) if lo is None else (lo / 1e9, hi / 1e9)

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
        return self._r.chunks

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
                f"{self.path}: topic {ch.topic!r} is not protobuf-encoded "
                f"({ch.message_encoding!r}); cannot decode"
            )
        return decode.message_class(schema.name, schema.data)

    def payloads(self, topic: str) -> list[bytes]:
        """Raw message payloads of a topic, in file order."""
        cid = self._channel(topic)
        offs, _, _, lengths = self._fields(cid)
        blob = self._r.blob
        starts = (offs + _PAYLOAD).tolist()
        return [blob[a : a + n] for a, n in zip(starts, lengths.tolist(), strict=True)]

    def log_times(self, topic: str) -> np.ndarray:
        """MCAP log_time of each message, seconds."""
        return self._fields(self._channel(topic))[1] / 1e9

    def series(self, topic: str) -> dict[str, np.ndarray]:
        """Every field of a topic as numpy arrays (N,) or (N, k), plus 't' (seconds): the message's own t
        field for signal topics, else its log time. Arrays are shared with the cache: do not modify."""
        cached = self._cache.get(topic)
        if cached is not None:
            return cached
        cid = self._channel(topic)
        cls = self._message_class(cid)
        offs, log_time, _, lengths = self._fields(cid)
        out = None
        if offs.size and np.all(lengths == lengths[0]):
            out = self._decode_fixed(cls.DESCRIPTOR, offs, int(lengths[0]))
        if out is None:
            out = decode.decode_each(cls, self.payloads(topic)) if offs.size else {}
        if "t" not in out or np.asarray(out["t"]).dtype.kind != "f":
            out["t"] = log_time / 1e9
        self._cache[topic] = out
        return out

    def _rows(self, offs: np.ndarray, length: int) -> np.ndarray:
        """(N, length) payload bytes of equal-length messages at record offsets ``offs``.

        The recorder groups a channel's records inside each chunk, so they sit at a constant stride:
        each such run is a reshaped view of the buffer and only the concatenation copies.
        """
        buf = self._r.buffer
        stride = _PAYLOAD + length
        breaks = np.flatnonzero(np.diff(offs) != stride) + 1
        bounds = np.concatenate([[0], breaks, [offs.size]])
        if bounds.size - 1 > offs.size // 4 + 1:  # mostly scattered (a foreign file): gather by slicing
            blob = self._r.blob
            joined = b"".join([blob[s : s + length] for s in (offs + _PAYLOAD).tolist()])
            return np.frombuffer(joined, np.uint8).reshape(-1, length)
        blocks = []
        for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
            start = int(offs[a])
            blocks.append(buf[start : start + (b - a) * stride].reshape(b - a, stride)[:, _PAYLOAD:])
        return np.concatenate(blocks) if len(blocks) > 1 else blocks[0].copy()

    def _decode_fixed(self, descriptor: Any, offs: np.ndarray, length: int) -> dict[str, np.ndarray] | None:
        return decode.decode_fixed(descriptor, self._rows(offs, length))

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
            out.append(
                Event(
                    ts,
                    LogLevel(m.level) if m.level in LogLevel._value2member_map_ else LogLevel.UNKNOWN,
                    m.message,
                    classify(m.message),
                )
            )
        return out

    def mavlink(self, direction: str) -> MavlinkFrames:
        """Raw frames recorded in one direction ('in' received by the companion, 'out' sent)."""
        topic = TOPIC_MAVLINK.get(direction)
        if topic is None:
            raise ValueError(f"direction must be 'in' or 'out', got {direction!r}")
        if not self.has(topic):
            return MavlinkFrames(np.zeros(0), np.zeros(0, np.int64), [])
        offs, log_time, seq, lengths = self._fields(self._channel(topic))
        buf, blob = self._r.buffer, self._r.blob
        base = offs + _PAYLOAD
        frames: list[bytes] = []
        ts: list[float] = []
        for a, n in zip(base.tolist(), lengths.tolist(), strict=True):
            if blob[a] != 0x09 or blob[a + 9] != 0x12:  # not our fixed field order: parse properly
                layout = decode.wire_layout(blob[a : a + n]) or []
                fields = {num: (s, e) for num, _, s, e in layout}
                s, e = fields.get(2, (0, 0))
                frames.append(blob[a + s : a + e])
                t0 = fields.get(1)
                ts.append(struct.unpack_from("<d", blob, a + t0[0])[0] if t0 else float("nan"))
                continue
            start = a + 11 if buf[a + 10] < 0x80 else a + 12
            frames.append(blob[start : a + n])
            ts.append(struct.unpack_from("<d", blob, a + 1)[0])
        t = np.asarray(ts, dtype=float)
        missing = np.isnan(t)
        t[missing] = log_time[missing] / 1e9
        return MavlinkFrames(t, seq.astype(np.int64), frames)

    def mavlink_sequence(self) -> Iterator[tuple[float, str, bytes]]:
        """(t, 'in'|'out', raw frame) for every recorded frame, in the exact order they were recorded."""
        streams = [(d, self.mavlink(d)) for d in ("in", "out")]
        seqs = np.concatenate([s.seq for _, s in streams]) if streams else np.zeros(0)
        which = np.concatenate([np.full(len(s), k) for k, (_, s) in enumerate(streams)])
        index = np.concatenate([np.arange(len(s)) for _, s in streams])
        for k in np.argsort(seqs, kind="stable").tolist():
            direction, frames = streams[which[k]]
            i = index[k]
            yield float(frames.t[i]), direction, frames.frames[i]


def open_log(path: str | Path, validate_crcs: bool = False) -> RunLog:
    """Read an MCAP run log once. Raises LogFormatError (naming the file) if it is not MCAP."""
    return RunLog(scan(path, validate_crcs=validate_crcs))
