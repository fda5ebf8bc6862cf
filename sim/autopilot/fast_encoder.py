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
_IMU_ID = M.MAVLINK_MSG_ID_HIGHRES_IMU
_ODOM_ID = M.MAVLINK_MSG_ID_ODOMETRY
_AOS_ID = M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
_IMU_CRC_EXTRA = M.MAVLink_highres_imu_message.crc_extra
_ODOM_CRC_EXTRA = M.MAVLink_odometry_message.crc_extra
_AOS_CRC_EXTRA = M.MAVLink_actuator_output_status_message.crc_extra
_ODOM_LEN = M.MAVLink_odometry_message.unpacker.size  # never trimmed: quality (100) is its last byte
_ODOM_CONST = 173  # ODOMETRY's bytes after the 14 leading values (covariances, frames, estimator, quality)
_AOS_LEN = 28  # time_usec, active, four rotor speeds: the 28 zero actuators are trimmed
# The frames of lockstep() back to back, each header + payload + (crc_extra, checksum high byte placeholder):
# HIGHRES_IMU and ODOMETRY, then the ground-truth ODOMETRY when due, then ACTUATOR_OUTPUT_STATUS.
_ODOM_FRAME = _HEADER_FMT + "Q13f" + f"{_ODOM_CONST}s" + "BB"
_PAIR = struct.Struct("<" + _HEADER_FMT + "Q13fH" + "BB" + _ODOM_FRAME)
_TRUTH = struct.Struct("<" + _ODOM_FRAME)
_AOS = struct.Struct("<" + _HEADER_FMT + "QI4f" + "BB")
_PAIR_END = _PREFIX_ROOM + _PAIR.size
_TRUTH_END = _PAIR_END + _TRUTH.size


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
        imu_end = _PREFIX_ROOM + _HEADER_LEN + 62
        # (first byte after the magic, one past crc_extra's position) of each frame lockstep() packs, without and
        # with the truth: the frames sit at fixed offsets, so these never change.
        pair = ((_PREFIX_ROOM + 1, imu_end + 1), (imu_end + 3, _PAIR_END - 1))
        self._spans = (*pair, (_PAIR_END + 1, _PAIR_END + _AOS.size - 1))
        self._spans_truth = (*pair, (_PAIR_END + 1, _TRUTH_END - 1), (_TRUTH_END + 1, _TRUTH_END + _AOS.size - 1))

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

    def lockstep(self, ap: Autopilot, t_us: int, truth: bool) -> bool:
        """HIGHRES_IMU, ODOMETRY, the ground-truth ODOMETRY (``truth``) and ACTUATOR_OUTPUT_STATUS, the lockstep
        step's usual mix, by one pack_into a frame; False (nothing packed) when the measurement has no floats (a
        failure replaced them) or something is packed already.

        The same bytes as the calls above: HIGHRES_IMU's payload is always 62 bytes on the wire (its last byte,
        id 0, is trimmed; fields_updated is 0x1FFF), ODOMETRY's always whole (quality 100 ends it), so these
        frames sit at fixed offsets; only the closing ACTUATOR_OUTPUT_STATUS can trim further (a stopped rotor
        4), and it is last. Each frame's checksum placeholder starts with the type's crc_extra byte, which
        MAVLink's checksum covers."""
        f = ap.meas.floats
        if f is None or self._n != _PREFIX_ROOM:
            return False
        px, py, pz, vx, vy, vz, w, x, y, z, wx, wy, wz, ax, ay, az, r1, r2, r3, r4 = f
        ma, mb, mc = self._mag
        alt = ap.config.origin.alt_m - pz
        pressure = 1013.25 * (1 - 2.25577e-5 * alt) ** 5.25588
        # _to_body twice (the magnetic field and the velocity), inlined: the same arithmetic, so the same bits.
        r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)
        r10, r11, r12 = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)
        r20, r21, r22 = 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)
        enc = self._imu.enc
        seq = enc.seq
        buf, view, crc = self.buf, self.view, _crc
        sysid, comp = self.sysid, self._imu.compid
        _PAIR.pack_into(
            buf, _PREFIX_ROOM,
            0xFD, 62, 0, 0, seq, sysid, comp, _IMU_ID, 0,
            t_us, ax, ay, az, wx, wy, wz,
            r00 * ma + r01 * mb + r02 * mc, r10 * ma + r11 * mb + r12 * mc, r20 * ma + r21 * mb + r22 * mc,
            pressure, 0.0, alt, 25.0, 0x1FFF, _IMU_CRC_EXTRA, 0,
            0xFD, _ODOM_LEN, 0, 0, (seq + 1) & 0xFF, sysid, comp, _ODOM_ID, 0,
            t_us, px, py, pz, w, x, y, z,
            r00 * vx + r01 * vy + r02 * vz, r10 * vx + r11 * vy + r12 * vz, r20 * vx + r21 * vy + r22 * vz,
            wx, wy, wz, self._odom.const, _ODOM_CRC_EXTRA, 0,
        )
        spans = self._spans
        off = _PAIR_END
        if truth:
            fr = self._truth
            tseq = fr.enc.seq
            tx, ty, tz, vn, ve, vd, qw, qx, qy, qz, twx, twy, twz = ap.quad._s[:13]
            _TRUTH.pack_into(buf, off, 0xFD, _ODOM_LEN, 0, 0, tseq, sysid, fr.compid, _ODOM_ID, 0,
                             t_us, tx, ty, tz, qw, qx, qy, qz, *_to_body(qw, qx, qy, qz, vn, ve, vd), twx, twy, twz,
                             fr.const, _ODOM_CRC_EXTRA, 0)
            fr.enc.seq = (tseq + 1) & 0xFF
            spans = self._spans_truth
            off = _TRUTH_END
        _AOS.pack_into(buf, off, 0xFD, _AOS_LEN, 0, 0, (seq + 2) & 0xFF, sysid, comp, _AOS_ID, 0,
                       t_us, 0b1111, r1, r2, r3, r4, _AOS_CRC_EXTRA, 0)
        end = off + _AOS.size
        for start, stop in spans:  # the checksum over header, payload and crc_extra, then in crc_extra's place
            c = crc(view[start:stop])
            buf[stop - 1] = c & 0xFF
            buf[stop] = c >> 8
        enc.seq = (seq + 3) & 0xFF
        self._n = end
        if buf[end - 3] == 0:  # rotor 4's speed trimmed: the closing frame again, the general way
            enc.seq = (seq + 2) & 0xFF
            self._n = off
            self._put(self._aos, (t_us, 0b1111, r1, r2, r3, r4))
        return True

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
