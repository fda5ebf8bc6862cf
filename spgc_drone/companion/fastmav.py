"""A fast decoder for the few MAVLink 2 messages that arrive at 1 kHz; pymavlink decodes everything else.

pymavlink's generic parser walks every frame byte by byte in Python (about 40 us a message here); the
companion receives four such frames per 1 kHz step. This decoder checks the frame's CRC with fastcrc (the
same X.25 / MCRF4XX checksum and crc_extra byte as pymavlink) and unpacks the payload with the message's own
``struct`` layout from pymavlink's generated class, restoring MAVLink 2's trimmed trailing zeros. Signed
frames and any other message go to pymavlink unchanged, so nothing is decoded two ways.

A hot frame (HOT_FIELDS) is unpacked on arrival into one tuple of only the fields the telemetry assembler reads
(``hot_values``), by one precompiled ``struct`` that skips the rest as pad bytes: no per-field loop, no dict,
no list. Its other fields, and every field of a LOGGED_STREAMS frame, are unpacked on their first read. Frames
of a ``lazy_components`` source (the simulator's ground truth, which no command needs) are checked at once and
unpacked when first read, which the flight loop makes after its setpoint is out. An ODOMETRY's two covariance
arrays (42 of its 60 values) are unpacked only when read.
"""

from __future__ import annotations

import re
import struct

from fastcrc import crc16

from spgc_drone.companion.codec import mavlink

HOT_FIELDS: dict[type, tuple[str, ...]] = {
    mavlink.MAVLink_highres_imu_message: ("time_usec", "xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro"),
    mavlink.MAVLink_odometry_message: ("time_usec", "x", "y", "z", "q", "vx", "vy", "vz", "rollspeed", "pitchspeed",
                                       "yawspeed", "child_frame_id"),
    mavlink.MAVLink_actuator_output_status_message: ("time_usec", "actuator[:4]"),
}
"""What the telemetry assembler reads of each 1 kHz message, in wire order: a hot frame's ``hot_values`` tuple,
arrays flattened (``name[:n]``: the array's first n elements)."""
HOT_MESSAGES = tuple(HOT_FIELDS)
LOGGED_STREAMS = (
    mavlink.MAVLink_attitude_message,
    mavlink.MAVLink_attitude_quaternion_message,
    mavlink.MAVLink_global_position_int_message,
    mavlink.MAVLink_local_position_ned_message,
    mavlink.MAVLink_vfr_hud_message,
    mavlink.MAVLink_altitude_message,
    mavlink.MAVLink_sys_status_message,
    mavlink.MAVLink_gps_raw_int_message,
)
"""Streams an autopilot sends at 1-100 Hz that the companion only counts and logs (no field is read at 1 kHz):
checked here like the hot ones and unpacked only if a field is read, instead of pymavlink's byte-by-byte parse
(a quarter of the steps carry one)."""
DEFERRED_FIELDS = {mavlink.MAVLink_odometry_message: ("pose_covariance", "velocity_covariance")}
"""Array fields a frame unpacks on their own first read, not with its other fields: the covariances an
autopilot fills with NaN or zeros, which cost more to unpack and hold than the rest of the message."""
_STX2 = 0xFD
_FRESH_EXPECTED_LENGTH = mavlink.MAVLink(None).expected_length
_SIGNED = 0x01
_HEADER = struct.Struct("<xBBxxBBHB")
"""A MAVLink 2 header after its start byte: length, incompat flags, (compat flags, seq skipped), system, component,
message id (low 16 bits, high 8)."""
_HOT_NAME = re.compile(r"([a-z_][a-z0-9_]*)(?:\[:(\d+)\])?$")


