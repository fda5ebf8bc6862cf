"""Message schemas: Foxglove's well-known protobuf schemas and our signal topics as runtime protobuf types.

Encoding choice: protobuf for every topic. Foxglove, Lichtblick, Rerun (Foxglove schemas in protobuf only)
and PlotJuggler all decode it from the FileDescriptorSet stored in the file; the well-known schemas come
from ``foxglove-schemas-protobuf`` (maintained by Foxglove) instead of hand-copied JSON. Stdlib JSON would
cost about 9 us a message (measured 60k msg/s for the whole recorder); our signal encoder below writes the
protobuf wire format directly from numpy buffers in about 2 us for a 13-field message.

Signal topics (``/control/position`` and friends) get one message type per topic, inferred from the first
message: field 1 is ``double t`` (seconds of sim time), then one field per keyword in call order:

    float              -> double          bool            -> bool
    int                -> sfixed64        str             -> string
    float sequence     -> repeated double (packed)
    bool sequence      -> repeated bool (packed)     int sequence -> repeated sfixed64 (packed)

Every field is always written, zeros included (valid protobuf), so a topic's messages share one byte
layout and the reader decodes a whole topic with numpy views instead of per-message parsing.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2
from mcap_protobuf.schema import build_file_descriptor_set

from spgc_drone.log.container import MESSAGE_FIXED, MESSAGE_HEADER_FORMAT, message_record

SIGNAL_PACKAGE = "spgc.signals"
MAVLINK_FRAME_TYPE = "spgc.MavlinkFrame"
_F8 = np.dtype(np.float64)
_PACK_D = struct.Struct("<d").pack
_PACK_Q = struct.Struct("<q").pack


class SignalError(ValueError):
    """A signal call that does not match its topic's layout (names the topic and the field)."""


class FieldKind(Enum):
    FLOAT = "double"
    BOOL = "bool"
    INT = "sfixed64"
    STR = "string"
    FLOAT_ARRAY = "repeated double"
    BOOL_ARRAY = "repeated bool"
    INT_ARRAY = "repeated sfixed64"


_PROTO_TYPE = {
    FieldKind.FLOAT: descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
    FieldKind.BOOL: descriptor_pb2.FieldDescriptorProto.TYPE_BOOL,
    FieldKind.INT: descriptor_pb2.FieldDescriptorProto.TYPE_SFIXED64,
    FieldKind.STR: descriptor_pb2.FieldDescriptorProto.TYPE_STRING,
    FieldKind.FLOAT_ARRAY: descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
    FieldKind.BOOL_ARRAY: descriptor_pb2.FieldDescriptorProto.TYPE_BOOL,
    FieldKind.INT_ARRAY: descriptor_pb2.FieldDescriptorProto.TYPE_SFIXED64,
}
_WIRE = {
    FieldKind.FLOAT: 1,
    FieldKind.BOOL: 0,
    FieldKind.INT: 1,
    FieldKind.STR: 2,
    FieldKind.FLOAT_ARRAY: 2,
    FieldKind.BOOL_ARRAY: 2,
    FieldKind.INT_ARRAY: 2,
}
_ARRAYS = (FieldKind.FLOAT_ARRAY, FieldKind.BOOL_ARRAY, FieldKind.INT_ARRAY)
_FIXED = {FieldKind.FLOAT: ("<f8", 8), FieldKind.BOOL: ("?", 1), FieldKind.INT: ("<i8", 8)}  # numpy code, bytes


_DOUBLES: dict[int, Any] = {}


def _pack_doubles(n: int) -> Any:
    pack = _DOUBLES.get(n)
    if pack is None:
        pack = _DOUBLES[n] = struct.Struct(f"<{n}d").pack
    return pack


def _float_array_bytes(v: Any) -> bytes:
    """Little-endian doubles of a list/tuple (struct is ~3x faster than numpy for short ones) or array."""
    if v.__class__ is list or v.__class__ is tuple:
        try:
            return (_DOUBLES.get(len(v)) or _pack_doubles(len(v)))(*v)  # the cached packer: no extra call
        except struct.error:  # nested or non-numeric: let numpy say what is wrong
            pass
    return np.asarray(v, dtype=np.float64).tobytes()


class _Headers(dict):
    """tag + varint(length) by payload length, computed once per length."""

    def __init__(self, tag: bytes) -> None:
        super().__init__()
        self.tag = tag

    def __missing__(self, n: int) -> bytes:
        value = self[n] = self.tag + varint(n)
        return value


