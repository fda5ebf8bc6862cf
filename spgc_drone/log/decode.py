"""Decode one channel's protobuf payloads into numpy columns.

Fast path: when all messages of a channel share one byte layout (our recorder always writes every field,
so the signal topics do), the layout is read from the first message and the whole channel decodes as
numpy views: no per-message Python. Otherwise every message is parsed with the protobuf class built from
the schema stored in the file, and flattened ("pose.position.x").
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2
from google.protobuf.descriptor import FieldDescriptor
from google.protobuf.descriptor_pool import DescriptorPool
from google.protobuf.message_factory import GetMessageClass

_FIXED64 = {
    FieldDescriptor.TYPE_DOUBLE: "<f8",
    FieldDescriptor.TYPE_SFIXED64: "<i8",
    FieldDescriptor.TYPE_FIXED64: "<u8",
}
_FIXED32 = {
    FieldDescriptor.TYPE_FLOAT: "<f4",
    FieldDescriptor.TYPE_SFIXED32: "<i4",
    FieldDescriptor.TYPE_FIXED32: "<u4",
}


def message_class(schema_name: str, schema_data: bytes) -> Any:
    """The protobuf class of ``schema_name`` from a FileDescriptorSet (own pool: no global clashes)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
    pool = DescriptorPool()
    by_name = {fd.name: fd for fd in fds.file}
    dup = [n for n, c in Counter(fd.name for fd in fds.file).items() if c > 1]
    if dup:
        raise ValueError(f"schema {schema_name}: FileDescriptorSet repeats {dup}")

    def add(fd: descriptor_pb2.FileDescriptorProto) -> None:
        for dep in fd.dependency:
            if dep in by_name:
                add(by_name.pop(dep))
        pool.Add(fd)

    while by_name:
        add(by_name.popitem()[1])
    return GetMessageClass(pool.FindMessageTypeByName(schema_name))


def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        b = buf[pos]
        pos += 1
        value |= (b & 0x7F) << shift
        if b < 0x80:
            return value, pos
        shift += 7


def wire_layout(msg: bytes) -> list[tuple[int, int, int, int]] | None:
    """[(field number, wire type, value start, value end)] of a serialized message; None if malformed."""
    out = []
    pos = 0
    try:
        while pos < len(msg):
            key, pos = _varint(msg, pos)
            number, wire = key >> 3, key & 7
            if wire == 0:
                _, end = _varint(msg, pos)
            elif wire == 1:
                end = pos + 8
            elif wire == 2:
                n, pos = _varint(msg, pos)
                end = pos + n
            elif wire == 5:
                end = pos + 4
            else:
                return None
            if end > len(msg):
                return None
            out.append((number, wire, pos, end))
            pos = end
    except IndexError:
        return None
    return out


def _shared_layout(rows: np.ndarray) -> list[tuple[int, int, int, int]] | None:
    """The first row's wire layout if every row shares its structure bytes (tags and lengths); else None."""
    n, length = rows.shape
    layout = wire_layout(rows[0].tobytes())
    if layout is None:
        return None
    numbers = [entry[0] for entry in layout]
    if len(set(numbers)) != len(numbers):
        return None
    structure = np.ones(length, dtype=bool)
    for _, _, a, b in layout:
        structure[a:b] = False
    cols = np.flatnonzero(structure)
    if cols.size and not np.array_equal(rows[:, cols], np.broadcast_to(rows[0, cols], (n, cols.size))):
        return None
    return layout


_TEXT = "text"  # a string or bytes field: decoded row by row


