"""One tolerant pass over an MCAP file: every record in file order, complete or truncated.

Used by the reader (fast: message offsets come from the per-chunk MessageIndex records as numpy arrays, so
no per-message Python work) and by recover (a killed writer leaves no summary and no footer; every chunk
that was completely written is still here). A chunk without usable message indexes is walked record by
record instead.
"""

from __future__ import annotations

import io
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


class LogFormatError(ValueError):
    """The file is not a readable MCAP log (message names the file and the reason)."""


@dataclass
class ScanResult:
    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    blob: bytes = b""  # message records (decompressed chunks and loose messages), concatenated
    buffer: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))  # the same bytes as numpy
    offsets: dict[int, np.ndarray] = field(default_factory=dict)  # channel id -> record offsets in buffer
    chunks: int = 0
    complete: bool = False  # footer and closing magic present
    stopped: str = ""  # why the scan stopped early ("" if it reached the end)
    bytes_total: int = 0
    bytes_used: int = 0  # bytes of the file up to the last whole record read


def _read(cls, content: bytes):
    return cls.read(ReadDataStream(io.BytesIO(content)))


class _Walker:
    def __init__(self, result: ScanResult, validate_crcs: bool) -> None:
        self.r = result
        self.validate = validate_crcs
        self.pieces: list[bytes] = []
        self.base = 0
        self.per_channel: dict[int, list[np.ndarray]] = {}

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

    def loose_message(self, record: bytes) -> None:
        channel_id = struct.unpack_from("<H", record, 9)[0]
        self.per_channel.setdefault(channel_id, []).append(np.array([self.base], np.int64))
        self.pieces.append(record)
        self.base += len(record)

    def chunk(self, raw: bytes, index: dict[int, np.ndarray]) -> None:
        """Register a decompressed chunk; `index` maps channel -> record offsets from MessageIndex."""
        arr = np.frombuffer(raw, np.uint8)
        offsets = {}
        ok = bool(index)
        if ok:
            allofs = np.sort(np.concatenate(list(index.values()))).astype(np.int64)
            ok = (
                allofs.size > 0
                and int(allofs[-1]) + 9 <= len(raw)
                and bool(np.all(arr[allofs] == Opcode.MESSAGE))
            )
        if ok:
            lengths = _gather_u64(arr, allofs + 1)
            ends = allofs + 9 + lengths.astype(np.int64)
            ok = int(ends[-1]) <= len(raw)
        if ok:
            offsets = {cid: np.sort(o.astype(np.int64)) for cid, o in index.items()}
            # non-message records (schemas, channels) sit in the gaps between messages
            starts = np.concatenate([[0], ends])
            stops = np.concatenate([allofs, [len(raw)]])
            for a, b in zip(starts[starts != stops].tolist(), stops[starts != stops].tolist(), strict=True):
                extra = self._walk_chunk(raw, a, b)
                for cid, o in extra.items():
                    offsets[cid] = np.sort(np.concatenate([offsets.get(cid, np.zeros(0, np.int64)), o]))
        else:
            offsets = self._walk_chunk(raw, 0, len(raw))
        for cid, o in offsets.items():
            self.per_channel.setdefault(cid, []).append(o + self.base)
        self.pieces.append(raw)
        self.base += len(raw)
        self.r.chunks += 1

    def _walk_chunk(self, raw: bytes, start: int, stop: int) -> dict[int, np.ndarray]:
        found: dict[int, list[int]] = {}
        pos = start
        while pos + 9 <= stop:
            op, ln = _REC.unpack_from(raw, pos)
            end = pos + 9 + ln
            if end > stop:
                raise LogFormatError(f"{self.r.path}: record overruns its chunk at chunk offset {pos}")
            if op == Opcode.MESSAGE:
                found.setdefault(struct.unpack_from("<H", raw, pos + 9)[0], []).append(pos)
            else:
                self.record(op, raw[pos + 9 : end])
            pos = end
        return {cid: np.asarray(v, np.int64) for cid, v in found.items()}


def _gather(arr: np.ndarray, offsets: np.ndarray, width: int) -> np.ndarray:
    """(n, width) bytes starting at each offset: rows of a sliding-window view (no index array)."""
    if offsets.size == 0:
        return np.zeros((0, width), np.uint8)
    if int(offsets.max()) + width > arr.size:
        raise IndexError("gather past the end of the buffer")
    return np.lib.stride_tricks.sliding_window_view(arr, width)[offsets]


def _gather_u64(arr: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    return _gather(arr, offsets, 8).view("<u8").ravel()


def _gather_u32(arr: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    return _gather(arr, offsets, 4).view("<u4").ravel()


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise LogFormatError(f"unsupported chunk compression {compression!r}")


def scan(path: str | Path, validate_crcs: bool = False) -> ScanResult:
    """Read the whole file once. Raises LogFormatError if it is not MCAP; a truncated or damaged tail only
    ends the scan (``stopped`` says where and why, ``complete`` is False)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read ({exc.strerror})") from None
    result = ScanResult(path=path, bytes_total=len(data))
    if not data.startswith(MAGIC):
        raise LogFormatError(f"{path}: not an MCAP file (the first 8 bytes are not the MCAP magic)")
    walker = _Walker(result, validate_crcs)
    pos = len(MAGIC)
    pending: tuple[bytes, dict[int, np.ndarray]] | None = None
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
            channel_id, rec_len = struct.unpack_from("<HI", data, start)
            entries = np.frombuffer(data, "<u8", count=rec_len // 8, offset=start + 6).reshape(-1, 2)
            pending[1][channel_id] = entries[:, 1]
        else:
            if pending is not None:
                walker.chunk(*pending)
                pending = None
            if op == Opcode.CHUNK:
                t0, t1, size, crc, clen = _CHUNK_HEAD.unpack_from(data, start)
                compression = data[start + 32 : start + 32 + clen].decode()
                dlen = struct.unpack_from("<Q", data, start + 32 + clen)[0]
                payload = data[start + 40 + clen : start + 40 + clen + dlen]
                try:
                    raw = _decompress(compression, payload, size)
                except zstandard.ZstdError as exc:
                    result.stopped = f"chunk at byte {pos} does not decompress ({exc})"
                    break
                if len(raw) != size or (validate_crcs and crc and zlib.crc32(raw) != crc):
                    result.stopped = f"chunk at byte {pos} fails its size/CRC check"
                    break
                pending = (raw, {})
            elif op == Opcode.MESSAGE:
                walker.loose_message(data[pos:end])
            elif op == Opcode.FOOTER:
                footer = True
            elif op == Opcode.DATA_END:
                pass
            else:
                walker.record(op, data[start:end])
        result.bytes_used = end
        pos = end
        if footer:
            break
    if pending is not None:
        walker.chunk(*pending)
    result.complete = footer and data.endswith(MAGIC)
    result.blob = b"".join(walker.pieces)
    result.buffer = np.frombuffer(result.blob, np.uint8)
    result.offsets = {cid: np.concatenate(v) for cid, v in walker.per_channel.items()}
    return result


def message_fields(
    result: ScanResult, channel_id: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(record offsets, log_time ns, sequence, payload length) of a channel's messages, in file order."""
    offs = result.offsets.get(channel_id, np.zeros(0, np.int64))
    buf = result.buffer
    if offs.size == 0:
        empty = np.zeros(0, np.int64)
        return offs, empty.astype(np.uint64), empty.astype(np.uint32), empty
    lengths = _gather_u64(buf, offs + 1).astype(np.int64) - 22
    seq = _gather_u32(buf, offs + 11)
    log_time = _gather_u64(buf, offs + 15)
    return offs, log_time, seq, lengths