class FastMessage:
    """The attributes and the few methods of a pymavlink message that the companion uses.

    One subclass per message type (``_Spec.cls``) carries its ``_type`` and ``_spec``, so a frame sets only what
    differs, and one property per field, unpacked from the raw frame on the first read of any field: the 1 kHz
    reader reads the hot tuple instead (``hot_values``). No ``__getattr__``: a class with one loses the
    interpreter's fast attribute and method reads, which every frame's handling makes."""

    __slots__ = ("_fields", "_raw", "_src_component", "_src_system", "_values")
    _type: str
    _spec: _Spec

    def get_type(self) -> str:
        return self._type

    def get_srcSystem(self) -> int:
        return self._src_system

    def get_srcComponent(self) -> int:
        return self._src_component

    def get_msgbuf(self) -> bytes:
        return self._raw

    def _unpacked(self) -> dict:
        """Every field but the deferred arrays, unpacked on the first read of one."""
        fields = self._fields
        if fields is None:
            fields = self._fields = self._spec.build(self._raw)
        return fields


def _field(name: str) -> property:
    return property(lambda msg: msg._unpacked()[name], doc=f"The frame's {name}.")


def _deferred_field(name: str, unpack) -> property:
    def get(msg: FastMessage):
        fields = msg._unpacked()
        value = fields.get(name)
        if value is None:
            value = fields[name] = unpack(msg._raw)
        return value

    return property(get, doc=f"The frame's {name}, unpacked on its own first read.")


def hot_values(msg) -> tuple:
    """The HOT_FIELDS tuple of a hot message, however it came: unpacked on arrival, left for its first read (a
    lazy component's frame), or a pymavlink message (a signed frame, a mavutil link)."""
    values = getattr(msg, "_values", None)
    if values is None:
        if isinstance(msg, FastMessage):
            values = msg._values = msg._spec.hot_of_payload(msg._raw[10:-2])
        else:
            values = _HOT_READERS[msg.get_type()](msg)
    return values


def keep(msgs, out: list, system: int | None, stats) -> None:
    """The link's rule for received messages: ``system``'s are kept in ``out`` and counted in ``stats``
    (LinkStats) by type; a refused frame (None, pymavlink's BAD_DATA) is counted as bad, another system's as
    other. With ``system`` and ``stats`` None, every message is kept as it is (FastDecoder.decode)."""
    if stats is None:
        out.extend(msgs)
        return
    by_type = stats.by_type
    for msg in msgs:
        if msg is None:
            stats.bad_frames += 1
            continue
        name = msg.get_type()
        if name == "BAD_DATA":
            stats.bad_frames += 1
            continue
        if msg.get_srcSystem() != system:
            stats.other_system += 1
            continue
        by_type[name] = by_type.get(name, 0) + 1
        stats.received += 1
        out.append(msg)


def _hot_take(msgname: str, names: list[str], wanted: tuple[str, ...]) -> dict[str, int | None]:
    """Hot fields (HOT_FIELDS' entries) of a message whose fields in wire order are ``names``, parsed: field
    name -> how many of an array's first elements (None: the whole field), in wire order."""
    take: dict[str, int | None] = {}
    for entry in wanted:
        m = _HOT_NAME.match(entry)
        if m is None:
            raise ValueError(f"{msgname}: bad hot field {entry!r} (expected NAME or NAME[:N])")
        take[m.group(1)] = int(m.group(2)) if m.group(2) else None
    if [n for n in names if n in take] != list(take):
        raise ValueError(f"{msgname}: hot fields {wanted} are not its fields in wire order {names}")
    return take


