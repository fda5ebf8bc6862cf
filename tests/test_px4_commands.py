"""PX4 commands, streams, stick input, link loss and gain parameters of the simulator's autopilot, in-process."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from sim.autopilot.heartbeat_modes import FlightMode
from sim.autopilot.inprocess_peer import InProcessPeer
from sim.autopilot.transport import mavlink

M = mavlink
NAN = math.nan
LAT0, LON0 = 47.397742, 8.545594


def _takeoff(peer: InProcessPeer, alt: float = 3.0) -> None:
    peer.ap.params.set("MIS_TAKEOFF_ALT", alt)
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(22) == M.MAV_RESULT_ACCEPTED
    assert peer.run(15.0, lambda: peer.ap.mode is FlightMode.HOLD and -peer.ap.state.p[2] > alt - 0.3)


def _north(m: float) -> float:
    return LAT0 + math.degrees(m / 6_378_137.0)


def test_do_orbit_circles_the_centre_as_px4_orbit_mode():
    peer = InProcessPeer()
    assert peer.command(M.MAV_CMD_DO_ORBIT, [5.0, 2.0, 0], use_int=True) == M.MAV_RESULT_TEMPORARILY_REJECTED
    _takeoff(peer, 3.0)
    # Centre 5 m south of the vehicle: it is already on the circle.
    result = peer.command(M.MAV_CMD_DO_ORBIT, [5.0, 2.0, 0, NAN, _north(-5.0), LON0, NAN], use_int=True,
                          frame=M.MAV_FRAME_GLOBAL_INT)
    assert result == M.MAV_RESULT_ACCEPTED and peer.ap.mode is FlightMode.ORBIT
    peer.run(3.0)
    angles, radii = [], []
    for _ in range(10):
        peer.run(1.0)
        d = peer.ap.state.p[:2] - np.array([-5.0, 0.0])
        angles.append(math.atan2(d[1], d[0]))
        radii.append(float(np.hypot(*d)))
    assert max(abs(r - 5.0) for r in radii) < 0.6
    swept = sum((b - a + math.pi) % (2 * math.pi) - math.pi for a, b in zip(angles, angles[1:], strict=False))
    assert 0.6 * 9 * 2.0 / 5.0 < swept < 1.3 * 9 * 2.0 / 5.0  # clockwise (positive radius) at about 2 m/s
    hb = peer.take("HEARTBEAT")[-1]
    assert hb.custom_mode == (3 << 16) | (1 << 24)  # POSCTL / ORBIT
    d = np.array([-5.0, 0.0]) - peer.ap.state.p[:2]
    q = peer.ap.state.q
    yaw = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
    assert abs((yaw - math.atan2(d[1], d[0]) + math.pi) % (2 * math.pi) - math.pi) < 0.3  # front to centre
    assert peer.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED and peer.ap.orbit is None


def test_pause_and_continue_a_mission():
    from test_px4_behaviour import _item, _upload

    peer = InProcessPeer()
    items = [_item(0, 22, z=3.0), _item(1, 16, lat=_north(20.0), lon=LON0, z=3.0)]
    assert _upload(peer, items) == 0
    assert peer.command(M.MAV_CMD_DO_PAUSE_CONTINUE, [0]) == M.MAV_RESULT_DENIED  # not flying
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    assert peer.run(20.0, lambda: peer.ap.state.p[0] > 5.0)
    assert peer.command(M.MAV_CMD_DO_PAUSE_CONTINUE, [0]) == M.MAV_RESULT_ACCEPTED
    assert peer.ap.mode is FlightMode.HOLD
    peer.run(4.0)
    x_paused = peer.ap.state.p[0]
    peer.run(2.0)
    assert abs(peer.ap.state.p[0] - x_paused) < 0.3 and x_paused < 15.0
    assert peer.command(M.MAV_CMD_DO_PAUSE_CONTINUE, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.ap.mode is FlightMode.MISSION
    assert peer.run(20.0, lambda: peer.ap.state.p[0] > 19.0)
    peer.run(3.0)
    assert peer.ap.mode is FlightMode.MISSION and peer.ap.mission.finished  # PX4 loiters in Mission mode


def test_inject_failure_needs_sys_failure_en_and_motor_off_brings_it_down():
    peer = InProcessPeer()
    _takeoff(peer, 4.0)
    assert peer.command(M.MAV_CMD_INJECT_FAILURE, [101, 1, 1]) == M.MAV_RESULT_DENIED
    peer.ap.params.set("SYS_FAILURE_EN", 1)
    assert peer.command(M.MAV_CMD_INJECT_FAILURE, [101, 3, 1]) == M.MAV_RESULT_UNSUPPORTED  # garbage: not emulated
    assert peer.command(M.MAV_CMD_INJECT_FAILURE, [101, 1, 1]) == M.MAV_RESULT_ACCEPTED
    peer.run(3.0)
    assert peer.ap.meas.rotor_speed[0] < 1.0  # the motor is off in the physics
    assert -peer.ap.state.p[2] < 1.0 or peer.ap.quad.collisions  # a quad on three motors does not hold altitude


def test_gps_off_means_no_fix_and_a_descend_and_gyro_stuck_freezes_the_reading():
    peer = InProcessPeer("--param", "SYS_FAILURE_EN=1")
    _takeoff(peer, 3.0)
    assert peer.command(M.MAV_CMD_INJECT_FAILURE, [4, 1, 0]) == M.MAV_RESULT_ACCEPTED
    peer.run(0.5)
    assert peer.take("GPS_RAW_INT")[-1].fix_type == 0
    assert not peer.take("SYS_STATUS")[-1].onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_GPS
    assert peer.ap.mode is FlightMode.LAND
    assert peer.run(15.0, lambda: not peer.ap.in_air())
    peer2 = InProcessPeer("--param", "SYS_FAILURE_EN=1", "--gyro-noise", "0.01")
    _takeoff(peer2, 2.0)
    assert peer2.command(M.MAV_CMD_INJECT_FAILURE, [0, 2, 0]) == M.MAV_RESULT_ACCEPTED
    g0 = peer2.ap.meas.gyro.copy()
    peer2.run(0.2)
    assert np.array_equal(peer2.ap.meas.gyro, g0)
    assert peer2.command(M.MAV_CMD_INJECT_FAILURE, [0, 0, 0]) == M.MAV_RESULT_ACCEPTED
    peer2.run(0.01)
    assert not np.array_equal(peer2.ap.meas.gyro, g0)


def test_motor_test_spins_one_motor_disarmed_only_and_set_actuator_is_taken():
    peer = InProcessPeer()
    assert peer.command(M.MAV_CMD_DO_MOTOR_TEST, [2, 0, 20, 1.0]) == M.MAV_RESULT_ACCEPTED
    peer.run(0.5)
    r = peer.ap.meas.rotor_speed
    assert r[1] > 100.0 and r[0] == r[2] == r[3] == 0.0
    peer.run(1.0)
    assert peer.ap.meas.rotor_speed[1] < r[1]  # stopped after its timeout
    assert peer.command(M.MAV_CMD_DO_MOTOR_TEST, [9, 0, 20, 1.0]) == M.MAV_RESULT_DENIED
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(M.MAV_CMD_DO_MOTOR_TEST, [1, 0, 20, 1.0]) == M.MAV_RESULT_DENIED
    assert peer.command(M.MAV_CMD_DO_SET_ACTUATOR, [0.5, NAN, NAN, NAN, NAN, NAN, 0]) == M.MAV_RESULT_ACCEPTED
    assert peer.ap.actuator_set[0] == 0.5
    assert peer.command(M.MAV_CMD_DO_SET_ACTUATOR, [2.0, NAN, NAN, NAN, NAN, NAN, 0]) == M.MAV_RESULT_DENIED


def test_message_intervals_home_and_the_vfr_hud_altitude_streams():
    peer = InProcessPeer()
    for mid, expected in ((30, 10_000), (74, 100_000), (141, 100_000), (9999, 0)):
        assert peer.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, [mid]) == M.MAV_RESULT_ACCEPTED
        assert peer.take("MESSAGE_INTERVAL")[-1].interval_us == expected
    assert peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, [74, -1]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, [74]) == M.MAV_RESULT_ACCEPTED
    assert peer.take("MESSAGE_INTERVAL")[-1].interval_us == -1
    assert peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, [74, 0]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(M.MAV_CMD_GET_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
    assert peer.take("HOME_POSITION")
    for mid in (74, 141, 30, 33, 245, 242, 148):
        assert peer.command(M.MAV_CMD_REQUEST_MESSAGE, [mid]) == M.MAV_RESULT_ACCEPTED
    assert peer.take("VFR_HUD") and peer.take("ALTITUDE")
    _takeoff(peer, 3.0)
    peer.take("VFR_HUD")
    peer.take("ALTITUDE")
    peer.run(2.0)
    huds, alts = peer.take("VFR_HUD"), peer.take("ALTITUDE")
    assert 19 <= len(huds) <= 21 and 19 <= len(alts) <= 21  # 10 Hz each, PX4's onboard defaults
    assert abs(huds[-1].alt - 491.0) < 0.3 and 20 <= huds[-1].throttle <= 80
    assert abs(alts[-1].altitude_relative - 3.0) < 0.3 and abs(alts[-1].altitude_amsl - 491.0) < 0.3


def _param_set(peer: InProcessPeer, name: str, value: float, ptype: int = M.MAV_PARAM_TYPE_REAL32) -> float:
    raw = struct.unpack("<f", struct.pack("<i", int(value)))[0] if ptype == M.MAV_PARAM_TYPE_INT32 else value
    peer.send(M.MAVLink_param_set_message(1, 1, name.encode(), raw, ptype))
    return peer.take("PARAM_VALUE")[-1].param_value


def test_px4_gain_parameters_tune_the_cascade_live():
    peer = InProcessPeer()
    peer.send(M.MAVLink_param_request_read_message(1, 1, b"SYS_AUTOSTART", -1))
    v = peer.take("PARAM_VALUE")[-1]
    assert v.param_type == M.MAV_PARAM_TYPE_INT32 and struct.unpack("<i", struct.pack("<f", v.param_value))[0] == 4001
    assert _param_set(peer, "MPC_XY_P", 50.0) == pytest.approx(0.95)  # out of PX4's range: refused, echoed
    assert _param_set(peer, "MC_ROLLRATE_MAX", 100.0) == 100.0
    assert pytest.approx(math.radians(100.0)) == peer.ap.cascade.gains.MC_ROLLRATE_MAX

    def distance_after_step(xy_p: float) -> float:
        p = InProcessPeer()
        _takeoff(p, 3.0)
        _param_set(p, "MPC_XY_P", xy_p)
        assert pytest.approx(xy_p) == p.ap.cascade.gains.MPC_XY_P
        p.ap.reposition(np.array([4.0, 0.0, -3.0]), NAN, NAN)
        p.run(1.5)
        return float(p.ap.state.p[0])

    assert distance_after_step(1.8) > distance_after_step(0.3) + 0.3


def test_manual_control_flies_posctl_and_altctl_and_its_loss_returns():
    peer = InProcessPeer("--param", "COM_RC_LOSS_T=0.5")
    _takeoff(peer, 3.0)
    sticks = M.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0)
    assert peer.command(M.MAV_CMD_DO_SET_MODE, [129, 3, 0]) == M.MAV_RESULT_TEMPORARILY_REJECTED  # no sticks
    peer.stream, peer.stream_period = sticks, 0.1
    peer.run(0.2)
    assert peer.command(M.MAV_CMD_DO_SET_MODE, [129, 3, 0]) == M.MAV_RESULT_ACCEPTED
    peer.stream = M.MAVLink_manual_control_message(1, 500, 0, 500, 0, 0)  # half forward
    peer.run(3.0)
    v = peer.ap.state.v
    assert 2.0 < v[0] < 6.0 and abs(v[1]) < 0.5 and abs(peer.ap.state.p[2] + 3.0) < 0.4
    peer.stream = sticks
    peer.run(3.0)
    x = peer.ap.state.p[0]
    peer.run(1.0)
    assert abs(peer.ap.state.p[0] - x) < 0.2  # centred: position hold
    assert peer.command(M.MAV_CMD_DO_SET_MODE, [129, 2, 0]) == M.MAV_RESULT_ACCEPTED  # ALTCTL
    peer.stream = M.MAVLink_manual_control_message(1, 0, 0, 1000, 0, 0)  # full throttle: climb
    peer.run(1.5)
    assert peer.ap.state.v[2] < -2.0
    peer.stream = None
    peer.run(1.0)
    assert peer.ap.mode is FlightMode.RTL  # NAV_RCL_ACT 2


def test_nav_dll_act_acts_when_the_gcs_heartbeat_stops():
    peer = InProcessPeer("--param", "NAV_DLL_ACT=3", "--param", "COM_DL_LOSS_T=5")
    hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    peer.stream, peer.stream_period = hb, 1.0
    _takeoff(peer, 3.0)
    peer.run(6.0)
    assert peer.ap.mode is FlightMode.HOLD
    peer.stream = None
    assert peer.run(7.0, lambda: peer.ap.mode is FlightMode.LAND)
    assert any("ground control" in t for t in peer.texts())


def test_log_download_serves_the_simulator_logs_of_past_runs(tmp_path):
    first = InProcessPeer("--log-dir", str(tmp_path), "--unix-epoch-us", "1700000000000000")
    first.run(1.0)
    first.server.close()
    peer = InProcessPeer("--log-dir", str(tmp_path), "--unix-epoch-us", "1700000100000000")
    peer.run(0.5)
    peer.send(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    entries = peer.take("LOG_ENTRY")
    assert [e.id for e in entries] == [0, 1] and all(e.num_logs == 2 and e.last_log_num == 1 for e in entries)
    assert entries[0].time_utc == 1700000000 and entries[1].time_utc == 1700000100
    past = sorted(tmp_path.glob("*.tlog"))[0].read_bytes()
    assert entries[0].size == len(past) > 1000
    peer.send(M.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    data = {}
    while len(data) * 90 < len(past):
        got = peer.take("LOG_DATA")
        for d in got:
            data[d.ofs] = bytes(d.data[: d.count])
        if not got:
            peer.run(0.001)
    blob = b"".join(data[k] for k in sorted(data))
    assert blob == past
    # The download is a real telemetry log: timestamped frames of the first run, on the Unix epoch.
    from pymavlink import mavutil

    path = tmp_path / "downloaded.tlog"
    path.write_bytes(blob)
    log = mavutil.mavlink_connection(str(path))
    hb = log.recv_match(type="HEARTBEAT")
    assert hb is not None and hb.autopilot == M.MAV_AUTOPILOT_PX4
    assert 1700000000 <= log.timestamp < 1700000002
    peer.send(M.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    peer.send(M.MAVLink_log_request_end_message(1, 1))
    peer.take("LOG_DATA")
    peer.run(0.05)
    assert not peer.take("LOG_DATA")  # LOG_REQUEST_END stopped it


def test_log_list_without_a_log_dir_is_empty_as_px4():
    peer = InProcessPeer()
    peer.send(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    (entry,) = peer.take("LOG_ENTRY")
    assert entry.num_logs == 0