def varint(value: int) -> bytes:
    """Protobuf base-128 varint of a non-negative integer."""
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def kind_of(value: Any) -> FieldKind:
    """The protobuf field kind a Python/numpy value is stored as."""
    if isinstance(value, (bool, np.bool_)):
        return FieldKind.BOOL
    if isinstance(value, (int, np.integer)):
        return FieldKind.INT
    if isinstance(value, (float, np.floating)):
        return FieldKind.FLOAT
    if isinstance(value, str):
        return FieldKind.STR
    arr = np.asarray(value)
    if arr.dtype.kind == "b":
        return FieldKind.BOOL_ARRAY
    if arr.dtype.kind in "iu":
        return FieldKind.INT_ARRAY
    if arr.dtype.kind == "f":
        return FieldKind.FLOAT_ARRAY
    raise TypeError(f"cannot log a value of type {type(value).__name__} (dtype {arr.dtype})")


def message_name_for(topic: str) -> str:
    """'/control/position' -> 'ControlPosition' (the protobuf message name inside SIGNAL_PACKAGE)."""
    words = [w for w in re.split(r"[^0-9A-Za-z]+", topic) if w]
    if not words:
        raise SignalError(f"topic {topic!r} has no letters or digits to name its schema")
    name = "".join(w[:1].upper() + w[1:] for w in words)
    return name if name[0].isalpha() else "T" + name


@dataclass(frozen=True)
class SignalField:
    name: str
    kind: FieldKind
    number: int