def _hot_reader(cls: type):
    """msg -> the HOT_FIELDS tuple read from a pymavlink message's attributes (the slow path's one rule)."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    take = _hot_take(cls.msgname, list(cls.ordered_fieldnames), HOT_FIELDS[cls])
    parts = [(name, lengths[name] if count is None else count) for name, count in take.items()]

    def read(msg) -> tuple:
        out: list = []
        for name, n in parts:
            if n:
                out.extend(getattr(msg, name)[:n])
            else:
                out.append(getattr(msg, name))
        return tuple(out)

    return read


_HOT_READERS = {cls.msgname: _hot_reader(cls) for cls in HOT_FIELDS}
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")


class _Spec:
    def __init__(self, cls) -> None:
        self.name = cls.msgname
        self.crc_extra = bytes([cls.crc_extra])
        self.size = cls.unpacker.size
        self.fields: list[tuple[str, int]] = list(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        tokens = _TOKEN.findall(cls.unpacker.format.lstrip("<"))
        if len(tokens) != len(self.fields) or any(code == "s" for _, code in tokens):
            raise ValueError(f"{self.name}: its struct format {cls.unpacker.format!r} is not one number or array "
                             "per field")
        self.deferred: dict = {}
        self.build = self._compile(tokens, DEFERRED_FIELDS.get(cls, ()))  # all but the deferred arrays
        self.hot = self._hot_struct(tokens, HOT_FIELDS[cls]) if cls in HOT_FIELDS else None
        attrs = {name: _deferred_field(name, self.deferred[name]) if name in self.deferred else _field(name)
                 for name, _ in self.fields}
        self.cls = type(f"Fast_{self.name}", (FastMessage,), {"__slots__": (), "_type": self.name, "_spec": self,
                                                             **attrs})

    def _hot_struct(self, tokens: list[tuple[str, str]], wanted: tuple[str, ...]) -> struct.Struct:
        """The struct of the hot fields alone, in wire order, every other byte skipped (none after the last)."""
        take = _hot_take(self.name, [name for name, _ in self.fields], wanted)
        fmt, pad = "<", 0
        for (name, _), (repeat, code) in zip(self.fields, tokens, strict=True):
            width = struct.calcsize(f"<{repeat}{code}")
            if name not in take:
                pad += width
                continue
            n = take[name]
            token = f"{repeat}{code}" if n is None else f"{n}{code}"
            fmt += (f"{pad}x" if pad else "") + token
            pad = width - struct.calcsize("<" + token)
        return struct.Struct(fmt)

    def hot_of_payload(self, payload: bytes) -> tuple:
        """The hot tuple of a payload, MAVLink 2's trimmed trailing zeros restored."""
        hot = self.hot
        assert hot is not None
        if len(payload) < hot.size:
            payload += bytes(hot.size - len(payload))
        return hot.unpack_from(payload)

    def _compile(self, tokens: list[tuple[str, str]], deferred: tuple[str, ...]):
        """build(raw) -> the attribute dict of a frame: one unpack (the deferred arrays skipped as pad bytes) and
        one dict display, no per-field loop; and the deferred arrays' own unpackers (``self.deferred``)."""
        items, fmt, k, offset = [], "<", 0, 0
        for (name, count), (repeat, code) in zip(self.fields, tokens, strict=True):
            if not name.isidentifier():
                raise ValueError(f"MAVLink field name {name!r} of {self.name} is not an identifier")
            token = f"{repeat}{code}"
            width = struct.calcsize("<" + token)
            if name in deferred:
                self.deferred[name] = self._array_unpacker(struct.Struct("<" + token), offset)
                fmt += f"{width}x"
            else:
                items.append(f"{name!r}: v[{k}:{k + count}]" if count else f"{name!r}: v[{k}]")
                k += count or 1
                fmt += token
            offset += width
        env: dict = {"eager": struct.Struct(fmt), "size": self.size}
        exec(  # noqa: S102 - names checked above
            "def build(raw):\n"
            "    length = raw[1]\n"
            "    if length >= size:\n"
            "        v = eager.unpack_from(raw, 10)\n"
            "    else:  # MAVLink 2 trimmed its trailing zeros\n"
            "        v = eager.unpack(raw[10:10 + length] + bytes(size - length))\n"
            f"    return {{{', '.join(items)}}}", env)
        return env["build"]

    def _array_unpacker(self, unpacker: struct.Struct, offset: int):
        size = self.size

        def unpack(raw: bytes) -> tuple:
            length = raw[1]
            if length >= size:
                return unpacker.unpack_from(raw, 10 + offset)
            return unpacker.unpack_from(raw[10:10 + length] + bytes(size - length), offset)

        return unpack


