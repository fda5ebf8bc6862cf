"""The lockstep fast path: the per-step telemetry packed into a preallocated buffer is byte for byte what the
generic packer sends, and a setpoint decoded by the fast decoder is the message pymavlink decodes."""

from __future__ import annotations

import math
import struct

import pytest

from sim.autopilot.memory_transport import PEER, MemoryTransport
from sim.autopilot.transport import LinkStats, mavlink, split_frames

M = mavlink


def _server(fast: bool):
    import argparse

    from sim.cli import add_arguments, build

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    server = build(parser.parse_args(["--lockstep", "--quiet", "--no-remote", "--bind", "127.0.0.1:0", "--seed", "3",
                                      "--accel-noise", "0.2", "--gyro-noise", "0.01", "--unix-epoch-us", "1"]))
    if not fast:
        server._fast_encoder = lambda: None
    server.attach(MemoryTransport(server.sysid, 1))
    return server


def _fly(server, steps: int, inject: bool = False, truth: bool = True) -> list[bytes]:
    """Ground truth on (truth), arm, hover in offboard, then cut the motors (zero rotor speeds, disarm, status
    texts); inject: a stuck gyro, then GPS off, in flight (the measurement's arrays replaced after the sensors)."""
    mav = M.MAVLink(None, srcSystem=1, srcComponent=191)
    box = server.transport
    out: list[bytes] = []
    for k in range(steps):
        thrust = 0.0 if k > steps * 3 // 4 else 0.47 + 0.02 * math.sin(k / 30)
        msgs = [M.MAVLink_set_actuator_control_target_message(k, 0, 1, 1, [0.01, -0.02, 0.0, thrust, 0, 0, 0, 0])]
        if k == 1 and truth:
            msgs.insert(0, M.MAVLink_param_set_message(1, 1, b"SIM_GT_RATE_HZ", 1000.0, M.MAV_PARAM_TYPE_REAL32))
        if k == 2:
            msgs.insert(0, M.MAVLink_command_long_message(1, 1, 400, 0, 1, *[math.nan] * 6))
        if k == 3:
            msgs.insert(0, M.MAVLink_command_long_message(1, 1, 176, 0, 129, 6, 0, *[math.nan] * 4))
        if inject and k == 4:
            one = struct.unpack("<f", struct.pack("<i", 1))[0]  # an INT32 parameter travels bytewise
            msgs.insert(0, M.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", one, M.MAV_PARAM_TYPE_INT32))
        if inject and k == steps // 4:
            msgs.insert(0, M.MAVLink_command_long_message(1, 1, 420, 0, 0, 2, 0, *[math.nan] * 4))  # gyro stuck
        if inject and k == steps // 3:
            msgs.insert(0, M.MAVLink_command_long_message(1, 1, 420, 0, 4, 1, 0, *[math.nan] * 4))  # GPS off
        if k == steps * 3 // 4 + 5:
            msgs.insert(0, M.MAVLink_command_long_message(1, 1, 400, 0, 0, 21196, *[math.nan] * 5))
        for m in msgs:
            box.inbox.append(m.pack(mav))
            server.poll()
            server.step_if_commanded()
        while box.outbox:
            out.append(box.outbox.popleft())
    return out


def test_fast_telemetry_is_byte_identical_to_the_generic_packer():
    steps = 400
    fast, generic = _fly(_server(True), steps), _fly(_server(False), steps)
    assert len(fast) == len(generic) > steps
    for i, (a, b) in enumerate(zip(fast, generic, strict=True)):
        assert a == b, f"datagram {i} differs"
    stats = LinkStats()
    frames = [f for d in fast for f in split_frames(d, stats)]
    ids = {(f[6], int.from_bytes(f[7:10], "little")) for f in frames}
    # The mix under test was really sent: the fast trio, ground truth from compid 25, and other frames in front.
    assert {(1, M.MAVLINK_MSG_ID_HIGHRES_IMU), (1, M.MAVLINK_MSG_ID_ODOMETRY), (25, M.MAVLINK_MSG_ID_ODOMETRY),
            (1, M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS), (1, M.MAVLINK_MSG_ID_HEARTBEAT),
            (1, M.MAVLINK_MSG_ID_STATUSTEXT)} <= ids
    decoder = M.MAVLink(None)
    aos = M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
    speeds = [decoder.decode(bytearray(f)).actuator[:4] for f in frames
              if int.from_bytes(f[7:10], "little") == aos]
    assert max(speeds[0]) == 0.0 and max(speeds[len(speeds) // 2]) > 100.0  # both trims were exercised
    assert stats.bad_frames == 0


def test_lockstep_trio_without_ground_truth_is_byte_identical_to_the_generic_packer():
    """The usual lockstep step (HIGHRES_IMU, ODOMETRY, ACTUATOR_OUTPUT_STATUS and nothing from compid 25) is
    packed in one go (FastTelemetry.lockstep): the same bytes, with rotor speeds both running and stopped."""
    steps = 400
    fast, generic = _fly(_server(True), steps, truth=False), _fly(_server(False), steps, truth=False)
    assert len(fast) == len(generic) > steps
    for i, (a, b) in enumerate(zip(fast, generic, strict=True)):
        assert a == b, f"datagram {i} differs"
    frames = [f for d in fast for f in split_frames(d, LinkStats())]
    assert not [f for f in frames if f[6] == 25]
    aos = M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
    lengths = {f[1] for f in frames if int.from_bytes(f[7:10], "little") == aos}
    assert 28 in lengths and min(lengths) < 28  # rotor 4 running (the packed frame) and stopped (trimmed)


def test_fast_telemetry_stays_byte_identical_with_failed_sensors():
    steps = 300
    servers = _server(True), _server(False)
    fast, generic = (_fly(srv, steps, inject=True) for srv in servers)
    assert len(fast) == len(generic) > steps
    for i, (a, b) in enumerate(zip(fast, generic, strict=True)):
        assert a == b, f"datagram {i} differs"
    for srv in servers:  # both failures were really injected
        assert srv.ap.failures.gyro is not None and srv.ap.failures.gps_off
        assert srv.ap.meas.floats is None


def test_sequence_numbers_count_per_component_across_both_packers():
    frames = [f for d in _fly(_server(True), 60) for f in split_frames(d, LinkStats())]
    for compid in (1, 25):
        seqs = [f[4] for f in frames if f[6] == compid]
        assert len(seqs) > 10
        assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:], strict=False)), compid