class SignalLayout:
    """The message type of one signal topic and its encoder (see the module docstring)."""

    def __init__(self, topic: str, fields: tuple[SignalField, ...]) -> None:
        self.topic = topic
        self.fields = fields
        self.message_name = message_name_for(topic)
        self.full_name = f"{SIGNAL_PACKAGE}.{self.message_name}"
        self._names = frozenset(f.name for f in fields)
        # (name, kind, tag bytes, header cache by byte length) per field; tuples keep the hot loop cheap
        self._plan = tuple((f.name, f.kind, varint((f.number << 3) | _WIRE[f.kind]), {}) for f in fields)
        self.encode = self._compile()

    def record_encoder(self, channel_id: int, fields: Mapping[str, Any]) -> Callable[[int, int, float, Mapping], bytes]:
        """``record(sequence, log_time, t, fields)``: the whole MCAP Message record of one sample on
        ``channel_id`` (publish time = log time), the same bytes as ``message_record`` of ``encode``.

        Where the topic's fields are numbers, bools and float arrays, the record is one ``struct`` call with
        the header, the tags and every value, for samples whose arrays have the lengths of ``fields`` (the
        topic's first sample): a field whose first value was an array goes in as encode's bytes of it, one
        that was a list or tuple item by item. Any other sample (other lengths or types, a bad field) takes
        the general path, which encodes it or raises as ``encode`` does."""
        return self._compile_record(channel_id, fields, positional=False)

    def values_encoder(self, channel_id: int, fields: Mapping[str, Any]) -> Callable[..., bytes]:
        """``record(sequence, log_time, t, *values)``: as ``record_encoder``, the values in field order."""
        return self._compile_record(channel_id, fields, positional=True)

    def _compile_record(self, channel_id: int, first: Mapping[str, Any], positional: bool) -> Callable[..., bytes]:
        names = [name for name, _, _, _ in self._plan]
        env: dict[str, Any] = {"_nd": np.ndarray, "_f8": _F8, "_farr": _float_array_bytes, "_ch": channel_id,
                               "_enc": self.encode, "_rec": message_record, "_names": tuple(names)}
        args = ", ".join(f"v{i}" for i in range(len(names)))
        if positional:
            head = [f"def record(seq, ns, t, {args}):" if names else "def record(seq, ns, t):"]
            slow = f"_rec(_ch, ns, _enc(t, dict(zip(_names, ({args}{',' if len(names) == 1 else ''})))), ns, seq)"
        else:
            slow = "_rec(_ch, ns, _enc(t, f), ns, seq)"
            head = ["def record(seq, ns, t, f):", f"    if len(f) != {len(names)}:", f"        return {slow}"]
            if names:
                head += ["    try:", *(f"        v{i} = f[{name!r}]" for i, name in enumerate(names)),
                         "    except KeyError:", f"        return {slow}"]
        plan = self._fast_plan(first)
        if plan is None:  # strings, bool or int arrays: the general encoder
            lines = [*head, f"    return {slow}"]
        else:
            fmt, consts, checks, values, size = plan
            env["_pack"] = struct.Struct(MESSAGE_HEADER_FORMAT + fmt).pack
            env.update(consts)
            lines = [*head, "    try:"]
            lines += ["    " + line.replace("SLOW", slow) for line in checks]
            lines += [f"        return _pack(5, {MESSAGE_FIXED + size}, _ch, seq, ns, ns, 9, t, {', '.join(values)})",
                      "    except Exception:",  # out of range, not a number: the general path says what
                      f"        return {slow}"]
        exec("\n".join(lines), env)  # noqa: S102 - source built above from validated identifiers only
        return env["record"]

    def columns_encoder(self, channel_id: int, first: Mapping[str, Any]) -> Callable[..., list[bytes]] | None:
        """``records(seq0, log_times, ts, *columns)``: the MCAP Message records of N samples at once, sequences
        seq0, seq0 + 1, ..., each the bytes ``values_encoder``'s record of its row gives (publish time = log
        time), built as one numpy structured array. Columns in field order: (N,) for a number or a bool, (N, n)
        for a float array of the first sample's length n. None where a field has no fixed size (strings, int or
        bool arrays); a ValueError for columns of other shapes."""
        fields: list[tuple] = [("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("seq", "<u4"),
                               ("log_time", "<u8"), ("publish_time", "<u8"), ("t_tag", "u1"), ("t", "<f8")]
        headers: dict[str, np.ndarray] = {}
        size = 9  # the payload: t's tag and value, then each field's tag (and length) and value
        for i, (name, kind, tag, _) in enumerate(self._plan):
            if kind is FieldKind.FLOAT_ARRAY:
                n = int(np.asarray(first[name]).size)
                header, value, width = tag + varint(8 * n), ("<f8", (n,)), 8 * n
            elif kind in _FIXED:
                header, (code, width) = tag, _FIXED[kind]
                value = (code,)
            else:
                return None
            headers[f"h{i}"] = np.frombuffer(header, dtype=np.uint8)
            fields += [(f"h{i}", "u1", (len(header),)), (f"v{i}", *value)]
            size += len(header) + width
        dtype = np.dtype(fields)  # packed, as struct's "<": no alignment padding
        width = dtype.itemsize
        length = MESSAGE_FIXED + size

        def records(seq0: int, log_times: np.ndarray, ts: np.ndarray, *columns: np.ndarray) -> list[bytes]:
            n = len(ts)
            if seq0 < 0 or seq0 + n > 1 << 32 or len(columns) != len(headers):
                raise ValueError(f"{self.topic}: {len(columns)} columns for {len(headers)} fields, or sequence "
                                 f"{seq0}..{seq0 + n} out of range")
            arr = np.empty(n, dtype=dtype)
            arr["op"], arr["length"], arr["channel"], arr["t_tag"] = 5, length, channel_id, 9
            arr["seq"] = np.arange(seq0, seq0 + n)
            arr["log_time"] = arr["publish_time"] = log_times
            arr["t"] = ts
            for i, column in enumerate(columns):
                arr[f"h{i}"] = headers[f"h{i}"]
                arr[f"v{i}"] = column
            blob = arr.tobytes()
            return [blob[k:k + width] for k in range(0, n * width, width)]

        return records

    def _fast_plan(self, first: Mapping[str, Any]) -> tuple[str, dict[str, bytes], list[str], list[str], int] | None:
        """(struct format after the header, tag constants, per-sample checks, pack arguments, payload size)
        for the lengths of ``first``'s arrays; None if a field has no fixed-size struct code."""
        fmt, consts, checks, values, size = "Bd", {}, [], [], 9
        for i, (name, kind, tag, _) in enumerate(self._plan):
            v = f"v{i}"
            if kind is FieldKind.FLOAT_ARRAY:
                n = int(np.asarray(first[name]).size)
                header = tag + varint(8 * n)
                consts[f"_h{i}"] = header
                values.append(f"_h{i}")
                size += len(header) + 8 * n
                if first[name].__class__ is np.ndarray:  # the same bytes as encode's, packed as they are
                    fmt += f"{len(header)}s{8 * n}s"
                    checks += [f"    r{i} = {v}.tobytes() if {v}.__class__ is _nd and {v}.dtype is _f8 else _farr({v})",
                               f"    if len(r{i}) != {8 * n}:",
                               "        return SLOW"]
                    values.append(f"r{i}")
                else:  # a list or tuple: its items go in the one struct call
                    fmt += f"{len(header)}s{n}d"
                    checks += [f"    if ({v}.__class__ is not list and {v}.__class__ is not tuple) or len({v}) != {n}:",
                               "        return SLOW"]
                    values.append(f"*{v}")
                continue
            code = {FieldKind.FLOAT: "d", FieldKind.BOOL: "?", FieldKind.INT: "q"}.get(kind)
            if code is None:
                return None
            fmt += f"{len(tag)}s{code}"
            consts[f"_h{i}"] = tag
            values += [f"_h{i}", f"int({v})" if kind is FieldKind.INT else v]
            size += len(tag) + (1 if kind is FieldKind.BOOL else 8)
        return fmt, consts, checks, values, size

    def _compile(self):
        """encode_reference unrolled for this topic (no per-field dispatch): about twice as fast."""
        env: dict[str, Any] = {
            "_pd": _PACK_D,
            "_pq": _PACK_Q,
            "_nd": np.ndarray,
            "_f8": _F8,
            "_farr": _float_array_bytes,
            "_np": np,
            "_mismatch": self._raise_mismatch,
        }
        lines = ["def encode(t, f):", f"    if len(f) != {len(self._plan)}:", "        _mismatch(f)", "    try:"]
        out = ["b'\\x09'", "_pd(t)"]
        for i, (name, kind, tag, _) in enumerate(self._plan):
            env[f"_t{i}"] = tag
            lines.append(f"        v{i} = f[{name!r}]")
            if kind is FieldKind.FLOAT:
                out += [f"_t{i}", f"_pd(v{i})"]
                continue
            if kind is FieldKind.BOOL:
                out += [f"_t{i}", f"(b'\\x01' if v{i} else b'\\x00')"]
                continue
            if kind is FieldKind.INT:
                out += [f"_t{i}", f"_pq(int(v{i}))"]
                continue
            if kind is FieldKind.FLOAT_ARRAY:
                lines.append(
                    f"        r{i} = v{i}.tobytes() if v{i}.__class__ is _nd and v{i}.dtype is _f8 else _farr(v{i})"
                )
            elif kind is FieldKind.BOOL_ARRAY:
                lines.append(f"        r{i} = _np.asarray(v{i}, dtype=_np.bool_).tobytes()")
            elif kind is FieldKind.INT_ARRAY:
                lines.append(f"        r{i} = _np.asarray(v{i}, dtype='<i8').tobytes()")
            else:
                lines.append(f"        r{i} = str(v{i}).encode()")
            env[f"_h{i}"] = _Headers(tag)
            out += [f"_h{i}[len(r{i})]", f"r{i}"]
        if not self._plan:
            lines.append("        pass")  # a topic of t alone
        lines += ["    except KeyError:", "        _mismatch(f)", f"    return b''.join(({', '.join(out)},))"]
        exec("\n".join(lines), env)  # noqa: S102 - source built above from validated identifiers only
        return env["encode"]

    @classmethod
    def infer(cls, topic: str, fields: Mapping[str, Any]) -> SignalLayout:
        if "t" in fields:
            raise SignalError(f"signal {topic!r}: 't' is the time argument, not a field")
        out = []
        for number, (name, value) in enumerate(fields.items(), start=2):
            if not name.isidentifier():
                raise SignalError(f"signal {topic!r}: field name {name!r} is not an identifier")
            try:
                kind = kind_of(value)
            except TypeError as exc:
                raise SignalError(f"signal {topic!r}, field {name!r}: {exc}") from None
            out.append(SignalField(name, kind, number))
        return cls(topic, tuple(out))

    def file_descriptor_set(self) -> bytes:
        fdp = descriptor_pb2.FileDescriptorProto(
            name=f"spgc/signals/{self.message_name}.proto", package=SIGNAL_PACKAGE, syntax="proto3"
        )
        msg = fdp.message_type.add(name=self.message_name)
        msg.field.add(
            name="t",
            number=1,
            type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
            label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
            json_name="t",
        )
        for f in self.fields:
            label = (
                descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED
                if f.kind in _ARRAYS
                else descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL
            )
            msg.field.add(name=f.name, number=f.number, type=_PROTO_TYPE[f.kind], label=label, json_name=f.name)
        fds = descriptor_pb2.FileDescriptorSet()
        fds.file.append(fdp)
        return fds.SerializeToString()

    def encode_reference(self, t: float, fields: Mapping[str, Any]) -> bytes:
        """Protobuf bytes of one message, field by field: the readable definition of the encoding.

        ``encode`` (the hot path) is the same loop unrolled for this topic's fields; tests check that both
        give the same bytes. Raises SignalError naming the field on a mismatch.
        """
        if len(fields) != len(self._plan) or not self._names.issuperset(fields):
            self._raise_mismatch(fields)
        parts = [b"\x09", _PACK_D(t)]
        ap = parts.append
        for name, kind, tag, cache in self._plan:
            v = fields[name]
            if kind is FieldKind.FLOAT_ARRAY:
                raw = _float_array_bytes(v)
            elif kind is FieldKind.FLOAT:
                ap(tag)
                ap(_PACK_D(v))
                continue
            elif kind is FieldKind.BOOL:
                ap(tag)
                ap(b"\x01" if v else b"\x00")
                continue
            elif kind is FieldKind.BOOL_ARRAY:
                raw = np.asarray(v, dtype=np.bool_).tobytes()
            elif kind is FieldKind.INT_ARRAY:
                raw = np.asarray(v, dtype="<i8").tobytes()
            elif kind is FieldKind.INT:
                ap(tag)
                ap(_PACK_Q(int(v)))
                continue
            else:  # STR
                raw = str(v).encode()
            n = len(raw)
            header = cache.get(n)
            if header is None:
                header = cache[n] = tag + varint(n)
            ap(header)
            ap(raw)
        return b"".join(parts)

    def _raise_mismatch(self, fields: Mapping[str, Any]) -> None:
        missing = sorted(self._names - set(fields))
        extra = sorted(set(fields) - self._names)
        raise SignalError(
            f"signal {self.topic!r}: fields are fixed by the topic's first message "
            f"({', '.join(f.name for f in self.fields)}); missing {missing}, unexpected {extra}"
        )


def foxglove_schema(message_class: Any) -> tuple[str, bytes]:
    """(schema name, FileDescriptorSet bytes) of a foxglove_schemas_protobuf message class."""
    return message_class.DESCRIPTOR.full_name, build_file_descriptor_set(message_class).SerializeToString()


def mavlink_frame_schema() -> bytes:
    """FileDescriptorSet of ``spgc.MavlinkFrame {double t = 1; bytes data = 2;}``: one raw frame."""
    fdp = descriptor_pb2.FileDescriptorProto(name="spgc/MavlinkFrame.proto", package="spgc", syntax="proto3")
    msg = fdp.message_type.add(name="MavlinkFrame")
    msg.field.add(
        name="t",
        number=1,
        type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
        label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
        json_name="t",
    )
    msg.field.add(
        name="data",
        number=2,
        type=descriptor_pb2.FieldDescriptorProto.TYPE_BYTES,
        label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
        json_name="data",
    )
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.append(fdp)
    return fds.SerializeToString()


_DATA_HEADERS = _Headers(b"\x12")
_FRAME_HEAD = struct.Struct(MESSAGE_HEADER_FORMAT + "Bd").pack  # the record's header, then MavlinkFrame.t


def encode_mavlink_frame(t: float, raw: bytes) -> bytes:
    """MavlinkFrame {t = 1; data = 2} of one frame (or a datagram's frames), in one allocation."""
    return b"".join((b"\x09", _PACK_D(t), _DATA_HEADERS[len(raw)], raw))


def mavlink_frame_record(channel_id: int, sequence: int, log_time: int, t: float, raw: bytes) -> bytes:
    """The MCAP Message record of ``encode_mavlink_frame(t, raw)`` (publish time = log time): the same bytes
    as ``message_record`` of it, with one struct call and one join."""
    header = _DATA_HEADERS[len(raw)]
    try:
        head = _FRAME_HEAD(5, MESSAGE_FIXED + 9 + len(header) + len(raw), channel_id, sequence, log_time, log_time,
                           9, t)
    except struct.error:  # out of range: the general path says which
        return message_record(channel_id, log_time, encode_mavlink_frame(t, raw), log_time, sequence)
    return b"".join((head, header, raw))