class FastDecoder:
    """Split a datagram into frames; decode the hot ones here and hand the others to ``fallback``."""

    def __init__(self, fallback: mavlink.MAVLink, lazy_components: frozenset[int] = frozenset()) -> None:
        self.fallback = fallback
        self._specs = {cls.id: _Spec(cls) for cls in (*HOT_MESSAGES, *LOGGED_STREAMS)}
        self.lazy_components = lazy_components

    def decode(self, data: bytes) -> list:
        """Every message of one datagram in order, of any source system; None for each frame refused (a bad CRC,
        noise): pymavlink's parse_buffer's view, for tests and tools."""
        out: list = []
        self.take(data, out, None, None)
        return out

    def take(self, data: bytes, out: list, system: int | None, stats) -> bool:
        """Append the messages of ``system`` in one datagram to ``out``, each counted in ``stats`` (LinkStats:
        received and by type; a refused frame as bad, another system's as other). None for both: keep every
        system's, and a None in place of each refused frame.

        The link's rule (``keep``) applied as each frame is decoded, not in a second pass over the messages. True
        when every frame was one of this decoder's and kept: the kept frames are then ``data`` itself."""
        n = len(data)
        i = 0
        whole = True
        by_type: dict = stats.by_type if stats is not None else {}
        took = 0  # this decoder's frames kept (``keep`` counts pymavlink's)
        specs, lazy_components, crc, header = self._specs, self.lazy_components, crc16.mcrf4xx, _HEADER.unpack_from
        while i < n:
            if data[i] != _STX2 or i + 12 > n:
                keep(self._slow(data[i:]), out, system, stats)
                whole = False
                break
            length, incompat, sysid, comp, msgid, msgid_hi = header(data, i)
            payload = i + 10
            crc_at = payload + length
            end = crc_at + 2
            spec = specs.get(msgid | (msgid_hi << 16))
            if spec is None or incompat & _SIGNED or end > n:
                if incompat & _SIGNED:
                    end += 13
                keep(self._slow(data[i:end]), out, system, stats)
                whole = False
                i = end
                continue
            # X.25 over the header and payload, then the message's crc_extra byte: one call over both.
            if crc(data[i + 1:crc_at] + spec.crc_extra) != data[crc_at] | (data[crc_at + 1] << 8):
                keep((None,), out, system, stats)
                whole = False
                i = end
                continue
            if sysid != system and system is not None:
                stats.other_system += 1
                whole = False
                i = end
                continue
            msg = spec.cls()
            msg._src_system, msg._src_component, msg._raw, msg._fields = sysid, comp, data[i:end], None
            hot = spec.hot
            if hot is None or comp in lazy_components:
                msg._values = None  # unpacked when first read
            elif length >= hot.size:
                msg._values = hot.unpack_from(data, payload)
            else:
                msg._values = spec.hot_of_payload(data[payload:crc_at])
            by_type[spec.name] = by_type.get(spec.name, 0) + 1
            out.append(msg)
            took += 1
            i = end
        if stats is not None:
            stats.received += took
        return whole

    def _slow(self, frame: bytes) -> list:
        parser = self.fallback
        try:
            out = parser.parse_buffer(frame) or []
        except Exception:  # a frame pymavlink cannot even delimit
            out = [None]
        if parser.buf_len() > 0:
            # A UDP datagram carries whole frames: a partial one left over is noise, not the start of the next
            # datagram. Drop it, so it cannot swallow a good frame that arrives later.
            parser.buf = bytearray()
            parser.buf_index = 0
            parser.expected_length = _FRESH_EXPECTED_LENGTH
            out.append(None)
        return out
