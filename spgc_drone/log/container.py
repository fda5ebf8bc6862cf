"""A chunked, indexed MCAP writer with a fast message path.

Why not ``mcap.writer.Writer`` directly: its ``add_message`` builds a ``Message`` dataclass and writes it
field by field through a BytesIO (about 3.7 us a message measured here), which alone would eat the
recorder's 100k messages/s budget. This writer packs each message record with one ``struct`` call into a
list and builds the per-channel message index from plain lists; everything that is not per-message
(header, schemas, channels, chunk records, indexes, statistics, summary, footer) is serialised by the
``mcap`` package's own record classes, so the file layout is the reference implementation's. Files are
checked against ``mcap.reader`` in tests.

Crash safety: each finished chunk and its message indexes are written and the stream flushed, so a killed
process loses at most the chunk in progress; ``flush()`` closes it early (the recorder calls it about once
per simulated second).
"""

from __future__ import annotations

import struct
import zlib
from collections import OrderedDict
from typing import BinaryIO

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
MESSAGE_HEADER = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log_time, publish_time
MESSAGE_HEADER_SIZE = MESSAGE_HEADER.size  # 31 bytes; the payload follows
_MESSAGE_FIXED = 22  # record-content bytes before the payload (channel 2 + sequence 4 + two times 8)


class FastMcapWriter:
    """Write an MCAP file: zstd (or uncompressed) chunks, message/chunk/metadata/attachment indexes,
    statistics and summary offsets, as ``mcap.writer.Writer(index_types=ALL)`` does."""

    def __init__(self, stream: BinaryIO, chunk_size: int = 256 * 1024, compression: str = "zstd") -> None:
        if compression not in ("zstd", ""):
            raise ValueError(f"compression must be 'zstd' or '' (none), got {compression!r}")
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
        self._reset_chunk()

    # -- chunk state -------------------------------------------------------------------------------------
    def _reset_chunk(self) -> None:
        self._parts: list[bytes] = []  # schema and channel records of the chunk
        self._chunk_bytes = 0
        # per channel: (record pieces, flat [log_time, payload size, ...]); see _finalize_chunk
        self._lanes: dict[int, tuple[list[bytes], list[int]]] = {}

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
        self._chunk_bytes += len(data)

    # -- public API ----------------------------------------------------------------------------------------
    def start(self, profile: str = "", library: str = "spgc-drone") -> None:
        self._write(MAGIC)
        self._write_record(Header(profile=profile, library=library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        schema = Schema(id=schema_id, name=name, encoding=encoding, data=data)
        self._schemas[schema_id] = schema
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
        """The hot path: one struct pack and four list appends; times and counts are taken per chunk."""
        n = len(data)
        try:
            header = MESSAGE_HEADER.pack(5, _MESSAGE_FIXED + n, channel_id, sequence, log_time, publish_time)
        except struct.error:
            raise ValueError(
                f"message time {log_time} ns / sequence {sequence} out of range: MCAP times are "
                f"unsigned 64-bit ns, so sim time must be >= 0"
            ) from None
        lane = self._lanes.get(channel_id)
        if lane is None:
            if channel_id not in self._channels:
                raise ValueError(f"message on unregistered channel {channel_id}")
            lane = self._lanes[channel_id] = ([], [])
        lane[0].append(header)
        lane[0].append(data)
        index = lane[1]
        index.append(log_time)
        index.append(n)
        self._chunk_bytes += MESSAGE_HEADER_SIZE + n
        if self._chunk_bytes > self._chunk_size:
            self._finalize_chunk()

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
        """Close the chunk in progress (if it holds messages) and flush the stream."""
        self._finalize_chunk()
        self._stream.flush()

    @property
    def message_count(self) -> int:
        return self._message_count + sum(len(index) // 2 for _, index in self._lanes.values())

    @property
    def last_time(self) -> int:
        """Latest log_time written so far (ns)."""
        pending = [max(index[0::2]) for _, index in self._lanes.values() if index]
        return max([self._end_time, *pending])

    def _finalize_chunk(self) -> None:
        if not self._lanes:
            return  # schemas/channels registered but no message yet stay for the next chunk
        # Messages are grouped by channel inside the chunk (MCAP does not require time order inside a
        # chunk; readers merge by log_time through the message indexes). A channel's records are then
        # contiguous and, for fixed-layout topics, equally spaced: the reader decodes them as one numpy view,
        # and zstd compresses alike records better.
        order = sorted(self._lanes)
        pieces_raw = list(self._parts)
        cursor_raw = sum(len(p) for p in pieces_raw)
        entries: dict[int, bytes] = {}
        start, end, count = None, 0, 0
        for channel_id in order:
            parts, index = self._lanes[channel_id]
            flat = np.asarray(index, dtype=np.int64).reshape(-1, 2)
            lo, hi = int(flat[:, 0].min()), int(flat[:, 0].max())
            start = lo if start is None else min(start, lo)
            end = max(end, hi)
            count += len(flat)
            self._channel_counts[channel_id] += len(flat)
            sizes = flat[:, 1] + MESSAGE_HEADER_SIZE
            offsets = cursor_raw + np.concatenate([[0], np.cumsum(sizes[:-1])])
            entries[channel_id] = np.column_stack([flat[:, 0], offsets]).astype("<u8").tobytes()
            cursor_raw += int(sizes.sum())
            pieces_raw.append(b"".join(parts))
        raw = b"".join(pieces_raw)
        compressed = self._zstd.compress(raw) if self._zstd is not None else raw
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
        pieces: list[bytes] = []
        cursor = index_start
        for channel_id in order:
            flat = entries[channel_id]
            content = struct.pack("<HI", channel_id, len(flat)) + flat
            record = struct.pack("<BQ", Opcode.MESSAGE_INDEX, len(content)) + content
            index_offsets[channel_id] = cursor
            cursor += len(record)
            pieces.append(record)
        self._write(b"".join(pieces))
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
        self._message_count += count
        self._stream.flush()
        self._reset_chunk()

    def finish(self) -> None:
        """Write the last chunk, DataEnd, the summary section and the footer. Idempotent."""
        if self._finished:
            return
        if self._parts and not self._lanes:
            # schemas or channels registered after the last message: they must still be in the data section
            self._write(b"".join(self._parts))
            self._reset_chunk()
        self._finalize_chunk()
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