def _field_format(fd: Any, wire: int, width: int) -> Any:
    """numpy format of one field's bytes in the shared layout, _TEXT for strings and bytes, None if unknown."""
    repeated = fd.is_repeated
    if fd.type in _FIXED64 and (wire == 1 or (repeated and wire == 2)) and width % 8 == 0:
        return (_FIXED64[fd.type], (width // 8,)) if repeated else _FIXED64[fd.type]
    if fd.type in _FIXED32 and (wire == 5 or (repeated and wire == 2)) and width % 4 == 0:
        return (_FIXED32[fd.type], (width // 4,)) if repeated else _FIXED32[fd.type]
    if fd.type == FieldDescriptor.TYPE_BOOL and (wire == 0 or (repeated and wire == 2)):
        if not repeated and width != 1:
            return None
        return ("?", (width,)) if repeated else "?"
    if fd.type in (FieldDescriptor.TYPE_STRING, FieldDescriptor.TYPE_BYTES) and wire == 2:
        return _TEXT
    return None


def _defaults(descriptor: Any, out: dict[str, np.ndarray], n: int) -> bool:
    """proto3 leaves defaults out: a field absent from the shared layout is its default everywhere. False
    if such a field has no numpy default."""
    for fd in descriptor.fields:
        if fd.name in out or fd.type == FieldDescriptor.TYPE_MESSAGE:
            continue
        if fd.is_repeated:
            out[fd.name] = np.zeros((n, 0))
        elif fd.type == FieldDescriptor.TYPE_BOOL:
            out[fd.name] = np.zeros(n, dtype=bool)
        elif fd.type in _FIXED64 or fd.type in _FIXED32:
            out[fd.name] = np.zeros(n, dtype=np.dtype(_FIXED64.get(fd.type) or _FIXED32[fd.type]))
        else:
            return False
    return True


def decode_fixed(descriptor: Any, rows: np.ndarray) -> dict[str, np.ndarray] | None:
    """Decode an (N, L) uint8 array of same-length payloads; None if they do not share one layout."""
    n, length = rows.shape
    layout = _shared_layout(rows) if n else None
    if layout is None:
        return None
    out: dict[str, np.ndarray] = {}
    by_number = descriptor.fields_by_number
    names, formats, offsets = [], [], []
    for number, wire, a, b in layout:
        fd = by_number.get(number)
        fmt = None if fd is None else _field_format(fd, wire, b - a)
        if fmt is None:
            return None
        if fmt is _TEXT:
            raw = [r.tobytes() for r in rows[:, a:b]]
            is_str = fd.type == FieldDescriptor.TYPE_STRING
            out[fd.name] = np.array([x.decode() for x in raw] if is_str else raw, dtype=object)
            continue
        names.append(fd.name)
        formats.append(fmt)
        offsets.append(a)
    if names:
        # one structured view over the rows: every numeric field is a (strided) view, no copies
        view = (
            np.ascontiguousarray(rows)
            .view(np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": length}))
            .reshape(n)
        )
        for name, offset in zip(names, offsets, strict=True):
            col = view[name]
            if col.dtype == np.bool_ and np.any(rows[:, offset] > 1):
                col = col != 0
            out[name] = col
    return out if _defaults(descriptor, out, n) else None


def flatten(msg: Any, prefix: str = "", epoch_ns: int = 0) -> dict[str, Any]:
    """A protobuf message as {dotted path: scalar or list}; Timestamps become float seconds since
    ``epoch_ns`` (the log's epoch: sim seconds), Durations float seconds."""
    out: dict[str, Any] = {}
    for fd in msg.DESCRIPTOR.fields:
        value = getattr(msg, fd.name)
        key = prefix + fd.name
        if fd.type == FieldDescriptor.TYPE_MESSAGE:
            if fd.is_repeated:
                continue  # lists of messages (scene entities, transforms) are not series
            if fd.message_type.full_name == "google.protobuf.Timestamp":
                out[key] = (value.seconds * 1_000_000_000 + value.nanos - epoch_ns) / 1e9
            elif fd.message_type.full_name == "google.protobuf.Duration":
                out[key] = value.seconds + value.nanos * 1e-9
            else:
                out.update(flatten(value, key + ".", epoch_ns))
        elif fd.is_repeated:
            out[key] = list(value)
        else:
            out[key] = value
    return out


def decode_each(cls: Any, payloads: list[bytes], epoch_ns: int = 0) -> dict[str, np.ndarray]:
    rows = []
    for p in payloads:
        m = cls()
        m.ParseFromString(p)
        rows.append(flatten(m, epoch_ns=epoch_ns))
    if not rows:
        return {}
    out = {}
    for key in rows[0]:
        values = [r[key] for r in rows]
        try:
            out[key] = np.asarray(values)
        except ValueError:  # ragged repeated fields
            out[key] = np.array(values, dtype=object)
    return out

