"""A fast decoder for the few MAVLink 2 messages that arrive at 1 kHz; pymavlink decodes everything else.

pymavlink's generic parser walks every frame byte by byte in Python (about 40 us a message here); the
companion receives four such frames per 1 kHz step. This decoder checks the frame's CRC with fastcrc (the
same X.25 / MCRF4XX checksum and crc_extra byte as pymavlink) and unpacks the payload with the message's own
``struct`` format from pymavlink's generated class, restoring MAVLink 2's trimmed trailing zeros. Signed
frames and any other message go to pymavlink unchanged, so nothing is decoded two ways. Frames of a
``lazy_components`` source (the simulator's ground truth, which no command needs) and the LOGGED_STREAMS are
checked at once and unpacked on their first field read, which the flight loop makes after its setpoint is out
(the ground truth) or never (the streams). A lazy ODOMETRY's two covariance arrays (42 of its 60 values) are
unpacked only when read.
"""

from __future__ import annotations

import re
import struct

from fastcrc import crc16

from spgc_drone.companion.codec import mavlink

HOT_MESSAGES = (
    mavlink.MAVLink_highres_imu_message,
    mavlink.MAVLink_odometry_message,
    mavlink.MAVLink_actuator_output_status_message,
)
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
"""Array fields a lazy frame unpacks on their own first read, not with its other fields: the covariances an
autopilot fills with NaN or zeros, which cost more to unpack and hold than the rest of the message."""
_STX2 = 0xFD
_FRESH_EXPECTED_LENGTH = mavlink.MAVLink(None).expected_length
_SIGNED = 0x01


class FastMessage:
    """The attributes and the few methods of a pymavlink message that the companion uses."""

    __slots__ = ("_raw", "_spec", "_src_component", "_src_system", "_type", "__dict__")

    def get_type(self) -> str:
        return self._type

    def get_srcSystem(self) -> int:
        return self._src_system

    def get_srcComponent(self) -> int:
        return self._src_component

    def get_msgbuf(self) -> bytes:
        return self._raw


class LazyMessage(FastMessage):
    """A checked hot frame whose fields are unpacked when the first one is read (its deferred arrays, when they
    are). FastMessage has no ``__getattr__``: a class with one loses the interpreter's fast attribute reads,
    which the 1 kHz frames' many reads need."""

    __slots__ = ()

    def __getattr__(self, name: str):
        # Reached only for an attribute not set: a lazy frame's field before its unpack, a deferred array
        # before its first read, or a name the message lacks.
        if name.startswith("_"):
            raise AttributeError(name)
        fields = self.__dict__
        if not fields:  # a lazy frame: every field but the deferred ones at once
            fields = self.__dict__ = self._spec.build_lazy(self._raw, 0)
            if name in fields:
                return fields[name]
        unpack = self._spec.deferred.get(name)
        if unpack is None:
            raise AttributeError(name)
        value = fields[name] = unpack(self._raw)
        return value


_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")


class _Spec:
    def __init__(self, cls, lazy: bool = False) -> None:
        self.name = cls.msgname
        self.lazy = lazy  # unpacked on the first field read, whatever the source
        self.crc_extra = bytes([cls.crc_extra])
        self.unpacker = cls.unpacker
        self.size = cls.unpacker.size
        self.fields: list[tuple[str, int]] = list(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        tokens = _TOKEN.findall(cls.unpacker.format.lstrip("<"))
        if len(tokens) != len(self.fields) or any(code == "s" for _, code in tokens):
            raise ValueError(f"{self.name}: its struct format {cls.unpacker.format!r} is not one number or array "
                             "per field")
        self.deferred: dict = {}
        self.build = self._compile(tokens, ())  # every field (a frame read at once)
        self.build_lazy = self._compile(tokens, DEFERRED_FIELDS.get(cls, ()))  # all but the deferred arrays

    def _compile(self, tokens: list[tuple[str, str]], deferred: tuple[str, ...]):
        """build(data, i) -> the attribute dict of the frame at data[i:]: one unpack (the deferred arrays
        skipped as pad bytes) and one dict display, no per-field loop at 1 kHz; and the deferred arrays' own
        unpackers (``self.deferred``)."""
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
            "def build(data, i):\n"
            "    length = data[i + 1]\n"
            "    if length >= size:\n"
            "        v = eager.unpack_from(data, i + 10)\n"
            "    else:  # MAVLink 2 trimmed its trailing zeros\n"
            "        v = eager.unpack(data[i + 10:i + 10 + length] + bytes(size - length))\n"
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
        self._specs = {cls.id: _Spec(cls) for cls in HOT_MESSAGES}
        self._specs.update({cls.id: _Spec(cls, lazy=True) for cls in LOGGED_STREAMS})
        self.lazy_components = lazy_components

    def decode(self, data: bytes) -> list:
        out: list = []
        n = len(data)
        i = 0
        while i < n:
            if data[i] != _STX2 or i + 12 > n:
                out.extend(self._slow(data[i:]))
                break
            length = data[i + 1]
            incompat = data[i + 2]
            end = i + 12 + length + (13 if incompat & _SIGNED else 0)
            msgid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
            spec = self._specs.get(msgid)
            if spec is None or incompat & _SIGNED or end > n:
                out.extend(self._slow(data[i:end]))
                i = end
                continue
            crc = crc16.mcrf4xx(spec.crc_extra, crc16.mcrf4xx(data[i + 1:i + 10 + length]))
            if crc != data[i + 10 + length] | (data[i + 11 + length] << 8):
                out.append(None)
                i = end
                continue
            if spec.lazy or data[i + 6] in self.lazy_components:
                msg = LazyMessage()
            else:
                msg = FastMessage()
                msg.__dict__ = spec.build(data, i)
            msg._spec = spec
            msg._type, msg._src_system, msg._src_component = spec.name, data[i + 5], data[i + 6]
            msg._raw = data[i:end]
            out.append(msg)
            i = end
        return out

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
