"""One tolerant pass over an MCAP file: every record in file order, complete or truncated.

Used by the reader and by recover. The pass decompresses each chunk once to learn where every message is
(channel, offset, payload length, log time, sequence: small numpy arrays per chunk, taken from the
MessageIndex records where they are usable, else by walking the chunk) and then drops it: keeping every
decompressed chunk would cost more than decompressing again (fresh memory is slow to fault in on this
class of machine: ~1 GB took 3.5 s to touch against 0.05 s to decompress 3,600 chunks into reused memory).
Decoding a topic later decompresses the chunks again into the same reused buffer (``ScanResult.raw``).

A killed writer leaves no summary and no footer; every chunk written completely is still here, and the
scan stops cleanly at the first incomplete record (``stopped`` says where and why).
"""

from __future__ import annotations

import io
import mmap
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Metadata, Schema

from spgc_drone.log.container import MAGIC

_REC = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression string length
PAYLOAD_OFFSET = 31  # bytes of a Message record before its payload


class LogFormatError(ValueError):
    """The file is not a readable MCAP log (message names the file and the reason)."""


@dataclass
class ChunkRef:
    """Where one chunk is and what messages it holds (arrays in record order within the chunk)."""

    start: int  # offset of the (compressed) records in the file
    size: int
    compression: str
    uncompressed_size: int
    channel: np.ndarray  # uint16 per message
    offset: np.ndarray  # int64 record offset inside the decompressed chunk
    length: np.ndarray  # int64 payload length
    log_time: np.ndarray  # uint64 ns
    sequence: np.ndarray  # uint32
    raw: bytes | None = None  # records of loose (unchunked) messages, kept as they are


@dataclass
class ScanResult:
    path: Path
    data: bytes | mmap.mmap = b""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    chunks: list[ChunkRef] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)  # messages per channel
    complete: bool = False  # footer and closing magic present
    stopped: str = ""  # why the scan stopped early ("" if it reached the end)
    bytes_total: int = 0
    bytes_used: int = 0  # bytes of the file up to the last whole record read

    def raw(self, k: int) -> bytes:
        """The decompressed records of chunk k."""
        ref = self.chunks[k]
        if ref.raw is not None:
            return ref.raw
        payload = memoryview(self.data)[ref.start : ref.start + ref.size]
        try:
            return _decompress(ref.compression, payload, ref.uncompressed_size)
        finally:
            payload.release()

    @property
    def message_count(self) -> int:
        return int(sum(self.counts.values()))


def _read(cls, content: bytes):
    return cls.read(ReadDataStream(io.BytesIO(content)))


# the first 23 bytes of a Message record: opcode, record length, channel, sequence, log_time
_MESSAGE_HEAD = np.dtype(
    {
        "names": ["op", "len", "channel", "sequence", "log_time"],
        "formats": ["u1", "<u8", "<u2", "<u4", "<u8"],
        "offsets": [0, 1, 9, 11, 15],
        "itemsize": 23,
    }
)
_HEAD_COLS = np.arange(23)


def _heads(arr: np.ndarray, offs: np.ndarray) -> np.ndarray:
    """Structured (op, len, channel, sequence, log_time) of the Message records at sorted offs.

    Records at a constant stride (a channel's run inside a recorder chunk) are read with one strided
    copy; anything else with a fancy-index gather.
    """
    if offs.size == 0:
        return np.zeros(0, _MESSAGE_HEAD)
    if int(offs[-1]) + 23 > arr.size:
        raise IndexError("message record header past the end of its chunk")
    if offs.size > 1:
        stride = int(offs[1] - offs[0])
        if stride >= 23 and int(offs[-1] - offs[0]) == stride * (offs.size - 1) and np.all(np.diff(offs) == stride):
            block = np.lib.stride_tricks.as_strided(
                arr[int(offs[0]) :], shape=(offs.size, 23), strides=(stride, 1), writeable=False
            )
            return np.ascontiguousarray(block).view(_MESSAGE_HEAD).ravel()
    return arr[offs[:, None] + _HEAD_COLS].view(_MESSAGE_HEAD).ravel()


def _gather(arr: np.ndarray, offsets: np.ndarray, width: int) -> np.ndarray:
    """(n, width) bytes starting at each offset: rows of a sliding-window view (no index array)."""
    if offsets.size == 0:
        return np.zeros((0, width), np.uint8)
    if int(offsets.max()) + width > arr.size:
        raise IndexError("gather past the end of the buffer")
    return np.lib.stride_tricks.sliding_window_view(arr, width)[offsets]


