"""Where everything is in an MCAP file, without reading it all: ``open_file(path) -> LogFile``.

A complete file is opened from its summary (footer -> schemas, channels, statistics, chunk indexes, metadata
and attachment indexes): no chunk is read until a topic is asked for, so opening a 2-hour log costs a few
milliseconds and memory of the order of its chunk count. A topic is then read chunk by chunk: the chunk's
MessageIndex records (on disk, after the chunk) say where that channel's messages are; the chunk is read with
``pread`` and decompressed into a buffer that is dropped after use. Nothing is memory-mapped, so the resident
size of a reader stays bounded by what it decodes, not by the file.

A file without a usable summary (a killed writer: no summary, no footer) is walked record by record instead;
every chunk written completely is still there, and the walk stops at the first incomplete or damaged record.
``stopped`` then says where and why (byte offset, chunk number, reason).
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)

from spgc_drone.log.container import MAGIC

_REC = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression string length
PAYLOAD_OFFSET = 31  # bytes of a Message record before its payload
_FOOTER_SIZE = 9 + 20  # opcode, length, summary start, summary offset start, crc
_VALID_OPS = {int(op) for op in Opcode}


class LogFormatError(ValueError):
    """The file is not a readable MCAP log (message names the file and the reason)."""


@dataclass(slots=True)
class ChunkRef:
    """One chunk: where its record and its message indexes are; what channels it holds."""

    record: int  # file offset of the Chunk record
    length: int  # bytes of the Chunk record (opcode and length included)
    start_time: int
    end_time: int
    index_start: int = 0  # file offset of its MessageIndex records (0: none on disk)
    index_length: int = 0
    channels: frozenset[int] | None = None  # channels with messages here (None: unknown until walked)
    walked: dict[int, np.ndarray] | None = None  # per channel (log_time, offset) when found by walking
    loose: bytes | None = None  # records of unchunked messages, kept as they are
    usize: int = -1  # decompressed size (-1: not read yet)


@dataclass
class LogFile:
    path: Path
    size: int = 0
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    chunks: list[ChunkRef] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)  # messages per channel
    complete: bool = False  # footer and closing magic present
    stopped: str = ""  # why the file ends early ("" if complete)
    bytes_used: int = 0  # bytes of the file up to the last whole record read
    validate_crcs: bool = False
    _fd: int = -1

    # -- raw access ------------------------------------------------------------------------------------
    def pread(self, offset: int, n: int) -> bytes:
        return os.pread(self._fd, n, offset)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __del__(self) -> None:
        self.close()

    def raw(self, k: int) -> bytes:
        """The decompressed records of chunk k (LogFormatError naming the chunk if it is damaged)."""
        ref = self.chunks[k]
        if ref.loose is not None:
            return ref.loose
        return self._decompress_record(k, self.pread(ref.record, ref.length))

    def chunk_size(self, k: int) -> int:
        """Decompressed size of chunk k (read from its record header)."""
        ref = self.chunks[k]
        if ref.loose is not None:
            return len(ref.loose)
        if ref.usize < 0:
            head = self.pread(ref.record + 9, 24)
            ref.usize = struct.unpack_from("<Q", head, 16)[0] if len(head) == 24 else 0
        return ref.usize

    def read_into(self, k: int, out: memoryview,
                  cids: set[int] | None = None) -> tuple[int, dict[int, np.ndarray]]:
        """Decompress chunk k into ``out`` (a reused buffer: no fresh memory per chunk) and return its size
        and its message index entries (of the channels ``cids`` only, if given), with one read of the chunk
        and its indexes when they are adjacent."""
        ref = self.chunks[k]
        if ref.loose is not None or ref.walked is not None or not ref.index_length:
            raw = self.raw(k)
            out[: len(raw)] = raw
            return len(raw), self.entries(k, raw)
        adjacent = ref.index_start == ref.record + ref.length
        block = self.pread(ref.record, (ref.index_start + ref.index_length - ref.record) if adjacent else ref.length)
        rec = memoryview(block)[: ref.length]
        usize = self._decompress_record(k, rec, out)
        index = block[ref.length :] if adjacent else self.pread(ref.index_start, ref.index_length)
        return usize, _parse_index(index, cids)

    def _decompress_record(self, k: int, rec, out: memoryview | None = None):
        ref = self.chunks[k]
        where = f"{self.path}: chunk {k} at byte {ref.record}"
        if len(rec) != ref.length or rec[0] != Opcode.CHUNK:
            raise LogFormatError(f"{where}: no chunk record there (the file changed or its index is wrong)")
        _, _, usize, crc, clen = _CHUNK_HEAD.unpack_from(rec, 9)
        compression = bytes(rec[9 + 32 : 9 + 32 + clen]).decode(errors="replace")
        (dlen,) = struct.unpack_from("<Q", rec, 9 + 32 + clen)
        start = 9 + 40 + clen
        data = memoryview(rec)[start : start + dlen]
        try:
            if out is not None and compression == "zstd" and len(out) >= usize:
                got = _zstd_into(data, out[:usize])
                if got != usize or (self.validate_crcs and crc and zlib.crc32(out[:usize]) != crc):
                    raise LogFormatError(f"{where} fails its size/CRC check: the file is damaged there")
                return usize
            raw = _decompress(compression, data, usize)
        except (zstandard.ZstdError, RuntimeError, ValueError) as exc:
            if isinstance(exc, LogFormatError):
                raise
            raise LogFormatError(f"{where} does not decompress ({exc}): the file is damaged there") from None
        if len(raw) != usize or (self.validate_crcs and crc and zlib.crc32(raw) != crc):
            raise LogFormatError(f"{where} fails its size/CRC check: the file is damaged there")
        if out is not None:
            out[:usize] = raw
            return usize
        return raw

    def entries(self, k: int, raw: bytes | None = None) -> dict[int, np.ndarray]:
        """Per channel, the (log_time, offset in the decompressed chunk) of chunk k's messages, uint64 (n, 2)."""
        ref = self.chunks[k]
        if ref.walked is not None:
            return ref.walked
        if ref.index_length:
            return _parse_index(self.pread(ref.index_start, ref.index_length))
        # no index on disk (a foreign writer, or killed right after the chunk): walk the chunk
        raw = self.raw(k) if raw is None else raw
        ref.walked = _walk_messages(raw, self, k)
        ref.channels = frozenset(ref.walked)
        return ref.walked

    @property
    def message_count(self) -> int:
        return int(sum(self.counts.values()))