def _setpoint(kind: str, vals: list[float]) -> M.MAVLink_message:
    if kind == "actuator":
        return M.MAVLink_set_actuator_control_target_message(123456, 0, 1, 1, vals[:8])
    if kind == "attitude":
        return M.MAVLink_set_attitude_target_message(4321, 1, 1, 7, vals[:4], *vals[4:8])  # q, rates, thrust
    return M.MAVLink_set_position_target_local_ned_message(99, 1, 1, 1, 0b110111111000, *vals[:11])


@pytest.mark.parametrize("kind", ["actuator", "attitude", "position"])
@pytest.mark.parametrize("fill", ["values", "zeros", "nan"])
def test_fast_setpoint_decode_equals_pymavlink(kind, fill):
    vals = {"values": [0.1 * (k + 1) * (-1) ** k for k in range(11)], "zeros": [0.0] * 11,
            "nan": [math.nan] + [0.0] * 10}[fill]
    mav = M.MAVLink(None, srcSystem=7, srcComponent=191)
    mav.seq = 41
    raw = _setpoint(kind, vals).pack(mav)
    tr = MemoryTransport(1, 1)
    rec = tr._decode(raw, PEER)
    ref = M.MAVLink(None).decode(bytearray(raw))
    assert rec is not None and rec.raw == raw
    msg = rec.msg
    assert msg.get_type() == ref.get_type() and msg.get_msgId() == ref.get_msgId()
    assert (msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq()) == (7, 191, 41)
    assert set(vars(msg)) == set(vars(ref))  # the same attributes as a pymavlink-decoded message, no more
    assert str(msg) == str(ref)
    for name in ref.get_fieldnames():
        a, b = getattr(msg, name), getattr(ref, name)
        assert str(a) == str(b), name  # str: NaN equals NaN
    assert tr.stats.frames == 1


def test_fast_setpoint_decode_counts_a_bad_crc():
    mav = M.MAVLink(None, srcSystem=1, srcComponent=191)
    raw = bytearray(M.MAVLink_set_actuator_control_target_message(1, 0, 1, 1, [0.5] * 8).pack(mav))
    raw[12] ^= 0x40
    tr = MemoryTransport(1, 1)
    assert tr._decode(bytes(raw), PEER) is None
    assert tr.stats.bad_crc == 1