def _gather_u64(arr: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    return _gather(arr, offsets, 8).view("<u8").ravel()


def _decompress(compression: str, data, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise LogFormatError(f"unsupported chunk compression {compression!r}")


class _Walker:
    def __init__(self, result: ScanResult) -> None:
        self.r = result
        self.loose: list[bytes] = []

    def record(self, op: int, content: bytes) -> None:
        if op == Opcode.SCHEMA:
            s = _read(Schema, content)
            self.r.schemas.setdefault(s.id, s)
        elif op == Opcode.CHANNEL:
            c = _read(Channel, content)
            self.r.channels.setdefault(c.id, c)
        elif op == Opcode.METADATA:
            self.r.metadata.append(_read(Metadata, content))
        elif op == Opcode.ATTACHMENT:
            self.r.attachments.append(_read(Attachment, content))

    def walk(self, raw: bytes, start: int, stop: int) -> list[int]:
        """Record offsets of the messages in raw[start:stop]; other records are registered."""
        found = []
        pos = start
        while pos + 9 <= stop:
            op, ln = _REC.unpack_from(raw, pos)
            end = pos + 9 + ln
            if end > stop:
                raise LogFormatError(f"{self.r.path}: record overruns its chunk at chunk offset {pos}")
            if op == Opcode.MESSAGE:
                found.append(pos)
            else:
                self.record(op, raw[pos + 9 : end])
            pos = end
        return found

    def chunk(self, head: tuple, raw: bytes, index: list[np.ndarray]) -> None:
        """Locate the messages of a decompressed chunk; `index` holds its MessageIndex entries."""
        arr = np.frombuffer(raw, np.uint8)
        heads = None
        if index:
            # per channel first (each is one constant-stride run in recorder files), then in file order
            per = [np.sort(e[:, 1].astype(np.int64)) for e in index if e.size]
            offs = np.concatenate(per) if per else np.zeros(0, np.int64)
            if offs.size and int(offs.max()) + PAYLOAD_OFFSET <= len(raw):
                heads = np.concatenate([_heads(arr, o) for o in per])
                order = np.argsort(offs, kind="stable")
                offs, heads = offs[order], heads[order]
                ends = offs + 9 + heads["len"].astype(np.int64)
                if not (np.all(heads["op"] == Opcode.MESSAGE) and int(ends[-1]) <= len(raw)):
                    heads = None
        if heads is not None:
            # non-message records (schemas, channels) sit in the gaps between messages
            starts = np.concatenate([[0], ends])
            stops = np.concatenate([offs, [len(raw)]])
            gap = starts != stops
            extra = []
            for a, b in zip(starts[gap].tolist(), stops[gap].tolist(), strict=True):
                extra += self.walk(raw, a, b)
            if extra:
                offs = np.sort(np.concatenate([offs, np.asarray(extra, np.int64)]))
                heads = _heads(arr, offs)
        else:
            offs = np.asarray(self.walk(raw, 0, len(raw)), np.int64)
            heads = _heads(arr, offs)
        self.add(head, None, offs, heads)

    def add(self, head: tuple, raw: bytes | None, offs: np.ndarray, heads: np.ndarray) -> None:
        ref = ChunkRef(
            *head,
            channel=heads["channel"].copy(),
            offset=offs,
            length=heads["len"].astype(np.int64) - 22,
            log_time=heads["log_time"].copy(),
            sequence=heads["sequence"].copy(),
            raw=raw,
        )
        counts = np.bincount(ref.channel)
        for cid in np.flatnonzero(counts).tolist():
            self.r.counts[cid] = self.r.counts.get(cid, 0) + int(counts[cid])
        self.r.chunks.append(ref)

    def finish_loose(self) -> None:
        if self.loose:
            raw = b"".join(self.loose)
            arr = np.frombuffer(raw, np.uint8)
            sizes = np.array([len(x) for x in self.loose], np.int64)
            offs = np.concatenate([[0], np.cumsum(sizes[:-1])])
            self.add((0, len(raw), "", len(raw)), raw, offs, _heads(arr, offs))


def scan(path: str | Path, validate_crcs: bool = False) -> ScanResult:
    """Read the whole file once. Raises LogFormatError if it is not MCAP; a truncated or damaged tail only
    ends the scan (``stopped`` says where and why, ``complete`` is False)."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            size = f.seek(0, 2)
            data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read ({exc.strerror})") from None
    result = ScanResult(path=path, data=data, bytes_total=len(data))
    if data[: len(MAGIC)] != MAGIC:
        raise LogFormatError(f"{path}: not an MCAP file (the first 8 bytes are not the MCAP magic)")
    walker = _Walker(result)
    pos = len(MAGIC)
    pending = None  # (head, raw, index entries) of the chunk whose message indexes are being read
    footer = False
    while pos < len(data):
        if len(data) - pos < 9:
            result.stopped = f"truncated record header at byte {pos}"
            break
        op, ln = _REC.unpack_from(data, pos)
        start, end = pos + 9, pos + 9 + ln
        if end > len(data):
            result.stopped = f"truncated record (opcode 0x{op:02x}, {ln} bytes) at byte {pos}"
            break
        if op == Opcode.MESSAGE_INDEX and pending is not None:
            rec_len = struct.unpack_from("<I", data, start + 2)[0]
            pending[2].append(np.frombuffer(data, "<u8", count=rec_len // 8, offset=start + 6).reshape(-1, 2))
        else:
            if pending is not None:
                walker.chunk(*pending)
                pending = None
            if op == Opcode.CHUNK:
                _, _, usize, crc, clen = _CHUNK_HEAD.unpack_from(data, start)
                compression = bytes(data[start + 32 : start + 32 + clen]).decode()
                dlen = struct.unpack_from("<Q", data, start + 32 + clen)[0]
                head = (start + 40 + clen, dlen, compression, usize)
                view = memoryview(data)[head[0] : head[0] + dlen]
                try:
                    raw = _decompress(compression, view, usize)
                except (zstandard.ZstdError, RuntimeError) as exc:
                    result.stopped = f"chunk at byte {pos} does not decompress ({exc})"
                    break
                finally:
                    view.release()
                if len(raw) != usize or (validate_crcs and crc and zlib.crc32(raw) != crc):
                    result.stopped = f"chunk at byte {pos} fails its size/CRC check"
                    break
                pending = (head, raw, [])
            elif op == Opcode.MESSAGE:
                walker.loose.append(bytes(data[pos:end]))
            elif op == Opcode.FOOTER:
                footer = True
            elif op != Opcode.DATA_END:
                walker.record(op, bytes(data[start:end]))
        result.bytes_used = end
        pos = end
        if footer:
            break
    if pending is not None:
        walker.chunk(*pending)
    walker.finish_loose()
    result.complete = footer and data[-len(MAGIC) :] == MAGIC
    return result
