"""A fast decoder for the setpoints that arrive every lockstep step; pymavlink decodes everything else.

pymavlink's ``MAVLink.decode`` re-slices the frame several times and re-derives each message's field layout on
every call. Here the layout is worked out once per message type: the CRC (with the type's crc_extra) is checked
by fastcrc over the frame itself, the payload (MAVLink 2 trims trailing zeros) is unpacked with the type's own
``struct`` format, and the result is the very pymavlink message class with the same header, so the protocol
modules see no difference (a test compares every field with pymavlink's decode). Signed frames go to pymavlink.
"""

from __future__ import annotations

import os

from fastcrc.crc16 import mcrf4xx

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402 - as sim.autopilot.transport imports it

M = mavlink
HOT = (
    M.MAVLink_set_actuator_control_target_message,
    M.MAVLink_set_attitude_target_message,
    M.MAVLink_set_position_target_local_ned_message,
)
_HEADER = M.MAVLink_header


class _Layout:
    __slots__ = ("arrays", "base", "cls", "crc_extra", "fields", "names", "scalars", "size", "unpack", "zeros")

    def __init__(self, cls: type) -> None:
        self.cls = cls
        self.names = tuple(cls.fieldnames)
        # What MAVLink_message.__init__ and the generated __init__ set besides the fields.
        self.base = {"_payload": None, "_crc": None, "_fieldnames": cls.fieldnames, "_type": cls.msgname,
                     "_signed": False, "_link_id": None, "_instances": None,
                     "_instance_field": cls.instance_field, "_instance_offset": cls.instance_offset}
        self.crc_extra = bytes((cls.crc_extra,))
        self.unpack = cls.unpacker.unpack
        self.size = cls.unpacker.size
        self.zeros = bytes(self.size)  # MAVLink 2 trims trailing zero bytes: unpack after padding them back
        # Wire order (sorted by type size) -> the constructor's order, arrays as lists, as pymavlink builds them.
        starts, k = [], 0
        for n in cls.lengths:
            starts.append(k)
            k += n
        self.fields = [(starts[w], 0 if cls.lengths[w] == 1 else cls.lengths[w]) for w in cls.orders]
        self.scalars = tuple((name, s) for name, (s, n) in zip(self.names, self.fields, strict=True) if n == 0)
        self.arrays = tuple((name, s, s + n) for name, (s, n) in zip(self.names, self.fields, strict=True) if n)
        # Every key the message will hold, in a dict of its final size: a copy per frame never grows (resizes).
        self.base = dict.fromkeys((*self.base, *self.names, "_msgbuf", "_header"), None) | self.base


LAYOUTS = {cls.id: _Layout(cls) for cls in HOT}


class BadCrc(M.MAVError):
    def __init__(self, msgid: int) -> None:
        super().__init__(f"invalid MAVLink CRC in msgID {msgid}")


def decode(frame: bytes) -> M.MAVLink_message | None:
    """The message in one unsigned MAVLink 2 frame of a hot type; None: not for this decoder (use pymavlink).

    Raises BadCrc on a checksum mismatch (counted as pymavlink's CRC errors are).
    """
    if frame[0] != 0xFD or frame[2] & M.MAVLINK_IFLAG_SIGNED:
        return None
    msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
    lay = LAYOUTS.get(msgid)
    mlen = frame[1]
    if lay is None or len(frame) != mlen + 12:
        return None
    end = 10 + mlen
    if mcrf4xx(lay.crc_extra, mcrf4xx(memoryview(frame)[1:end])) != frame[end] | (frame[end + 1] << 8):
        raise BadCrc(msgid)
    size = lay.size
    t = lay.unpack(frame[10:end] + lay.zeros[mlen:] if mlen <= size else frame[10 : 10 + size])
    m = lay.cls.__new__(lay.cls)  # the generated __init__'s work, without its per-field Python lines
    d = lay.base.copy()
    for name, s in lay.scalars:
        d[name] = t[s]
    for name, s, e in lay.arrays:
        d[name] = list(t[s:e])
    buf = d["_msgbuf"] = bytearray(frame)
    d["_payload"] = buf[6:end]
    d["_crc"] = frame[end] | (frame[end + 1] << 8)
    d["_header"] = _HEADER(msgid, frame[2], frame[3], mlen, frame[4], frame[5], frame[6])
    m.__dict__ = d
    return m
