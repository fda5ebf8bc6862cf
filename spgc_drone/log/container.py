"""A chunked, indexed MCAP writer with a fast message path.

Why not ``mcap.writer.Writer`` directly: its ``add_message`` builds a ``Message`` dataclass and writes it
field by field through a BytesIO (about 3.7 us a message measured here), which alone would eat the
recorder's 100k messages/s budget. This writer keeps each message as one record (``bytes``: header and
payload) in a list and builds the per-channel message index from typed arrays; ``add_record`` takes a record
the caller packed itself (the recorder packs a signal's header and fields with one ``struct`` call, see
``message_record``). Everything that is not per-message
(header, schemas, channels, chunk records, indexes, statistics, summary, footer) is serialised by the
``mcap`` package's own record classes, so the file layout is the reference implementation's. Files are
checked against ``mcap.reader`` in tests.

Crash safety: each finished chunk and its message indexes are written and the stream flushed, so a killed
process loses at most the chunk in progress; ``flush()`` closes it early (the recorder calls it about once
per simulated second).
"""

from __future__ import annotations

import operator
import struct
import zlib
from collections import OrderedDict
from typing import BinaryIO

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
MESSAGE_HEADER_FORMAT = "<BQHIQQ"  # opcode, record length, channel, sequence, log_time, publish_time
MESSAGE_HEADER = struct.Struct(MESSAGE_HEADER_FORMAT)
MESSAGE_HEADER_SIZE = MESSAGE_HEADER.size  # 31 bytes; the payload follows
MESSAGE_FIXED = 22  # record-content bytes before the payload (channel 2 + sequence 4 + two times 8)
_CHANNEL = struct.Struct("<H")  # a record's channel: at byte 9
_TIMES_AT = struct.Struct("<IQQ")  # sequence, log_time, publish_time: at byte 11 of a message record


