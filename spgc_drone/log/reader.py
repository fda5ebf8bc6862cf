"""Read a run log once, for all topics: ``open_log(path) -> RunLog``.

    run = open_log("logs/20250101T120000.000000Z_forest_1.mcap")
    pos = run.series("/control/position")      # {"t": (N,), "e1": (N, 3), "violation": (N,), ...}
    run.events                                  # [Event(t, level, text, kind), ...]
    run.mavlink("in")                           # MavlinkFrames(t, seq, frames)
    run.metadata["seed"], run.world             # metadata record; world as a dict
    run.load({"/truth": ["p"], "/reference": ["p_d"]})   # one pass, only these fields kept

Opening reads the summary only (spgc_drone.log.scan); a topic is read chunk by chunk through the chunk
and message indexes (only the chunks and channels asked for, one decompressed chunk in memory at a time),
decoded on first use and cached; ``load(...)`` decodes several topics, or some fields of them, in one pass
(what the report does). Memory is what is decoded, not the file: a 2-hour log reports in a few hundred MB.
Times are sim seconds: MCAP log times are on the Unix epoch (``unix_epoch_ns`` in the metadata, 0 for
older logs) and the reader subtracts it. Truncated files (a killed writer) open too, with ``complete``
False and ``stopped`` saying where and why: every fully written chunk is there.
"""

from __future__ import annotations

import queue
import struct
import threading
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from spgc_drone.log import decode
from spgc_drone.log.events import EventKind, LogLevel, classify
from spgc_drone.log.metadata import METADATA_NAME, MISSION_ATTACHMENT, decode_metadata
from spgc_drone.log.recorder import TOPIC_EVENTS, TOPIC_MAVLINK
from spgc_drone.log.scan import PAYLOAD_OFFSET, LogFile, LogFormatError, gather, heads, open_file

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


class Series(dict):
    """A topic's columns {field: array}. After a partial load the other fields of the topic's schema still
    answer ``in`` and are read from the file on first access, so a caller never misses one silently."""

    def __init__(self, data: dict[str, np.ndarray], lazy: set[str], loader: Any) -> None:
        super().__init__(data)
        self._lazy = set(lazy) - set(data)
        self._loader = loader

    def _fetch(self, key: str) -> None:
        self._loader(sorted(self._lazy))  # every field not read yet, in one pass

    def __contains__(self, key: object) -> bool:
        return dict.__contains__(self, key) or key in self._lazy

    def __getitem__(self, key: str) -> np.ndarray:
        if not dict.__contains__(self, key) and key in self._lazy:
            self._fetch(key)
        return dict.__getitem__(self, key)

    def get(self, key: str, default: Any = None) -> Any:
        try:
            return self[key]
        except KeyError:
            return default

    def absorb(self, data: dict[str, np.ndarray]) -> None:
        self.update(data)
        self._lazy -= set(data)


def _leading_t(arr: np.ndarray, starts: np.ndarray, lens: np.ndarray, cls: Any) -> np.ndarray | None:
    """The t field of messages whose first field is a double ``t`` (field 1, as the recorder writes every
    signal): 8 bytes a message, nothing else read. None when the messages do not start with it."""
    fd = cls.DESCRIPTOR.fields_by_number.get(1)
    if fd is None or fd.name != "t" or fd.type != fd.TYPE_DOUBLE or fd.is_repeated or not lens.size:
        return None
    if int(lens.min()) < 9:
        return None
    head = gather(arr, starts, 9)
    if not np.all(head[:, 0] == 0x09):
        return None
    return np.ascontiguousarray(head[:, 1:]).view("<f8").ravel()


def _field_names(cls: Any) -> set[str] | None:
    """Top-level field names of a flat message type (None if it nests messages: always read whole)."""
    from google.protobuf.descriptor import FieldDescriptor

    fields = cls.DESCRIPTOR.fields
    if any(fd.type == FieldDescriptor.TYPE_MESSAGE for fd in fields):
        return None
    return {fd.name for fd in fields}


