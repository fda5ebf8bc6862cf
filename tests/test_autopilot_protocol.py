"""The protocol modules on their own: mode encoding, params as raw bytes, setpoint validation, mission protocol,
stream scheduling, framing and signing (no process; real pymavlink frames)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.autopilot import params as params_mod
from sim.autopilot.heartbeat_modes import FlightMode, base_mode
from sim.autopilot.mission import MissionStore
from sim.autopilot.offboard import OffboardState
from sim.autopilot.px4_control import ActuatorSetpoint, AttitudeSetpoint, RatesSetpoint, TrajectorySetpoint
from sim.autopilot.telemetry import Streams
from sim.autopilot.transport import LinkStats, Signing, Transport, mavlink, split_frames

M = mavlink
NAN = math.nan


def _frame(msg, sysid=255, compid=190) -> bytes:
    return msg.pack(M.MAVLink(None, srcSystem=sysid, srcComponent=compid))


def _decoded(msg):
    raw = _frame(msg)
    return M.MAVLink(None).decode(bytearray(raw)), raw


@pytest.mark.parametrize(
    ("mode", "custom"),
    [
        (FlightMode.MANUAL, 65536),
        (FlightMode.POSCTL, 196608),
        (FlightMode.TAKEOFF, 33816576),
        (FlightMode.HOLD, 50593792),
        (FlightMode.MISSION, 67371008),
        (FlightMode.RTL, 84148224),
        (FlightMode.LAND, 100925440),
        (FlightMode.OFFBOARD, 393216),
        (FlightMode.STABILIZED, 458752),
    ],
)
def test_custom_mode_matches_px4_encoding(mode, custom):
    assert mode.custom_mode == custom
    assert FlightMode.from_px4(*mode.value) is mode


def test_base_mode_has_custom_bit_and_armed_bit():
    assert base_mode(FlightMode.HOLD, armed=False) & 1
    assert base_mode(FlightMode.HOLD, armed=True) & 128
    assert not base_mode(FlightMode.HOLD, armed=False) & 128


@given(st.integers(-(2**31), 2**31 - 1))
def test_int32_params_survive_bytewise_set_and_echo(value):
    store = params_mod.ParamStore()
    raw = struct.pack("<i", value)
    bits_as_float = struct.unpack("<f", raw)[0]
    msg = M.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", bits_as_float, M.MAV_PARAM_TYPE_INT32)
    # Build the frame from raw bytes, as MAVSDK memcpy's them (a float round trip would quiet sNaNs).
    payload = raw + struct.pack("<BB16sB", 1, 1, b"COM_OBL_RC_ACT".ljust(16, b"\0"), M.MAV_PARAM_TYPE_INT32)
    frame = msg._pack(M.MAVLink(None, 255, 190), msg.crc_extra, payload)
    decoded = M.MAVLink(None).decode(bytearray(frame))
    params_mod.handle(store, decoded, frame)
    expected = value if 0 <= value <= 7 else 0  # out of range: refused, the old value is echoed
    assert store.get("COM_OBL_RC_ACT") == expected
    _, echo_payload = store.value_message("COM_OBL_RC_ACT")
    assert echo_payload[:4] == struct.pack("<i", expected)


def test_sNaN_pattern_int_is_kept_bit_exact():
    store = params_mod.ParamStore([params_mod.ParamSpec("X_INT", params_mod.ParamType.INT32, 0)])
    raw = struct.pack("<i", -5_000_000)  # a signalling-NaN bit pattern as float
    assert store.try_set_raw("X_INT", M.MAV_PARAM_TYPE_INT32, raw)
    assert store.get("X_INT") == -5_000_000
    assert store.value_message("X_INT")[1][:4] == raw


def test_unknown_param_gives_param_error():
    store = params_mod.ParamStore()
    msg, raw = _decoded(M.MAVLink_param_request_read_message(1, 1, b"NO_SUCH_PARAM", -1))
    reply = params_mod.handle(store, msg, raw)
    assert reply.values == [] and reply.error_id.startswith(b"NO_SUCH_PARAM")


def test_param_set_with_wrong_type_or_nan_is_refused():
    store = params_mod.ParamStore()
    before = store.get("MIS_TAKEOFF_ALT")
    assert not store.try_set_raw("MIS_TAKEOFF_ALT", M.MAV_PARAM_TYPE_INT32, struct.pack("<i", 5))
    assert not store.try_set_raw("MIS_TAKEOFF_ALT", M.MAV_PARAM_TYPE_REAL32, struct.pack("<f", NAN))
    assert not store.try_set_raw("MIS_TAKEOFF_ALT", M.MAV_PARAM_TYPE_REAL32, struct.pack("<f", -3.0))
    assert store.get("MIS_TAKEOFF_ALT") == before


def test_param_list_indexes_are_contiguous():
    store = params_mod.ParamStore()
    idx = [store.value_message(n)[0].param_index for n in store.names]
    assert idx == list(range(len(store.names)))


def level() -> np.ndarray:
    """The attitude the offboard decoder is given (it asks for it only for a body-frame setpoint)."""
    return np.array([1.0, 0.0, 0.0, 0.0])


def _pos_target(frame=M.MAV_FRAME_LOCAL_NED, mask=2552, x=1.0, y=2.0, z=-3.0, vx=0.0, yaw=0.0):
    msg, _ = _decoded(
        M.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, frame, mask, x, y, z, vx, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0
        )
    )
    return msg


def test_position_setpoint_is_decoded_with_type_mask():
    off = OffboardState()
    assert off.handle(_pos_target(), 0.0, level)
    sp = off.setpoint
    assert isinstance(sp, TrajectorySetpoint)
    assert sp.position == (1.0, 2.0, -3.0) and all(math.isnan(v) for v in sp.velocity)


@pytest.mark.parametrize(
    "bad",
    [
        dict(x=NAN),
        dict(z=math.inf),
        dict(x=1e7),
        dict(frame=M.MAV_FRAME_GLOBAL_INT),
        dict(mask=0b111111111),
        dict(mask=2503, vx=NAN),
        dict(yaw=NAN),
    ],
)
def test_bad_position_setpoints_are_rejected_and_last_valid_kept(bad):
    off = OffboardState()
    off.handle(_pos_target(), 0.0, level)
    good = off.setpoint
    assert not off.handle(_pos_target(**bad), 0.1, level)
    assert off.setpoint is good and off.rejected == 1 and off.last_valid_t == 0.0


def test_body_ned_velocity_is_rotated_into_ned():
    off = OffboardState()
    q_yaw90 = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])
    assert off.handle(_pos_target(frame=M.MAV_FRAME_BODY_NED, mask=1479, vx=1.0), 0.0, lambda: q_yaw90)
    assert np.allclose(off.setpoint.velocity, (0.0, 1.0, 0.0), atol=1e-9)


def test_attitude_and_rate_setpoints():
    off = OffboardState()
    msg, _ = _decoded(M.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.6))
    assert off.handle(msg, 0.0, level) and isinstance(off.setpoint, AttitudeSetpoint)
    msg, _ = _decoded(M.MAVLink_set_attitude_target_message(0, 1, 1, 128, [0, 0, 0, 0], 0.1, 0, 0, 0.5))
    assert off.handle(msg, 0.0, level) and isinstance(off.setpoint, RatesSetpoint)
    for bad in ([NAN, 0, 0, 0], [0.2, 0, 0, 0]):
        msg, _ = _decoded(M.MAVLink_set_attitude_target_message(0, 1, 1, 7, bad, 0, 0, 0, 0.6))
        assert not off.handle(msg, 0.0, level)
    msg, _ = _decoded(M.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 1.5))
    assert not off.handle(msg, 0.0, level)


def test_actuator_setpoint_range_checked():
    off = OffboardState()
    msg, _ = _decoded(M.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.1, 0, 0, 0.5, 0, 0, 0, 0]))
    assert off.handle(msg, 0.0, level) and isinstance(off.setpoint, ActuatorSetpoint)
    msg, _ = _decoded(M.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [2.0, 0, 0, 0.5, 0, 0, 0, 0]))
    assert not off.handle(msg, 0.0, level)
    msg, _ = _decoded(M.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0, 0, 0, NAN, 0, 0, 0, 0]))
    assert not off.handle(msg, 0.0, level)


def _item(seq, cmd=16, x=473977420, y=85455940, z=5.0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    msg, _ = _decoded(M.MAVLink_mission_item_int_message(1, 1, seq, frame, cmd, 0, 1, 0, 1.0, 0, NAN, x, y, z, 0))
    return msg


def test_mission_upload_then_download_round_trip():
    store = MissionStore()
    count, _ = _decoded(M.MAVLink_mission_count_message(1, 1, 2, 0))
    replies = store.handle(count, 0.0)
    assert replies[0].get_type() == "MISSION_REQUEST_INT" and replies[0].seq == 0
    replies = store.handle(_item(0), 0.0)
    assert replies[0].seq == 1
    replies = store.handle(_item(1, z=7.0), 0.0)
    assert replies[0].get_type() == "MISSION_ACK" and replies[0].type == M.MAV_MISSION_ACCEPTED
    req, _ = _decoded(M.MAVLink_mission_request_int_message(1, 1, 1, 0))
    item = store.handle(req, 0.0)[0]
    assert item.get_type() == "MISSION_ITEM_INT" and item.z == 7.0 and item.seq == 1


def test_mission_rejects_unsupported_item_and_out_of_order_gets_rerequested():
    store = MissionStore()
    store.handle(_decoded(M.MAVLink_mission_count_message(1, 1, 2, 0))[0], 0.0)
    assert store.handle(_item(1), 0.0)[0].seq == 0  # out of order: ask for 0 again
    ack = store.handle(_item(0, cmd=31337), 0.0)[0]
    assert ack.get_type() == "MISSION_ACK" and ack.type == M.MAV_MISSION_UNSUPPORTED
    assert store.items == []


def test_streams_follow_set_message_interval():
    streams = Streams(lockstep=False, fast_rate_hz=250.0)
    hb = M.MAVLINK_MSG_ID_HEARTBEAT
    sent = [t for t in np.arange(0, 3.0, 0.001) if hb in streams.due(t)]
    assert len(sent) == 3
    assert streams.set_interval(hb, 200_000)
    sent = [t for t in np.arange(3.0, 4.0, 0.001) if hb in streams.due(t)]
    assert 4 <= len(sent) <= 6
    assert streams.set_interval(hb, -1)
    assert not any(hb in streams.due(t) for t in np.arange(4.0, 6.0, 0.01))
    assert not streams.set_interval(12345, 1000)


def test_lockstep_streams_send_fast_trio_every_step():
    streams = Streams(lockstep=True, fast_rate_hz=250.0)
    for t in np.arange(0, 0.01, 0.001):
        due = streams.due(t)
        assert {
            M.MAVLINK_MSG_ID_HIGHRES_IMU,
            M.MAVLINK_MSG_ID_ODOMETRY,
            M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,
        } <= set(due)


def test_split_frames_skips_garbage_between_frames():
    hb = _frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    stats = LinkStats()
    frames = split_frames(b"\x00\x01garbage" + hb + b"\xfd\x05" + hb, stats)
    assert hb in frames and stats.bad_frames >= 1


def test_fast_packed_frames_decode_like_pymavlink_ones():
    from sim.autopilot import telemetry

    t = Transport(("127.0.0.1", 0), None, 1, 1)
    try:
        values = (123456, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0.2, 0.0, 0.4, 1000.0, 0.0, 488.0, 25.0, 0x1FFF, 0)
        raw = t.pack_fields(telemetry.HIGHRES_IMU, values)
        msg = M.MAVLink(None).decode(bytearray(raw))
        assert msg.get_type() == "HIGHRES_IMU" and msg.time_usec == 123456 and abs(msg.zacc + 9.8) < 1e-5
    finally:
        t.close()


def test_signing_accepts_our_signature_and_rejects_forgery_and_replay():
    key = Signing.key_from_passphrase("secret")
    tx, rx = Signing(key), Signing(key)
    unsigned = _frame(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    stats = LinkStats()
    signed = tx.sign(unsigned, M.MAVLink_heartbeat_message.crc_extra)
    assert rx.verify(signed, stats)
    assert not rx.verify(signed, stats) and stats.replayed == 1  # same timestamp again
    assert not rx.verify(unsigned, stats) and stats.unsigned_rejected == 1
    forged = Signing(Signing.key_from_passphrase("wrong")).sign(unsigned, M.MAVLink_heartbeat_message.crc_extra)
    assert not rx.verify(forged, stats) and stats.bad_signature == 1
    # The signed frame is a valid MAVLink 2 frame for pymavlink too.
    dec = M.MAVLink(None)
    dec.signing.secret_key = key
    dec.decode(bytearray(tx.sign(unsigned, M.MAVLink_heartbeat_message.crc_extra)))


def test_transport_refuses_a_non_loopback_bind_unless_asked():
    with pytest.raises(ValueError, match="not loopback"):
        Transport(("0.0.0.0", 0), None, 1, 1)
