"""The vehicle pose's two Foxglove messages (PoseInFrame on /vehicle/pose, FrameTransforms on /tf) in protobuf
wire format, written directly: building and serialising their eight protobuf objects cost about 25 us a pose.

The bytes are the protobuf library's (proto3: fields in number order, a double left out when its bits are all
zero, so -0.0 is written and 0.0 is not; sub-messages always written): tests compare them with
``SerializeToString`` over random values, and the recorder checks a few at its first pose, so an installed
protobuf that encodes otherwise makes it use the library instead.
"""

from __future__ import annotations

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


def vector3(x: float, y: float, z: float) -> bytes:
    return _double(b"\x09", x) + _double(b"\x11", y) + _double(b"\x19", z)


def quaternion(x: float, y: float, z: float, w: float) -> bytes:
    return _double(b"\x09", x) + _double(b"\x11", y) + _double(b"\x19", z) + _double(b"\x21", w)


def frame_transform(stamp: bytes, parent: str, child: str, translation: bytes, rotation: bytes) -> bytes:
    """foxglove.FrameTransform from its parts' bytes (a Timestamp, a Vector3, a Quaternion)."""
    return (_field(b"\x0a", stamp) + _string(b"\x12", parent) + _string(b"\x1a", child)
            + _field(b"\x22", translation) + _field(b"\x2a", rotation))


_MAP_ROTATION = quaternion(_SQRT_HALF, _SQRT_HALF, 0.0, 0.0)  # map (ENU) <- world (NED), as Recorder._map_transform
_NO_TRANSLATION = vector3(0.0, 0.0, 0.0)


def pose_messages(ns: int, world: str, body: str, map_frame: str, position: tuple[float, float, float],
                  orientation: tuple[float, float, float, float]) -> tuple[bytes, bytes]:
    """(PoseInFrame, FrameTransforms) of Recorder.pose: the pose in ``world`` stamped ns, and the map -> world
    and world -> body transforms. ``orientation`` is (x, y, z, w)."""
    stamp = timestamp(ns)
    translation = vector3(*position)
    rotation = quaternion(*orientation)
    pose = _field(b"\x0a", translation) + _field(b"\x12", rotation)
    pose_in_frame = _field(b"\x0a", stamp) + _string(b"\x12", world) + _field(b"\x1a", pose)
    to_map = frame_transform(stamp, map_frame, world, _NO_TRANSLATION, _MAP_ROTATION)
    to_body = frame_transform(stamp, world, body, translation, rotation)
    return pose_in_frame, _field(b"\x0a", to_map) + _field(b"\x0a", to_body)
