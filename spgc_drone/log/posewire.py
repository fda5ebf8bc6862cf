"""The vehicle pose's two Foxglove messages (PoseInFrame on /vehicle/pose, FrameTransforms on /tf) in protobuf
wire format, written directly: building and serialising their eight protobuf objects cost about 25 us a pose.

The bytes are the protobuf library's (proto3: fields in number order, a double left out when its bits are all
zero, so -0.0 is written and 0.0 is not; sub-messages always written): tests compare them with
``SerializeToString`` over random values, and the recorder checks a few at its first pose, so an installed
protobuf that encodes otherwise makes it use the library instead.
"""

from __future__ import annotations

import functools
import math
import struct

from spgc_drone.log.schemas import varint

_PACK_D = struct.Struct("<d").pack
_ZERO = bytes(8)
_SQRT_HALF = math.sqrt(0.5)


def _double(tag: bytes, v: float) -> bytes:
    raw = _PACK_D(v)
    return b"" if raw == _ZERO else tag + raw


def _field(tag: bytes, body: bytes) -> bytes:
    return tag + varint(len(body)) + body


def _string(tag: bytes, text: str) -> bytes:
    raw = text.encode()
    return _field(tag, raw) if raw else b""


def timestamp(ns: int) -> bytes:
    """google.protobuf.Timestamp of ns (>= 0) since the epoch."""
    seconds, nanos = divmod(ns, 1_000_000_000)
    return (b"\x08" + varint(seconds) if seconds else b"") + (b"\x10" + varint(nanos) if nanos else b"")


_VECTOR3 = struct.Struct("<BdBdBd").pack  # every component written (none is zero)
_QUATERNION = struct.Struct("<BdBdBdBd").pack


def vector3(x: float, y: float, z: float) -> bytes:
    if x and y and z:  # no zero of either sign (NaN is true): one call
        return _VECTOR3(0x09, x, 0x11, y, 0x19, z)
    return _double(b"\x09", x) + _double(b"\x11", y) + _double(b"\x19", z)


def quaternion(x: float, y: float, z: float, w: float) -> bytes:
    if x and y and z and w:
        return _QUATERNION(0x09, x, 0x11, y, 0x19, z, 0x21, w)
    return _double(b"\x09", x) + _double(b"\x11", y) + _double(b"\x19", z) + _double(b"\x21", w)


_MAP_ROTATION = quaternion(_SQRT_HALF, _SQRT_HALF, 0.0, 0.0)  # map (ENU) <- world (NED), as Recorder._map_transform
_NO_TRANSLATION = vector3(0.0, 0.0, 0.0)


@functools.cache
def _frames(world: str, body: str, map_frame: str) -> tuple[bytes, bytes, bytes]:
    """The constant parts: PoseInFrame.frame_id, the map -> world transform after its stamp, and the
    world -> body transform's frame ids."""
    to_map = (_string(b"\x12", map_frame) + _string(b"\x1a", world) + _field(b"\x22", _NO_TRANSLATION)
              + _field(b"\x2a", _MAP_ROTATION))
    return _string(b"\x12", world), to_map, _string(b"\x12", world) + _string(b"\x1a", body)


def pose_messages(ns: int, world: str, body: str, map_frame: str, position: tuple[float, float, float],
                  orientation: tuple[float, float, float, float]) -> tuple[bytes, bytes]:
    """(PoseInFrame, FrameTransforms) of Recorder.pose: the pose in ``world`` stamped ns, and the map -> world
    and world -> body transforms. ``orientation`` is (x, y, z, w)."""
    frame_id, to_map_rest, body_ids = _frames(world, body, map_frame)
    stamp = _field(b"\x0a", timestamp(ns))
    translation = vector3(*position)
    rotation = quaternion(*orientation)
    pose = _field(b"\x0a", translation) + _field(b"\x12", rotation)
    pose_in_frame = stamp + frame_id + _field(b"\x1a", pose)
    to_body = stamp + body_ids + _field(b"\x22", translation) + _field(b"\x2a", rotation)
    return pose_in_frame, _field(b"\x0a", stamp + to_map_rest) + _field(b"\x0a", to_body)
