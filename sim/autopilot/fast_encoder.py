"""The per-step telemetry mix packed straight into one preallocated datagram buffer.

Every physics step in lockstep sends the same few frames: HIGHRES_IMU, ODOMETRY, the ground-truth ODOMETRY
(compid 25, when due) and ACTUATOR_OUTPUT_STATUS last, closing the step. Building them through message objects
or byte concatenation costs more than the physics. Here each frame is one ``struct.pack_into`` of header and
payload into a buffer allocated once, the payload trimmed of trailing zeros as MAVLink 2 requires, and its
checksum computed by fastcrc over a view of the buffer. The step's other frames (heartbeat, status text, ...)
are copied in front, so the whole step leaves in one datagram, as PX4 batches a step's messages.

The bytes are exactly those of ``Transport.pack_fields`` with the same field values and sequence numbers (a
test compares them frame by frame); signing, which needs its own per-frame timestamps, keeps that slower path.
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING

from sim.autopilot.transport import FastSpec, mavlink

try:
    from fastcrc.crc16 import mcrf4xx as _crc
except ImportError:  # pragma: no cover - fastcrc is a dependency; keep the encoder usable without it
    from sim.autopilot.transport import x25 as _x25

    def _crc(data) -> int:
        return _x25(bytes(data))


if TYPE_CHECKING:
    from sim.autopilot.core import Autopilot
    from sim.autopilot.transport import Transport

M = mavlink
_HEADER_FMT = "BBBBBBBHB"
_HEADER_LEN = 10
_PREFIX_ROOM = 1 << 16  # the step's other frames go in front of the fast ones; more than this: slow path
_FAST_ROOM = 2048


class _Frame:
    """One message type from one component: header and leading fields by one Struct, constant fields copied."""

    __slots__ = ("compid", "const", "crc_extra", "enc", "msgid_hi", "msgid_lo", "packer", "tail")

    def __init__(self, spec: FastSpec, enc: mavlink.MAVLink, compid: int, n_values: int,
                 constants: tuple = ()) -> None:
        lead, rest = _split(spec.fmt.format.lstrip("<=!@>"), n_values)
        self.packer = struct.Struct("<" + _HEADER_FMT + lead)
        # Fields after the leading ones never change (covariances, frame ids); without constants they are all
        # zero and would be trimmed off the wire anyway, so they are not written at all.
        self.const = struct.pack("<" + rest, *constants) if constants else b""
        self.tail = self.packer.size - _HEADER_LEN + len(self.const)  # payload bytes written
        self.crc_extra = spec.crc_extra
        self.enc = enc  # the transport's encoder for this component: its sequence number is shared
        self.compid = compid
        self.msgid_lo = spec.msgid & 0xFFFF
        self.msgid_hi = spec.msgid >> 16


def _split(fmt: str, n_values: int) -> tuple[str, str]:
    """(format of the first n_values values, format of the rest) of a struct format ('21f' counts 21)."""
    items, count = [], ""
    for ch in fmt:
        if ch.isdigit():
            count += ch
        else:
            items.extend([ch] * (int(count) if count else 1))
            count = ""
    return "".join(items[:n_values]), "".join(items[n_values:])


class FastTelemetry:
    """Packs one step's fast frames into ``buf``; ``datagram(prefix)`` is the step's whole datagram (a view)."""

    def __init__(self, transport: Transport, sysid: int, truth_compid: int) -> None:
        from sim.autopilot import telemetry as tm

        self.transport = transport
        self.sysid = sysid
        self.buf = bytearray(_PREFIX_ROOM + _FAST_ROOM)
        self.view = memoryview(self.buf)
        own, truth = transport.encoder(transport.compid), transport.encoder(truth_compid)
        self._imu = _Frame(tm.HIGHRES_IMU, own, transport.compid, 16)
        frames = (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_FRD, 0)
        odom_const = (*tm._NAN_COV, *tm._NAN_COV, *frames)
        self._odom = _Frame(tm.ODOMETRY, own, transport.compid, 14,
                            (*odom_const, M.MAV_ESTIMATOR_TYPE_AUTOPILOT, 100))
        self._truth = _Frame(tm.ODOMETRY, truth, truth_compid, 14, (*odom_const, M.MAV_ESTIMATOR_TYPE_MOCAP, 100))
        self._aos = _Frame(tm.ACTUATOR_OUTPUT_STATUS, own, transport.compid, 6)
        self._mag = tm.MAG_NED_T
        self._n = _PREFIX_ROOM

    def begin(self) -> None:
        self._n = _PREFIX_ROOM

    @property
    def pending(self) -> bool:
        return self._n > _PREFIX_ROOM

    def _put(self, fr: _Frame, values: tuple) -> None:
        buf, off = self.buf, self._n
        enc = fr.enc
        fr.packer.pack_into(buf, off, 0xFD, 0, 0, 0, enc.seq, self.sysid, fr.compid, fr.msgid_lo, fr.msgid_hi,
                            *values)
        n = fr.tail
        p = off + _HEADER_LEN
        if fr.const:
            buf[p + n - len(fr.const):p + n] = fr.const
        # MAVLink 2: trailing zero bytes of the payload are not sent (at least one byte is).
        while n > 1 and buf[p + n - 1] == 0:
            n -= 1
        buf[off + 1] = n
        end = p + n
        buf[end] = fr.crc_extra  # the checksum covers the type's crc_extra byte, where the checksum then goes
        crc = _crc(self.view[off + 1:end + 1])
        buf[end] = crc & 0xFF
        buf[end + 1] = crc >> 8
        enc.seq = (enc.seq + 1) & 0xFF
        self._n = end + 2

    def highres_imu(self, ap: Autopilot, t_us: int) -> None:
        """As telemetry.highres_imu_fields, on plain floats."""
        m = ap.meas
        f = m.floats
        if f is not None:  # p, v, q, gyro, accel, rotor speeds as floats (sim.physics.sensors.Measurement)
            pz, w, x, y, z, accel, gyro = f[2], f[6], f[7], f[8], f[9], f[13:16], f[10:13]
        else:
            pz, (w, x, y, z), accel, gyro = float(m.p[2]), m.q.tolist(), m.accel.tolist(), m.gyro.tolist()
        mag = _to_body(w, x, y, z, *self._mag)
        alt = ap.config.origin.alt_m - pz
        pressure = 1013.25 * (1 - 2.25577e-5 * alt) ** 5.25588
        self._put(self._imu, (t_us, *accel, *gyro, *mag, pressure, 0.0, alt, 25.0, 0x1FFF, 0))

    def odometry(self, ap: Autopilot, t_us: int, truth: bool = False) -> None:
        """As telemetry.odometry_fields: position NED, q, velocity and rates in body FRD."""
        if truth:
            # The true state as the plant keeps it, a tuple of floats (p, v, q, w, ...): what Quadrotor.state
            # copies into arrays, without the copies.
            x, y, z, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz = ap.quad._s[:13]
            self._put(self._truth, (t_us, x, y, z, qw, qx, qy, qz, *_to_body(qw, qx, qy, qz, vn, ve, vd), wx, wy, wz))
            return
        m = ap.meas
        f = m.floats
        if f is not None:
            px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = f[:13]
        else:
            (px, py, pz), (vx, vy, vz), (qw, qx, qy, qz), (wx, wy, wz) = (m.p.tolist(), m.v.tolist(), m.q.tolist(),
                                                                          m.gyro.tolist())
        self._put(self._odom, (t_us, px, py, pz, qw, qx, qy, qz, *_to_body(qw, qx, qy, qz, vx, vy, vz), wx, wy, wz))

    def actuator_output_status(self, ap: Autopilot, t_us: int) -> None:
        """As telemetry.actuator_output_status_fields: the four rotor speeds (the 28 zeros are trimmed)."""
        f = ap.meas.floats
        self._put(self._aos, (t_us, 0b1111, *(f[16:20] if f is not None else ap.meas.rotor_speed.tolist())))

    def datagram(self, prefix: bytes) -> memoryview:
        """The step's datagram: ``prefix`` (the step's other frames, in order) then the fast frames."""
        start = _PREFIX_ROOM - len(prefix)
        if start < 0:
            raise ValueError("prefix too long for the fast buffer")
        if prefix:
            self.buf[start:_PREFIX_ROOM] = prefix
        return self.view[start:self._n]


def _to_body(w: float, x: float, y: float, z: float, a: float, b: float, c: float) -> tuple[float, float, float]:
    """R(q)^T v, the same arithmetic as telemetry._rotate_to_body (so the same bits)."""
    return (
        (1 - 2 * (y * y + z * z)) * a + 2 * (x * y + w * z) * b + 2 * (x * z - w * y) * c,
        2 * (x * y - w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z + w * x) * c,
        2 * (x * z + w * y) * a + 2 * (y * z - w * x) * b + (1 - 2 * (x * x + y * y)) * c,
    )