def message_record(channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> bytes:
    """One MCAP Message record (opcode, length, channel, sequence, times, payload) as it goes in a chunk."""
    try:
        header = MESSAGE_HEADER.pack(5, MESSAGE_FIXED + len(data), channel_id, sequence, log_time, publish_time)
    except struct.error:
        raise ValueError(
            f"message time {log_time} ns / sequence {sequence} out of range: MCAP times are "
            f"unsigned 64-bit ns, so sim time must be >= 0"
        ) from None
    return header + data


_TIME_AT = np.arange(15, 23)  # a record's log_time bytes: after opcode 1, length 8, channel 2, sequence 4
_CHANNEL_AT = np.arange(9, 11)


def _record_columns(records: list[bytes]) -> tuple[bytes, np.ndarray, np.ndarray, np.ndarray]:
    """(the records joined, their log times uint64, channels int64, sizes int64), read from their headers."""
    sizes = np.array(list(map(len, records)), dtype=np.int64)  # a list first: np.fromiter on map is slower
    starts = np.zeros(len(records), dtype=np.int64)
    np.cumsum(sizes[:-1], out=starts[1:])
    joined = b"".join(records)
    flat = np.frombuffer(joined, dtype=np.uint8)
    times = flat[starts[:, None] + _TIME_AT].view("<u8").reshape(-1).astype(np.uint64)
    chans = flat[starts[:, None] + _CHANNEL_AT].view("<u2").reshape(-1).astype(np.int64)
    return joined, times, chans, sizes


def _pick(items: list[bytes], index: np.ndarray) -> tuple[bytes, ...]:
    """items[i] for i in index (one or more), as a tuple, in C."""
    if index.size == 1:
        return (items[int(index[0])],)
    return operator.itemgetter(*index.tolist())(items)


class FastMcapWriter:
    """Write an MCAP file: zstd, lz4 (or uncompressed) chunks, message/chunk/metadata/attachment indexes,
    statistics and summary offsets, as ``mcap.writer.Writer(index_types=ALL)`` does.

    The file is in log-time order from start to end (inside chunks and across them), as ``mcap doctor`` and
    streaming players expect, even when messages arrive up to ``max_lag_s`` late; identical schemas are
    registered once."""

    def __init__(
        self, stream: BinaryIO, chunk_size: int = 256 * 1024, compression: str = "zstd", max_lag_s: float = 2.0
    ) -> None:
        if compression not in ("zstd", "lz4", ""):
            raise ValueError(f"compression must be 'zstd', 'lz4' or '' (none), got {compression!r}")
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._zstd = zstandard.ZstdCompressor(level=3) if compression == "zstd" else None
        self._pos = 0  # bytes written to the stream so far (tell() on unbuffered pipes is not reliable)
        self._schemas: OrderedDict[int, Schema] = OrderedDict()
        self._channels: OrderedDict[int, Channel] = OrderedDict()
        self._channel_counts: dict[int, int] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._message_count = 0
        self._metadata_count = 0
        self._attachment_count = 0
        self._start_time: int | None = None
        self._end_time = 0
        self._finished = False
        self._schema_ids: dict[tuple[str, str, bytes], int] = {}
        # log-time order: _now is the latest time added, _lag the largest lateness seen (capped at max_lag),
        # _floor the latest time already on disk; see add_message and _finalize_chunk
        self._now = 0
        self._lag = 0
        self._max_lag = int(max_lag_s * 1e9)
        self._floor = 0
        self.clamped = 0
        self._limit = chunk_size
        self._reset_chunk()

    # -- chunk state -------------------------------------------------------------------------------------
    def _reset_chunk(self) -> None:
        self._parts: list[bytes] = []  # schema and channel records of the chunk
        self._reset_messages()

    def _reset_messages(self) -> None:
        # the open chunk's messages in arrival order, each its whole record (header and payload): the log time
        # and channel of each are read back from the records' headers per chunk (see _record_columns), so a
        # message costs one append here
        self._records: list[bytes] = []
        self._chunk_bytes = 0

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)

    def _write_record(self, record) -> int:
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        offset = self._pos
        self._write(data)
        return offset

    def _add_to_chunk(self, record) -> None:
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        self._parts.append(data)

    # -- public API ----------------------------------------------------------------------------------------
    def start(self, profile: str = "", library: str = "spgc-drone") -> None:
        self._write(MAGIC)
        self._write_record(Header(profile=profile, library=library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """The id of this schema; one schema record per distinct (name, encoding, data)."""
        key = (name, encoding, bytes(data))
        known = self._schema_ids.get(key)
        if known is not None:
            return known
        schema_id = len(self._schemas) + 1
        schema = Schema(id=schema_id, name=name, encoding=encoding, data=data)
        self._schemas[schema_id] = schema
        self._schema_ids[key] = schema_id
        self._add_to_chunk(schema)
        return schema_id

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str] | None = None
    ) -> int:
        channel_id = len(self._channels) + 1
        channel = Channel(
            id=channel_id,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=dict(metadata or {}),
        )
        self._channels[channel_id] = channel
        self._channel_counts[channel_id] = 0
        self._add_to_chunk(channel)
        return channel_id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> None:
        """One message: its record packed here, then as ``add_record``.

        A message older than what is already on disk (later than the reorder window) is written at the
        oldest time still allowed (``clamped`` counts them), so the file stays in log-time order."""
        if log_time >= self._now:
            self._now = log_time
        elif log_time < self._floor:
            self.clamped += 1
            log_time = self._floor
            if publish_time < log_time:
                publish_time = log_time
        elif self._now - log_time > self._lag:
            self._lag = min(self._now - log_time, self._max_lag)
        self._append(channel_id, log_time, message_record(channel_id, log_time, data, publish_time, sequence))

    def add_record(self, channel_id: int, log_time: int, record: bytes) -> None:
        """The hot path: a whole Message record as ``message_record`` builds it, ``log_time`` the one in it;
        a few appends, ordering and indexes are built per chunk (see add_message for a late message)."""
        if log_time >= self._now:
            self._now = log_time
        elif log_time < self._floor:
            sequence, _, publish_time = _TIMES_AT.unpack_from(record, 11)
            self.add_message(channel_id, log_time, record[MESSAGE_HEADER_SIZE:], publish_time, sequence)
            return
        elif self._now - log_time > self._lag:
            self._lag = min(self._now - log_time, self._max_lag)
        self._append(channel_id, log_time, record)

    def add_records(self, log_time: int, records: list[bytes]) -> None:
        """Whole Message records of one ``log_time`` (a step's topics, on registered channels): the file is
        what ``add_record`` of each in turn writes, with the ordering and size checks done once for the step
        (record by record where one is late or the chunk fills)."""
        if not self._add_batch(log_time, log_time, records):
            self._add_each([log_time] * len(records), records)

    def add_series(self, log_times: list[int], records: list[bytes]) -> None:
        """Whole Message records at ``log_times`` none later than the latest time added (a buffered batch of
        past samples, on registered channels): the file is what ``add_record`` of each in turn writes, with the
        ordering and size checks done once (record by record where one is late or newer, or the chunk fills)."""
        newest = max(log_times)
        if newest > self._now or not self._add_batch(min(log_times), newest, records):
            self._add_each(log_times, records)

    def _add_batch(self, oldest: int, newest: int, records: list[bytes]) -> bool:
        """Records whose log times span [oldest, newest], appended at once with add_record's bookkeeping for
        the batch as a whole; False (nothing done) when one may be past the floor or the chunk would fill."""
        size = sum(map(len, records))
        if oldest < self._floor or self._chunk_bytes + size > self._limit:
            return False
        if newest >= self._now:
            self._now = newest
        if self._now - oldest > self._lag:  # the largest lateness in the batch: its oldest record's
            self._lag = min(self._now - oldest, self._max_lag)
        self._records += records
        self._chunk_bytes += size
        return True

    def _add_each(self, log_times: list[int], records: list[bytes]) -> None:
        for log_time, record in zip(log_times, records, strict=True):
            self.add_record(_CHANNEL.unpack_from(record, 9)[0], log_time, record)

    def _append(self, channel_id: int, log_time: int, record: bytes) -> None:
        if channel_id not in self._channels:
            raise ValueError(f"message on unregistered channel {channel_id}")
        self._records.append(record)
        self._chunk_bytes += len(record)
        if self._chunk_bytes > self._limit:
            self._finalize_chunk(self._now - self._lag)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        bad = [k for k, v in data.items() if not isinstance(k, str) or not isinstance(v, str)]
        if bad:
            raise TypeError(f"MCAP metadata {name!r} must map str to str; offending keys: {bad}")
        record = Metadata(name=name, metadata=dict(data))
        builder = RecordBuilder()
        record.write(builder)
        raw = builder.end()
        offset = self._pos
        self._write(raw)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(raw), name=name))
        self._metadata_count += 1

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int = 0, create_time: int = 0) -> None:
        record = Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data)
        builder = RecordBuilder()
        record.write(builder)
        raw = builder.end()
        offset = self._pos
        self._write(raw)
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=offset,
                length=len(raw),
                log_time=log_time,
                create_time=create_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._attachment_count += 1

    def flush(self) -> None:
        """Write the open chunk's messages older than the reorder window, and flush the stream."""
        self._finalize_chunk(self._now - self._lag)
        self._stream.flush()

    @property
    def message_count(self) -> int:
        return self._message_count + len(self._records)

    @property
    def last_time(self) -> int:
        """Latest log_time written so far (ns)."""
        return max(self._end_time, self._now)

    def _finalize_chunk(self, cut: int | None = None) -> None:
        """Write the open chunk: its messages with log_time <= cut (all if cut is None), in log-time order.

        Messages are sorted by log time inside the chunk (ties keep arrival order), and later ones stay for
        the next chunk, so the file is in log-time order from start to end even when a source logs a
        buffered batch of past samples (the window is the largest lateness seen, up to ``max_lag``).
        """
        if not self._records:
            return  # schemas/channels registered but no message yet stay for the next chunk
        records = self._records
        joined, times, chans, sizes = _record_columns(records)
        ordered = bool(np.all(times[1:] >= times[:-1])) if times.size > 1 else True
        order = None if ordered else np.argsort(times, kind="stable")
        sorted_times = times if order is None else times[order]
        n_all = times.size
        k = n_all if cut is None else int(np.searchsorted(sorted_times, np.uint64(max(cut, 0)), side="right"))
        if k == 0:
            return
        if order is None and k == n_all:
            emit = None
            body = joined
        else:
            emit = np.arange(k) if order is None else order[:k]
            body = b"".join(_pick(records, emit))
        e_times = sorted_times[:k]
        e_chans = chans if emit is None else chans[emit]
        rec_sizes = sizes if emit is None else sizes[emit]
        head = b"".join(self._parts)
        offsets = len(head) + np.concatenate([[0], np.cumsum(rec_sizes[:-1])])
        raw = head + body
        start, end = int(e_times[0]), int(e_times[-1])
        by_channel = np.argsort(e_chans, kind="stable")
        channel_sorted = e_chans[by_channel]
        cids, firsts, counts = np.unique(channel_sorted, return_index=True, return_counts=True)
        entries: dict[int, bytes] = {}
        for cid, a, c in zip(cids.tolist(), firsts.tolist(), counts.tolist(), strict=True):
            sel = by_channel[a : a + c]
            entries[cid] = np.column_stack([e_times[sel], offsets[sel].astype(np.uint64)]).astype("<u8").tobytes()
            self._channel_counts[cid] += c
        if self._zstd is not None:
            compressed = self._zstd.compress(raw)
        elif self._compression == "lz4":
            compressed = lz4.frame.compress(raw)
        else:
            compressed = raw
        chunk = Chunk(
            compression=self._compression,
            data=compressed,
            message_start_time=start,
            message_end_time=end,
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        chunk_offset = self._pos
        builder = RecordBuilder()
        chunk.write(builder)
        chunk_raw = builder.end()
        self._write(chunk_raw)
        index_start = self._pos
        index_offsets: dict[int, int] = {}
        index_pieces: list[bytes] = []
        cursor = index_start
        for cid in sorted(entries):
            flat = entries[cid]
            content = struct.pack("<HI", cid, len(flat)) + flat
            record = struct.pack("<BQ", Opcode.MESSAGE_INDEX, len(content)) + content
            index_offsets[cid] = cursor
            cursor += len(record)
            index_pieces.append(record)
        self._write(b"".join(index_pieces))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_offset,
                chunk_length=len(chunk_raw),
                message_index_offsets=index_offsets,
                message_index_length=cursor - index_start,
                compression=self._compression,
                compressed_size=len(compressed),
                uncompressed_size=len(raw),
            )
        )
        if self._start_time is None or start < self._start_time:
            self._start_time = start
        self._end_time = max(self._end_time, end)
        self._floor = max(self._floor, end)
        self._message_count += k
        self._stream.flush()
        self._parts = []
        if k == n_all:
            self._reset_messages()
        else:  # the messages inside the reorder window start the next chunk
            keep = order[k:] if order is not None else np.arange(k, n_all)
            self._records = list(_pick(records, keep))
            self._chunk_bytes = int(sizes[keep].sum())
        self._limit = self._chunk_size + self._chunk_bytes

    def finish(self) -> None:
        """Write the last chunk, DataEnd, the summary section and the footer. Idempotent."""
        if self._finished:
            return
        if self._parts and not self._records:
            # schemas or channels registered after the last message: they must still be in the data section
            self._write(b"".join(self._parts))
            self._reset_chunk()
        self._finalize_chunk()
        if self.clamped:
            self.add_metadata("spgc.writer", {"clamped_log_times": str(self.clamped)})
        self._finished = True
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._pos
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records) -> None:
            start = builder.count
            for record in records:
                record.write(builder)
            if builder.count > start:
                offsets.append(
                    SummaryOffset(
                        group_opcode=opcode,
                        group_start=summary_start + start,
                        group_length=builder.count - start,
                    )
                )

        stats = Statistics(
            message_count=self._message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=self._attachment_count,
            metadata_count=self._metadata_count,
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_time or 0,
            message_end_time=self._end_time,
            channel_message_counts=dict(self._channel_counts),
        )
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc)
        self._write(summary)
        self._write_record(
            Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)
        )
        self._write(MAGIC)
        self._stream.flush()