class RunLog:
    """A decoded view of one MCAP run log (see module docstring)."""

    def __init__(self, log: LogFile) -> None:
        self._f = log
        self.path = log.path
        self.complete = log.complete
        self._cache: dict[str, Series] = {}
        self._full: set[str] = set()  # topics whose every field is in the cache
        self._payload_cache: dict[str, list[bytes]] = {}
        self._by_topic: dict[str, int] = {}
        for cid, ch in sorted(log.channels.items()):
            if ch.topic in self._by_topic and log.counts.get(cid) and log.counts.get(self._by_topic[ch.topic]):
                raise LogFormatError(f"{self.path}: topic {ch.topic!r} is on two channels; not a spgc log")
            if ch.topic not in self._by_topic or log.counts.get(cid):
                self._by_topic[ch.topic] = cid
        self.unix_epoch_ns = int(self.metadata.get("unix_epoch_ns") or 0)
        self.stream_chunk = -1  # the last chunk of the batch stream() yielded last

    def _count(self, cid: int) -> int:
        return self._f.counts.get(cid, 0)

    def release(self) -> None:
        """Drop every decoded topic (the file stays open)."""
        self._cache.clear()
        self._full.clear()
        self._payload_cache.clear()

    # -- overview -----------------------------------------------------------------------------------------
    @cached_property
    def topics(self) -> dict[str, TopicInfo]:
        out = {}
        for topic, cid in sorted(self._by_topic.items()):
            ch = self._f.channels[cid]
            schema = self._f.schemas.get(ch.schema_id)
            out[topic] = TopicInfo(topic, schema.name if schema else "", ch.message_encoding, self._count(cid), cid)
        return out

    @property
    def message_count(self) -> int:
        return self._f.message_count

    @cached_property
    def _time_range(self) -> tuple[float, float]:
        times = [(c.start_time, c.end_time) for c in self._f.chunks if c.channels or c.walked]
        if not times or not self.message_count:
            return 0.0, 0.0
        epoch = self.unix_epoch_ns
        return (min(a for a, _ in times) - epoch) / 1e9, (max(b for _, b in times) - epoch) / 1e9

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
        return sum(1 for c in self._f.chunks if c.loose is None)

    @property
    def stopped(self) -> str:
        return self._f.stopped

    @cached_property
    def metadata(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for record in self._f.metadata:
            if record.name == METADATA_NAME:
                out.update(decode_metadata(record.metadata))
        return out

    @cached_property
    def other_metadata(self) -> dict[str, dict[str, str]]:
        return {m.name: dict(m.metadata) for m in self._f.metadata if m.name != METADATA_NAME}

    @property
    def world(self) -> dict[str, Any] | None:
        return self.metadata.get("world")

    @property
    def mission_text(self) -> str | None:
        for att in self._f.attachments:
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
        ch = self._f.channels[cid]
        schema = self._f.schemas.get(ch.schema_id)
        if ch.message_encoding != "protobuf" or schema is None or schema.encoding != "protobuf":
            raise LogFormatError(
                f"{self.path}: topic {ch.topic!r} is not protobuf-encoded ({ch.message_encoding!r}); cannot decode"
            )
        return decode.message_class(schema.name, schema.data)

    def _chunks_of(
        self, cids: set[int], batch_bytes: int = 8 << 20
    ) -> Iterator[tuple[bytearray, np.ndarray, dict[int, tuple], int]]:
        """Batches of consecutive chunks, in file order: (raw, raw as uint8, {channel: (record offsets in
        raw, heads)}, the batch's last chunk number) for the channels in ``cids`` with messages there. A
        batch is a few MB of chunks decompressed into one reused buffer (per-call numpy overhead is paid per
        batch, not per chunk; no fresh memory per chunk). The buffer is overwritten by the next batch:
        callers copy what they keep."""
        buf = bytearray(batch_bytes + (1 << 20))
        view = memoryview(buf)
        offs: dict[int, list[np.ndarray]] = {}
        base = 0
        first = -1

        def batch(last: int) -> tuple[bytearray, np.ndarray, dict[int, tuple], int]:
            arr = np.frombuffer(buf, np.uint8, count=base)
            where = f"{self.path}: chunk {first}" + (f"-{last}" if last > first else "")
            return buf, arr, self._batch_heads(arr, offs, where), last

        last = -1
        for k, ref in enumerate(self._f.chunks):
            if ref.channels is not None and not (cids & ref.channels):
                continue
            size = self._f.chunk_size(k)
            if base and base + size > len(buf):
                yield batch(last)
                offs, base, first = {}, 0, -1
            if size > len(buf):
                buf = bytearray(size)
                view = memoryview(buf)
            n, ents = self._f.read_into(k, view[base:], cids)
            mine = {cid: e for cid, e in ents.items() if cid in cids and len(e)}
            if not mine:
                continue
            if first < 0:
                first = k
            for cid, e in mine.items():
                offs.setdefault(cid, []).append(e[:, 1] + np.uint64(base))  # sorted per batch: file order
            base += n
            last = k
            if base >= batch_bytes:
                yield batch(last)
                offs, base, first = {}, 0, -1
        if base:
            yield batch(last)

    @staticmethod
    def _batch_heads(arr: np.ndarray, offs: dict[int, list[np.ndarray]], where: str) -> dict[int, tuple]:
        """{channel: (record offsets, message heads)} of a batch, checked against the batch's bytes."""
        out = {}
        for cid, pieces in offs.items():
            o = np.sort(np.concatenate(pieces) if len(pieces) > 1 else pieces[0]).astype(np.int64)
            try:
                h = heads(arr, o)
            except LogFormatError as exc:
                raise LogFormatError(f"{where}: {exc}") from None
            if not (np.all(h["op"] == 5) and np.all(h["channel"] == cid)):
                raise LogFormatError(f"{where}: its message index does not match its messages")
            if int(np.max(o + 9 + h["len"].astype(np.int64))) > arr.size:
                raise LogFormatError(f"{where}: a message overruns its chunk")
            out[cid] = (o, h)
        return out

    def _times(self, ns: np.ndarray) -> np.ndarray:
        """Sim seconds of MCAP log times (ns on the log's epoch)."""
        return (ns.astype(np.int64) - self.unix_epoch_ns) / 1e9 if ns.size else np.zeros(0)

    def _raw_topic(self, topic: str) -> tuple[np.ndarray, np.ndarray, list[bytes]]:
        """(log times in sim s, sequences, payloads) of every message of a topic, in file order."""
        cid = self._channel(topic)
        times, seqs, payloads = [], [], []
        for raw, _, per, _ in self._chunks_of({cid}):
            offs, h = per[cid]
            times.append(h["log_time"])
            seqs.append(h["sequence"])
            lens = (h["len"].astype(np.int64) - 22).tolist()
            payloads += [bytes(raw[o + _PAYLOAD : o + _PAYLOAD + n]) for o, n in zip(offs.tolist(), lens,
                                                                                       strict=True)]
        t = self._times(np.concatenate(times)) if times else np.zeros(0)
        seq = np.concatenate(seqs).astype(np.int64) if seqs else np.zeros(0, np.int64)
        return t, seq, payloads

    def log_times(self, topic: str) -> np.ndarray:
        """MCAP log_time of each message, sim seconds."""
        cid = self._channel(topic)
        parts = [per[cid][1]["log_time"] for _, _, per, _ in self._chunks_of({cid})]
        return self._times(np.concatenate(parts)) if parts else np.zeros(0)

    def sequences(self, topic: str) -> np.ndarray:
        """MCAP sequence of each message (the recorder's run-wide counter)."""
        cid = self._channel(topic)
        parts = [per[cid][1]["sequence"] for _, _, per, _ in self._chunks_of({cid})]
        return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)

    def _wanted(self, topics: Iterable[str] | Mapping[str, Iterable[str] | None],
                fields: Any) -> dict[str, set[str] | None]:
        if isinstance(topics, Mapping):
            return {t: (None if f is None else set(f)) for t, f in topics.items()}
        return dict.fromkeys(topics, None if fields is None else set(fields))

    def _decode_batch(self, raw: bytearray, arr: np.ndarray, offs: np.ndarray, h: np.ndarray, cls: Any,
                      names: set[str] | None) -> dict[str, np.ndarray]:
        """The wanted fields of one channel's messages in a batch, plus 't' (sim seconds: the message's own
        float t field, else its log time). Fixed-layout messages decode as views of the batch's buffer."""
        lens = h["len"].astype(np.int64) - 22
        if names == {"t"}:
            t = _leading_t(arr, offs + _PAYLOAD, lens, cls)
            if t is not None:
                return {"t": t}
        out = None
        if lens.size and np.all(lens == lens[0]):
            # whole rows (a memcpy each), then numpy views of the fields: faster than gathering
            # only the wanted bytes and checking the layout byte by byte (measured)
            out = decode.decode_fixed(cls.DESCRIPTOR, gather(arr, offs + _PAYLOAD, int(lens[0])))
        if out is None:
            payloads = [bytes(raw[o + _PAYLOAD : o + _PAYLOAD + n])
                        for o, n in zip(offs.tolist(), lens.tolist(), strict=True)]
            out = decode.decode_each(cls, payloads, self.unix_epoch_ns)
        keep = {k: v for k, v in out.items() if names is None or k in names}
        t = out.get("t")
        keep["t"] = t if t is not None and np.asarray(t).dtype.kind == "f" else self._times(h["log_time"])
        return keep

    def stream(self, topics: Iterable[str] | Mapping[str, Iterable[str] | None],
               fields: Any = None) -> Iterator[dict[str, dict[str, np.ndarray]]]:
        """One pass over the chunks, batch by batch (a few MB of chunks), in file order: {topic: {field:
        column}} for the wanted topics with messages in the batch (``topics`` as for load; every column
        has 't'). Nothing is cached and columns may be views of the batch's buffer, overwritten by the next
        batch: copy what you keep. With STREAM_AHEAD > 0 the batches are read and decoded ahead in a thread of
        their own. Memory is a few batches, whatever the length of the log."""
        by_cid: dict[int, tuple[str, Any, set[str] | None]] = {}
        for topic, names in self._wanted(topics, fields).items():
            if not self.has(topic):
                continue
            cid = self._channel(topic)
            cls = self._message_class(cid)
            by_cid[cid] = (topic, cls, None if _field_names(cls) is None else names)
        if not by_cid:
            return
        batches = self._decoded(by_cid)
        for out, last in (_ahead(batches, STREAM_AHEAD) if STREAM_AHEAD > 0 else batches):
            self.stream_chunk = last
            yield out

    def _decoded(self, by_cid: dict[int, tuple[str, Any, set[str] | None]]
                 ) -> Iterator[tuple[dict[str, dict[str, np.ndarray]], int]]:
        """The decoded batches of stream() with their last chunk. The columns are copies, never views of
        the batch buffer (the gathers copy rows), so a batch outlives the next one's decompression."""
        for raw, arr, per, last in self._chunks_of(set(by_cid)):
            yield ({by_cid[cid][0]: self._decode_batch(raw, arr, offs, h, by_cid[cid][1], by_cid[cid][2])
                    for cid, (offs, h) in per.items()}, last)

    def last_chunk(self, topic: str) -> int:
        """The number of the last chunk that may hold messages of ``topic`` (-1: none). While stream() runs,
        ``stream_chunk`` is the last chunk of the batch just yielded: a topic whose last chunk is at or before
        it has no messages still to come (what lets a one-pass reader judge a sample without waiting for the
        end of the log)."""
        if not self.has(topic):
            return -1
        cid = self._channel(topic)
        return max((k for k, ref in enumerate(self._f.chunks) if ref.channels is None or cid in ref.channels),
                   default=-1)

    def _todo(self, wanted: dict[str, set[str] | None]) -> dict[str, dict[str, Any]]:
        """What load() still has to decode: per topic, the fields not in the cache (None: all)."""
        todo: dict[str, dict[str, Any]] = {}
        for topic, names in wanted.items():
            if topic in self._full or not self.has(topic):
                continue
            have = self._cache.get(topic)
            if have is not None and names is not None and names <= set(have):
                continue
            cid = self._channel(topic)
            available = _field_names(self._message_class(cid))
            if available is None:
                names = None
            elif names is not None and have is not None:
                names = names - set(have)
            todo[topic] = {"names": names, "cols": {}, "all": available, "total": self._count(cid)}
        return todo

    def load(self, topics: Iterable[str] | Mapping[str, Iterable[str] | None], fields: Any = None) -> None:
        """Decode several topics in one pass over the chunks, chunk by chunk; unknown or empty topics are
        skipped. ``topics`` may map each topic to the fields wanted (None: all): only those are kept, so
        memory is what the caller needs. series() then answers from the cache. Fixed-layout messages decode
        as numpy views of each chunk. (The report does not cache: it reduces stream() batch by batch.)"""
        todo = self._todo(self._wanted(topics, fields))
        if not todo:
            return
        for batch in self.stream({topic: st["names"] for topic, st in todo.items()}):
            for topic, data in batch.items():
                st = todo[topic]
                for name, v in data.items():
                    col = st["cols"].get(name)
                    if col is None:
                        col = st["cols"][name] = _Column(st["total"])
                    col.add(_compact(v, name))
        for topic, st in todo.items():
            self._keep(topic, st)

    def _keep(self, topic: str, st: dict[str, Any]) -> None:
        """Put one loaded topic's columns in the cache (topics logged at the same steps share one time column)."""
        out = {name: col.result() for name, col in st["cols"].items()}
        out.setdefault("t", np.zeros(0))
        st["cols"].clear()
        if "t" in self._cache.get(topic, {}):
            out.pop("t", None)
        else:
            for other in self._cache.values():
                t_other = dict.get(other, "t")
                if t_other is not None and t_other is not out["t"] and np.array_equal(t_other, out["t"]):
                    out["t"] = t_other
                    break
        if topic in self._cache:
            self._cache[topic].absorb(out)
        else:
            fetch = lambda names, topic=topic: self.load({topic: names})  # noqa: E731
            self._cache[topic] = Series(out, st["all"] or set(), fetch)
        if st["names"] is None:
            self._full.add(topic)

    def payloads(self, topic: str) -> list[bytes]:
        """Raw message payloads of a topic, in file order."""
        cached = self._payload_cache.get(topic)
        if cached is not None:
            return cached
        return self._raw_topic(topic)[2]

    def series(self, topic: str, fields: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """Fields of a topic as numpy arrays (N,) or (N, k), plus 't' (sim seconds): the message's own t
        field for signal topics, else its log time. Without ``fields``: what load() cached for the topic, or
        every field. Arrays are shared with the cache: do not modify."""
        cid = self._channel(topic)
        if not self._count(cid):
            return {"t": np.zeros(0)}
        if fields is not None:
            self.load({topic: fields})
        elif topic not in self._cache:
            self.load([topic])
        return self._cache[topic]

    def messages(self, topic: str) -> list[tuple[float, Any]]:
        """(log time in sim s, decoded protobuf message) for every message of a topic. Foxglove timestamps
        inside the messages are on the log's epoch (``unix_epoch_ns``)."""
        cls = self._message_class(self._channel(topic))
        t, _, payloads = self._raw_topic(topic)
        out = []
        for tk, payload in zip(t.tolist(), payloads, strict=True):
            m = cls()
            m.ParseFromString(payload)
            out.append((tk, m))
        return out

    @cached_property
    def events(self) -> list[Event]:
        if not self.has(TOPIC_EVENTS):
            return []
        out = []
        epoch = self.unix_epoch_ns
        for t, m in self.messages(TOPIC_EVENTS):
            if m.HasField("timestamp"):
                ts = (m.timestamp.seconds * 1_000_000_000 + m.timestamp.nanos - epoch) / 1e9
            else:
                ts = t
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
        log_t, seqs, payloads = self._raw_topic(topic)
        frames: list[bytes] = []
        ts: list[float] = []
        owner: list[int] = []  # the record each frame came from (a record may hold a datagram's frames)
        unpack = struct.Struct("<d").unpack_from
        for k, p in enumerate(payloads):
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
        t[missing] = log_t[idx[missing]]
        return MavlinkFrames(t, seqs[idx] if len(idx) else np.zeros(0, np.int64), frames)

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


STREAM_AHEAD = 0
"""Decoded batches stream()'s reader thread may hold ready for the consumer (0, the default: no thread, one
batch at a time). Memory in flight is at most STREAM_AHEAD + 2 decoded batches (the queue's, the one being
decoded, the one the consumer holds) and one buffer of decompressed chunks. Measured on the 30-minute log (lz4,
2 cores): on one VM, quiet, the report took 3.7 s with 2 ahead and 4.5 s without; on another, whose cores
wake each other slowly, 7.2-8.0 s with 2 ahead (9.6-10.6 s of CPU, 1.5 s of it the kernel's) and 3.4-3.9 s
without, and beside two busy loops (both cores awake) 5.2 s with 2 ahead and 6.5-7.9 s without. Without the
thread the report is at its best on a quiet machine, and its worst case is no worse than the thread's."""

_T = TypeVar("_T")


def _ahead(items: Iterator[_T], depth: int) -> Iterator[_T]:
    """``items``, produced in a thread of their own up to ``depth`` ahead of the consumer, so reading,
    decompressing (lz4 and zstandard release the GIL) and decoding the next batches overlap the consumer's work on
    this one: two cores instead of one, memory bounded by ``depth``. Errors of the producer are raised here,
    in order; a consumer that stops early stops the producer."""
    q: queue.Queue[tuple[int, Any]] = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def produce() -> None:
        try:
            for item in items:
                q.put((0, item))
                if stop.is_set():
                    return
            q.put((1, None))
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer, raised there
            q.put((2, exc))
        finally:
            close = getattr(items, "close", None)
            if close is not None:
                close()

    worker = threading.Thread(target=produce, name="spgc-log-read", daemon=True)
    worker.start()
    try:
        while True:
            kind, item = q.get()
            if kind == 1:
                return
            if kind == 2:
                raise item
            yield item
    finally:
        stop.set()
        while worker.is_alive():  # unblock a producer waiting to put, then let it see the stop
            try:
                q.get_nowait()
            except queue.Empty:
                worker.join(0.01)


@dataclass(frozen=True)
class _Const:
    """n rows that all equal ``row`` (a bound or a flag that never changes): held once."""

    row: np.ndarray
    n: int


def _compact(v: np.ndarray, name: str) -> np.ndarray | _Const:
    v = np.asarray(v)
    if (
        name != "t"
        and v.dtype != object
        and len(v) > 1
        and np.array_equal(v[-1], v[0])  # cheap rejection of a column that changes
        and np.array_equal(v, np.broadcast_to(v[0], v.shape))
    ):
        return _Const(np.array(v[0]), len(v))
    return np.array(v)


class _Column:
    """One field of a topic, filled batch by batch into an array allocated once for the topic's message count
    (no per-batch pieces to join: the report of a long log holds its columns and little else). A field whose
    rows all equal one row stays that row; a field whose shape changes between batches falls back to pieces,
    joined at the end (object rows if ragged)."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.n = 0
        self.const: np.ndarray | None = None
        self.arr: np.ndarray | None = None
        self.pieces: list[np.ndarray] | None = None

    def add(self, v: np.ndarray | _Const) -> None:
        if self.pieces is None and self.arr is None and isinstance(v, _Const):
            if self.n == 0 or (
                self.const is not None and v.row.shape == self.const.shape and v.row.dtype == self.const.dtype
                and np.array_equal(v.row, self.const)
            ):
                self.const = v.row
                self.n += v.n
                return
        a = np.broadcast_to(v.row, (v.n, *v.row.shape)) if isinstance(v, _Const) else v
        if self.pieces is None and self.arr is None:
            if a.dtype == object or (self.const is not None and (self.const.shape != a.shape[1:]
                                                                 or self.const.dtype != a.dtype)):
                self.pieces = [np.broadcast_to(self.const, (self.n, *self.const.shape))] if self.n else []
            else:
                self.arr = np.empty((max(self.total, self.n + len(a)), *a.shape[1:]), a.dtype)
                if self.n:
                    self.arr[: self.n] = self.const
                self.const = None
        if self.arr is not None and (a.shape[1:] != self.arr.shape[1:] or a.dtype != self.arr.dtype
                                     or self.n + len(a) > len(self.arr)):
            self.pieces = [self.arr[: self.n]]
            self.arr = None
        if self.pieces is not None:
            self.pieces.append(a)
        else:
            self.arr[self.n : self.n + len(a)] = a
        self.n += len(a)

    def result(self) -> np.ndarray:
        if self.arr is not None:
            return self.arr if self.n == len(self.arr) else self.arr[: self.n]
        if self.pieces is None:
            return np.broadcast_to(self.const, (self.n, *self.const.shape))
        pieces = [p for p in self.pieces if len(p)]
        if not pieces:
            return self.pieces[0] if self.pieces else np.zeros(0)
        try:
            return np.concatenate(pieces) if len(pieces) > 1 else np.asarray(pieces[0])
        except ValueError:
            rows = [row for piece in pieces for row in piece]
            col = np.empty(len(rows), dtype=object)
            col[:] = rows
            return col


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


def open_log(path: str | Path, validate_crcs: bool = False) -> RunLog:
    """Open an MCAP run log (its summary, or a walk of a truncated file). Raises LogFormatError (naming the
    file and the reason) if it is not MCAP."""
    return RunLog(open_file(path, validate_crcs=validate_crcs))