_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel, bytes of entries


def _parse_index(block: bytes, cids: set[int] | None = None) -> dict[int, np.ndarray]:
    """The MessageIndex records of one chunk: per channel (of ``cids`` if given), (log_time, offset) uint64
    (n, 2)."""
    out: dict[int, np.ndarray] = {}
    pos = 0
    size = len(block)
    unpack = _INDEX_HEAD.unpack_from
    while pos + 15 <= size:
        op, ln, cid, n = unpack(block, pos)
        if op != Opcode.MESSAGE_INDEX or pos + 9 + ln > size:
            break
        if n and (cids is None or cid in cids):
            out[cid] = np.frombuffer(block, "<u8", count=n // 8, offset=pos + 15).reshape(-1, 2)
        elif cids is None:
            out[cid] = np.zeros((0, 2), np.uint64)
        pos += 9 + ln
    return out


def _zstd_into(data, out: memoryview) -> int:
    reader = zstandard.ZstdDecompressor().stream_reader(data)
    got = 0
    while got < len(out):
        n = reader.readinto(out[got:])
        if not n:
            break
        got += n
    return got


_CHANNEL_SETS: dict[frozenset[int], frozenset[int]] = {}
_CI_HEAD = struct.Struct("<QQQQI")  # start time, end time, chunk offset, chunk length, map byte length


def _chunk_index(content: bytes) -> ChunkRef:
    """A ChunkIndex record as a ChunkRef (struct and numpy: mcap's record classes take ~0.7 ms each)."""
    start_time, end_time, offset, length, map_len = _CI_HEAD.unpack_from(content, 0)
    pairs = np.frombuffer(content, np.dtype([("cid", "<u2"), ("off", "<u8")]), count=map_len // 10, offset=36)
    (index_length, clen) = struct.unpack_from("<QI", content, 36 + map_len)
    (usize,) = struct.unpack_from("<Q", content, 36 + map_len + 12 + clen + 8)
    cids = frozenset(pairs["cid"].tolist())
    cids = _CHANNEL_SETS.setdefault(cids, cids)  # one object per distinct set: a long log's index stays small
    return ChunkRef(
        record=offset,
        length=length,
        start_time=start_time,
        end_time=end_time,
        index_start=int(pairs["off"].min()) if len(pairs) else 0,
        index_length=index_length if len(pairs) else 0,
        channels=cids if cids else None,
        usize=usize,
    )


def _read(cls, content: bytes):
    return cls.read(ReadDataStream(io.BytesIO(content)))


# the first 23 bytes of a Message record: opcode, record length, channel, sequence, log_time
MESSAGE_HEAD = np.dtype(
    {
        "names": ["op", "len", "channel", "sequence", "log_time"],
        "formats": ["u1", "<u8", "<u2", "<u4", "<u8"],
        "offsets": [0, 1, 9, 11, 15],
        "itemsize": 23,
    }
)


def gather(arr: np.ndarray, offsets: np.ndarray, width: int) -> np.ndarray:
    """(n, width) bytes starting at each offset (rows of a sliding-window view: one copy, no index array)."""
    if offsets.size == 0:
        return np.zeros((0, width), np.uint8)
    if int(offsets.max()) + width > arr.size or int(offsets.min()) < 0:
        raise LogFormatError("a message index points past the end of its chunk")
    # every window of `width` bytes as one item of a strided view (built directly: as_strided and
    # sliding_window_view cost ~0.3 ms a call), then one item gather: a memcpy per row
    items = np.ndarray(shape=(arr.size - width + 1,), dtype=np.dtype((np.void, width)), buffer=arr, strides=(1,))
    return items[offsets].view(np.uint8).reshape(offsets.size, width)


def heads(arr: np.ndarray, offs: np.ndarray) -> np.ndarray:
    """Structured (op, len, channel, sequence, log_time) of the Message records at offs."""
    if offs.size == 0:
        return np.zeros(0, MESSAGE_HEAD)
    return np.ascontiguousarray(gather(arr, offs, 23)).view(MESSAGE_HEAD).ravel()


def gather_u64(arr: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(gather(arr, offsets, 8)).view("<u8").ravel()


def _decompress(compression: str, data, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise LogFormatError(f"unsupported chunk compression {compression!r}")


def _walk_messages(raw: bytes, log: LogFile | None, k: int, register: bool = False) -> dict[int, np.ndarray]:
    """Walk a decompressed chunk record by record: (log_time, offset) per channel; other records are
    registered into ``log`` when ``register``."""
    found: dict[int, list[tuple[int, int]]] = {}
    pos, stop = 0, len(raw)
    while pos + 9 <= stop:
        op, ln = _REC.unpack_from(raw, pos)
        end = pos + 9 + ln
        if end > stop:
            where = f"{log.path}: " if log is not None else ""
            raise LogFormatError(f"{where}chunk {k}: a record overruns the chunk at chunk offset {pos}")
        if op == Opcode.MESSAGE and ln >= 22:
            cid, _, log_time = struct.unpack_from("<HIQ", raw, pos + 9)
            found.setdefault(cid, []).append((log_time, pos))
        elif register and log is not None:
            _register(log, op, raw[pos + 9 : end])
        pos = end
    return {cid: np.asarray(v, dtype=np.uint64).reshape(-1, 2) for cid, v in found.items()}


def _register(log: LogFile, op: int, content: bytes) -> None:
    if op == Opcode.SCHEMA:
        s = _read(Schema, content)
        log.schemas.setdefault(s.id, s)
    elif op == Opcode.CHANNEL:
        c = _read(Channel, content)
        log.channels.setdefault(c.id, c)
    elif op == Opcode.METADATA:
        log.metadata.append(_read(Metadata, content))
    elif op == Opcode.ATTACHMENT:
        log.attachments.append(_read(Attachment, content))


def open_file(path: str | Path, validate_crcs: bool = False) -> LogFile:
    """Open an MCAP file (see module docstring). Raises LogFormatError if it is not MCAP at all; a truncated
    or damaged tail only ends the walk (``complete`` False, ``stopped`` says where and why)."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read ({exc.strerror})") from None
    log = LogFile(path=path, validate_crcs=validate_crcs, _fd=fd)
    log.size = os.fstat(fd).st_size
    head = log.pread(0, len(MAGIC))
    if log.size == 0:
        raise LogFormatError(f"{path}: not an MCAP file (the file is empty: 0 bytes)")
    if head != MAGIC:
        raise LogFormatError(f"{path}: not an MCAP file (the first 8 bytes are not the MCAP magic)")
    if not _from_summary(log):
        _walk(log)
    return log


def _summary_records(log: LogFile, summary: bytes) -> tuple[Statistics | None, list, list, list] | None:
    """The summary section's records: schemas and channels go into ``log``; (statistics, chunk indexes,
    metadata indexes, attachment indexes) are returned. None if it cannot be parsed."""
    stats: Statistics | None = None
    indexes: list[ChunkRef] = []
    meta_idx: list[MetadataIndex] = []
    att_idx: list[AttachmentIndex] = []
    pos = 0
    try:
        while pos + 9 <= len(summary):
            op, ln = _REC.unpack_from(summary, pos)
            content = summary[pos + 9 : pos + 9 + ln]
            if len(content) != ln:
                return None
            if op == Opcode.SCHEMA:
                sc = _read(Schema, content)
                log.schemas[sc.id] = sc
            elif op == Opcode.CHANNEL:
                c = _read(Channel, content)
                log.channels[c.id] = c
            elif op == Opcode.STATISTICS:
                stats = _read(Statistics, content)
            elif op == Opcode.CHUNK_INDEX:
                indexes.append(_chunk_index(content))
            elif op == Opcode.METADATA_INDEX:
                meta_idx.append(_read(MetadataIndex, content))
            elif op == Opcode.ATTACHMENT_INDEX:
                att_idx.append(_read(AttachmentIndex, content))
            pos += 9 + ln
    except Exception:  # noqa: BLE001 - a summary we cannot parse: walk the file instead
        return None
    return stats, indexes, meta_idx, att_idx


def _from_summary(log: LogFile) -> bool:
    """Fill ``log`` from the footer and summary; False if there is none usable (then the file is walked)."""
    if log.size < 2 * len(MAGIC) + _FOOTER_SIZE:
        return False
    tail = log.pread(log.size - len(MAGIC) - _FOOTER_SIZE, _FOOTER_SIZE + len(MAGIC))
    if tail[-len(MAGIC) :] != MAGIC or tail[0] != Opcode.FOOTER or _REC.unpack_from(tail, 0)[1] != 20:
        return False
    summary_start, _, _ = struct.unpack_from("<QQI", tail, 9)
    footer_at = log.size - len(MAGIC) - _FOOTER_SIZE
    if not (len(MAGIC) < summary_start <= footer_at):
        return False
    parsed = _summary_records(log, log.pread(summary_start, footer_at - summary_start))
    if parsed is None:
        return False
    stats, indexes, meta_idx, att_idx = parsed
    if stats is None or len(indexes) != stats.chunk_count or len(log.channels) < stats.channel_count:
        return False
    if stats.message_count and not indexes:
        return False  # unchunked messages: only a walk finds them
    log.chunks.extend(indexes)
    for mi in meta_idx:
        rec = log.pread(mi.offset, mi.length)
        log.metadata.append(_read(Metadata, rec[9:]))
    for ai in att_idx:
        rec = log.pread(ai.offset, ai.length)
        log.attachments.append(_read(Attachment, rec[9:]))
    log.counts = {cid: n for cid, n in stats.channel_message_counts.items() if n}
    log.complete = True
    log.bytes_used = log.size
    return True


def _walk(log: LogFile) -> None:
    """Record by record from the start: the path for files without a summary (killed writers)."""
    walk = _Walk(log)
    walk.records()
    walk.close_or_stop()
    if walk.loose:
        _add_loose(log, walk.loose)
    size = log.size
    log.complete = walk.footer and log.pread(size - len(MAGIC), len(MAGIC)) == MAGIC
    if not log.complete and not log.stopped:
        n = sum(1 for c in log.chunks if c.loose is None)
        log.stopped = (
            f"the file ends at byte {size} after {n} chunk(s) with no summary or footer (the writer did not "
            f"finish: killed or crashed)"
            if not walk.footer
            else "the footer is not followed by the closing MCAP magic"
        )


class _Walk:
    """The state of a walk: the chunk whose message indexes are being read, messages outside chunks."""

    def __init__(self, log: LogFile) -> None:
        self.log = log
        self.loose: list[bytes] = []
        self.footer = False
        self.chunk: ChunkRef | None = None  # the last chunk, while its message indexes are read
        self.index_cids: list[int] = []

    def where(self) -> str:
        n = len(self.log.chunks) + (self.chunk is not None)
        return f"after chunk {n - 1}" if n else "before the first chunk"

    def close_chunk(self) -> None:
        chunk, log = self.chunk, self.log
        if chunk is None:
            return
        k = len(log.chunks)
        log.chunks.append(chunk)
        raw = log.raw(k)
        if self.index_cids:
            chunk.channels = frozenset(self.index_cids)
            ents = log.entries(k)
            _register_gaps(log, raw, ents, k)
        else:
            chunk.walked = _walk_messages(raw, log, k, register=True)
            chunk.channels = frozenset(chunk.walked)
            ents = chunk.walked
        for cid, e in ents.items():
            if len(e):
                log.counts[cid] = log.counts.get(cid, 0) + len(e)
        self.chunk = None
        self.index_cids.clear()

    def close_or_stop(self) -> bool:
        """Close the pending chunk; False (and ``stopped`` says why) if its contents are damaged."""
        try:
            self.close_chunk()
        except LogFormatError as exc:
            self.log.chunks.pop()
            self.log.stopped = self.log.stopped or str(exc).removeprefix(f"{self.log.path}: ")
            self.chunk = None
            return False
        return True

    def _truncated(self, pos: int, op: int, ln: int) -> str:
        size = self.log.size
        if op == Opcode.CHUNK:
            k = len(self.log.chunks) + (self.chunk is not None)
            return (f"truncated at byte {pos} in chunk {k}: the chunk record needs {9 + ln} bytes, the file has "
                    f"{size - pos} (the writer stopped while writing it)")
        name = Opcode(op).name.lower() if op in _VALID_OPS else f"0x{op:02x}"
        return (f"truncated at byte {pos} in a {name} record {self.where()}: it needs {9 + ln} bytes, the file "
                f"has {size - pos}")

    def _stop_reason(self, pos: int) -> tuple[str, int, int]:
        """(why the walk stops here or "", opcode, length) of the record at pos."""
        size = self.log.size
        if size - pos < 9:
            return f"truncated at byte {pos} {self.where()}: {size - pos} bytes of a 9-byte record header", 0, 0
        op, ln = _REC.unpack_from(self.log.pread(pos, 9), 0)
        if op not in _VALID_OPS and op < 0x80:
            return (f"no MCAP record at byte {pos} {self.where()} (opcode 0x{op:02x}): the rest of the file is "
                    f"damaged (zeroed or overwritten)"), op, ln
        if pos + 9 + ln > size:
            return self._truncated(pos, op, ln), op, ln
        return "", op, ln

    def records(self) -> None:
        log = self.log
        pos = len(MAGIC)
        while pos < log.size:
            stop, op, ln = self._stop_reason(pos)
            if stop:
                log.stopped = stop
                return
            end = pos + 9 + ln
            if op == Opcode.MESSAGE_INDEX and self.chunk is not None:
                self._message_index(pos, end)
            elif not self.close_or_stop():
                return
            else:
                self._record(pos, op, ln)
            log.bytes_used = end
            pos = end
            if self.footer:
                return

    def _message_index(self, pos: int, end: int) -> None:
        chunk = self.chunk
        assert chunk is not None  # called only for a message index after a chunk
        if not self.index_cids:
            chunk.index_start = pos
        (cid,) = struct.unpack_from("<H", self.log.pread(pos + 9, 2), 0)
        self.index_cids.append(cid)
        chunk.index_length = end - chunk.index_start

    def _record(self, pos: int, op: int, ln: int) -> None:
        log = self.log
        if op == Opcode.CHUNK:
            start_time, end_time = struct.unpack_from("<QQ", log.pread(pos + 9, 16), 0)
            self.chunk = ChunkRef(record=pos, length=9 + ln, start_time=start_time, end_time=end_time)
        elif op == Opcode.MESSAGE:
            self.loose.append(log.pread(pos, 9 + ln))
        elif op == Opcode.FOOTER:
            self.footer = True
        elif op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA, Opcode.ATTACHMENT):
            _register(log, op, log.pread(pos + 9, ln))


def _add_loose(log: LogFile, loose: list[bytes]) -> None:
    """Messages written outside any chunk, as one walked pseudo-chunk."""
    raw = b"".join(loose)
    ref = ChunkRef(record=0, length=len(raw), start_time=0, end_time=0, loose=raw)
    ref.walked = _walk_messages(raw, log, len(log.chunks))
    ref.channels = frozenset(ref.walked)
    times = [int(e[:, 0].min()) for e in ref.walked.values() if len(e)]
    ref.start_time = min(times, default=0)
    ref.end_time = max((int(e[:, 0].max()) for e in ref.walked.values() if len(e)), default=0)
    for cid, e in ref.walked.items():
        log.counts[cid] = log.counts.get(cid, 0) + len(e)
    log.chunks.append(ref)


def _register_gaps(log: LogFile, raw: bytes, ents: dict[int, np.ndarray], k: int) -> None:
    """Schemas and channels of a chunk sit between its messages: walk only the gaps."""
    arr = np.frombuffer(raw, np.uint8)
    offs = [e[:, 1].astype(np.int64) for e in ents.values() if len(e)]
    if not offs:
        _walk_messages(raw, log, k, register=True)
        return
    o = np.sort(np.concatenate(offs))
    if int(o[-1]) + 23 > len(raw):
        raise LogFormatError(f"{log.path}: chunk {k}: its message index points past the end of the chunk")
    h = heads(arr, o)
    if not np.all(h["op"] == Opcode.MESSAGE):
        raise LogFormatError(f"{log.path}: chunk {k}: its message index does not point at messages")
    ends = o + 9 + h["len"].astype(np.int64)
    starts = np.concatenate([[0], ends])
    stops = np.concatenate([o, [len(raw)]])
    for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
        if b > a:
            _walk_messages(raw[a:b], log, k, register=True)
