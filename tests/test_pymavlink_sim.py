"""A plain pymavlink client flies ``python -m sim`` in real time over loopback UDP (real process, real sockets)."""

from __future__ import annotations

import math
import socket
import struct
import threading
import time

import pytest
from conftest import flight_stack_priority

from sim.autopilot.client import WALL_BACKSTOP, MavClient, SimProcess
from sim.autopilot.transport import mavlink

M = mavlink
NAN = math.nan
HOLD, OFFBOARD, RTL, LAND = 50593792, 393216, 84148224, 100925440
SPEED = 2.0  # the simulator's --speed: a timeout below is wall seconds at that speed on a quiet machine


@pytest.fixture(scope="module", autouse=True)
def _flight_stack_priority():
    with flight_stack_priority():  # the simulator this client flies runs in real time
        yield


@pytest.fixture(scope="module")
def sim(_flight_stack_priority):
    proc = SimProcess(
        "--speed",
        str(SPEED),  # twice real time: plain pymavlink needs no wall-clock pacing (MAVSDK does)
        "--param",
        "MIS_TAKEOFF_ALT=2.0",
        "--param",
        "RTL_RETURN_ALT=3.0",
        "--param",
        "COM_DISARM_LAND=0.5",
        "--param",
        "COM_OF_LOSS_T=2.0",  # at --speed 2 this is 1 s of wall clock, as PX4's default at real time
        "--param",
        "MPC_XY_CRUISE=4.0",
    )
    proc.start()
    yield proc
    proc.stop()


@pytest.fixture(scope="module")
def gcs(sim):
    client = MavClient(sim.client_port, sim.sim_port, speed=SPEED)  # waits judged on the vehicle's clock
    client.wait_type("HEARTBEAT", 10.0)
    yield client
    client.close()


class Streamer:
    """Sends the current setpoint at 20 Hz from a thread, as MAVSDK's offboard plugin does."""

    def __init__(self, client: MavClient) -> None:
        self.client = client
        self.msg = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        while not self._stop.wait(0.05):
            if self.msg is not None:
                self.client.send_raw(self.msg.pack(mav))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def _pos(x, y, z, yaw=0.0):
    return M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, 2552, x, y, z, 0, 0, 0, 0, 0, 0, yaw, 0
    )


def _local(gcs, timeout=2.0):
    return gcs.wait_type("LOCAL_POSITION_NED", timeout)


def _wait_position(gcs, cond, timeout, what):
    m = _local(gcs)
    deadline = m.time_boot_ms + timeout * SPEED * 1000.0  # vehicle time, as the client's waits
    while m.time_boot_ms <= deadline:
        if cond(m):
            return m
        m = _local(gcs)
    raise AssertionError(f"{what} not reached in {timeout * SPEED} s of vehicle time (last {m})")


def _heartbeat(gcs, cond=None, timeout=3.0):
    return gcs.wait_type("HEARTBEAT", timeout, lambda m: m.get_srcComponent() == 1 and (cond is None or cond(m)))


def _wait_disarmed(gcs, timeout):
    return _heartbeat(gcs, lambda m: not m.base_mode & 128, timeout)


def test_heartbeat_says_px4_quadrotor_disarmed_in_hold(gcs):
    hb = _heartbeat(gcs)
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & 128
    assert hb.custom_mode == HOLD and hb.system_status == M.MAV_STATE_STANDBY


def test_request_message_acks_then_sends_autopilot_version(gcs):
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_AUTOPILOT_VERSION]) == M.MAV_RESULT_ACCEPTED
    ver = gcs.wait_type("AUTOPILOT_VERSION", 2.0)
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, [9999]) == M.MAV_RESULT_DENIED


def test_set_message_interval_changes_the_rate(gcs):
    lpn = M.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, [lpn, 100_000]) == M.MAV_RESULT_ACCEPTED
    # Count over one second of sim time (the message timestamps), not of wall time.
    stamps = [gcs.wait_type("LOCAL_POSITION_NED", 2.0).time_boot_ms]
    while stamps[-1] - stamps[0] < 1000:
        stamps.append(gcs.wait_type("LOCAL_POSITION_NED", 2.0).time_boot_ms)
    assert 10 <= len(stamps) <= 12  # 10 Hz: 11 samples span 1 s
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, [lpn, 0]) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, [4242, 1000]) == M.MAV_RESULT_FAILED


def test_ping_and_timesync_are_answered(gcs):
    gcs.send(M.MAVLink_ping_message(123456, 7, 0, 0))
    ping = gcs.wait_type("PING", 2.0, lambda m: m.time_usec == 123456)
    assert (ping.seq, ping.target_system, ping.target_component) == (7, 255, 190)
    gcs.send(M.MAVLink_timesync_message(0, 987654321))
    ts = gcs.wait_type("TIMESYNC", 2.0, lambda m: m.ts1 == 987654321)
    assert ts.tc1 > 0


def test_param_read_set_list_and_unknown(gcs):
    gcs.send(M.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    pv = gcs.wait_type("PARAM_VALUE", 2.0, lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    assert pv.param_type == M.MAV_PARAM_TYPE_REAL32 and abs(pv.param_value - 2.0) < 1e-6
    gcs.send(M.MAVLink_param_set_message(1, 1, b"COM_DISARM_LAND", 0.5, M.MAV_PARAM_TYPE_REAL32))
    pv = gcs.wait_type("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_DISARM_LAND")
    assert pv.param_value == pytest.approx(0.5)
    gcs.send(M.MAVLink_param_request_read_message(1, 1, b"NOPE", -1))
    err = gcs.wait_type("PARAM_ERROR", 2.0)
    assert err.error == 1
    gcs.send(M.MAVLink_param_request_list_message(1, 1))
    first = gcs.wait_type("PARAM_VALUE", 2.0)
    seen = {first.param_index}
    while len(seen) < first.param_count:
        seen.add(gcs.wait_type("PARAM_VALUE", 2.0).param_index)
    assert seen == set(range(first.param_count))
    # An INT32 set arrives bytewise (the int's bits in the float field) and is echoed bit-exact.
    gcs.send(
        M.MAVLink_param_set_message(
            1, 1, b"COM_OBL_RC_ACT", struct.unpack("<f", struct.pack("<i", 5))[0], M.MAV_PARAM_TYPE_INT32
        )
    )
    pv = gcs.wait_type("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert struct.unpack("<i", struct.pack("<f", pv.param_value))[0] == 5
    gcs.send(M.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", 0.0, M.MAV_PARAM_TYPE_INT32))
    gcs.wait_type("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_OBL_RC_ACT")


def test_param_set_echo_and_change_reach_the_requester_in_one_datagram(sim):
    # MAVSDK's Failure plugin hears SYS_FAILURE_EN change only from a PARAM_VALUE that arrives while the client has
    # no parameter request pending: sent in a datagram of its own, the client's next PARAM_SET could swallow it.
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(WALL_BACKSTOP)  # the echo must come; a starved simulator may be slow to send it
    try:
        mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        msg = M.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 2.5, M.MAV_PARAM_TYPE_REAL32)
        sock.sendto(msg.pack(mav), ("127.0.0.1", sim.sim_port))
        deadline = time.monotonic() + WALL_BACKSTOP
        while time.monotonic() < deadline:
            parser = M.MAVLink(None)
            frames = parser.parse_buffer(sock.recv(65536)) or []
            values = [m for m in frames if m.get_type() == "PARAM_VALUE" and m.param_id == "MIS_TAKEOFF_ALT"]
            if values:
                break
        assert len(values) == 2, [m.get_type() for m in frames]
        assert all(v.param_value == pytest.approx(2.5) for v in values)
        assert values[1].get_seq() == (values[0].get_seq() + 1) % 256
    finally:
        restore = M.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 2.0, M.MAV_PARAM_TYPE_REAL32)
        sock.sendto(restore.pack(mav), ("127.0.0.1", sim.sim_port))
        sock.close()


def test_unknown_command_unsupported_and_nan_arm_denied(gcs):
    assert gcs.command(31337) == M.MAV_RESULT_UNSUPPORTED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [NAN]) == M.MAV_RESULT_DENIED
    assert not _heartbeat(gcs).base_mode & 128


def test_commands_for_another_system_are_ignored(gcs):
    gcs.send(M.MAVLink_command_long_message(42, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, *[NAN] * 6))
    with pytest.raises(TimeoutError):
        gcs.wait_type("COMMAND_ACK", 1.0)
    assert not _heartbeat(gcs).base_mode & 128


def test_takeoff_goto_disarm_denied_in_air_then_rtl_lands_and_disarms(gcs):
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_ACCEPTED
    _wait_position(gcs, lambda m: m.z < -1.85, 8.0, "takeoff height 2 m")
    _heartbeat(gcs, lambda m: m.custom_mode == HOLD, 3.0)
    ext = gcs.wait_type("EXTENDED_SYS_STATE", 2.0)
    assert ext.landed_state == M.MAV_LANDED_STATE_IN_AIR
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [0]) == M.MAV_RESULT_DENIED
    home = gcs.wait_type("HOME_POSITION", 3.0)
    # DO_REPOSITION as MAVSDK's goto_location sends it: COMMAND_INT, frame 0, yaw in radians, alt AMSL.
    lat = home.latitude + int(3.0 / 111_195 * 1e7)
    gcs.send(
        M.MAVLink_command_int_message(
            1, 1, 0, M.MAV_CMD_DO_REPOSITION, 0, 0, NAN, 1, NAN, 0.0, lat, home.longitude, home.altitude / 1000 + 2.5
        )
    )
    assert gcs.wait_type("COMMAND_ACK", 2.0, lambda m: m.command == M.MAV_CMD_DO_REPOSITION).result == 0
    _wait_position(gcs, lambda m: abs(m.x - 3.0) < 0.3 and abs(m.z + 2.5) < 0.3, 8.0, "goto target")
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, [129, 4, 5]) == M.MAV_RESULT_ACCEPTED  # RTL as MAVSDK sends it
    _heartbeat(gcs, lambda m: m.custom_mode == RTL, 2.0)
    _wait_position(gcs, lambda m: abs(m.x) < 0.5 and m.z > -0.05, 15.0, "landed at home")
    _wait_disarmed(gcs, 5.0)


def test_offboard_needs_setpoints_flies_position_attitude_actuators_and_falls_back_on_loss(gcs):
    # Disarming after the RTL went back to the last user mode that allows arming (PX4's mode intention): Hold.
    _heartbeat(gcs, lambda m: m.custom_mode == HOLD, 3.0)
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, [1, 4, 5]) == M.MAV_RESULT_ACCEPTED  # RTL disarmed: accepted ...
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == M.MAV_RESULT_DENIED  # ... but PX4 won't arm in it
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, [1, 4, 3]) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, [129, 6, 0]) == M.MAV_RESULT_TEMPORARILY_REJECTED
    streamer = Streamer(gcs)
    try:
        streamer.msg = _pos(0.0, 0.0, -2.0)
        time.sleep(0.2)
        assert gcs.command(M.MAV_CMD_DO_SET_MODE, [129, 6, 0]) == M.MAV_RESULT_ACCEPTED
        _heartbeat(gcs, lambda m: m.custom_mode == OFFBOARD, 2.0)
        _wait_position(gcs, lambda m: abs(m.z + 2.0) < 0.15, 8.0, "offboard position 2 m up")
        streamer.msg = _pos(1.5, -1.0, -2.5)
        _wait_position(gcs, lambda m: abs(m.x - 1.5) < 0.15 and abs(m.y + 1.0) < 0.15, 8.0, "offboard position")
        # NaN setpoints are rejected: the vehicle keeps the last valid one (for less than COM_OF_LOSS_T, since
        # rejected setpoints are no proof of life).
        streamer.msg = _pos(NAN, 5.0, -2.5)
        time.sleep(0.2)
        m = _local(gcs)
        assert abs(m.x - 1.5) < 0.2 and abs(m.y + 1.0) < 0.2  # (still offboard: the climb below needs it)
        # Attitude + thrust (level, slightly above hover thrust): it climbs.
        z0 = _local(gcs).z
        streamer.msg = M.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.55)
        _wait_position(gcs, lambda m: m.z < z0 - 0.5, 4.0, "climb on attitude setpoint")
        # Actuator controls (PX4 <= 1.13): thrust below hover -> it descends.
        z1 = _local(gcs).z
        streamer.msg = M.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0, 0, 0, 0.40, 0, 0, 0, 0])
        _wait_position(gcs, lambda m: m.z > z1 + 0.3, 4.0, "descent on actuator setpoint")
        streamer.msg = _pos(0.0, 0.0, -2.0)
        _wait_position(gcs, lambda m: abs(m.z + 2.0) < 0.2, 6.0, "back on position setpoints")
    finally:
        streamer.stop()
    # Offboard loss: COM_OF_LOSS_T (2 s of sim time here) after the last setpoint, the fallback is Hold (no RC).
    # The last setpoint goes with a request for the position in one datagram: the reply carries the vehicle time
    # at which that setpoint was handled, however late this client or the simulator got the CPU.
    request = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                                             *[NAN] * 6)
    gcs.send(_pos(0.0, 0.0, -2.0), request)
    ack = gcs.wait_type("COMMAND_ACK", 2.0, lambda m: m.command == M.MAV_CMD_REQUEST_MESSAGE)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    t_last = gcs.wait_type("LOCAL_POSITION_NED", 2.0).time_boot_ms
    text = gcs.wait_type("STATUSTEXT", 5.0, lambda m: "offboard control lost" in m.text)
    assert text.severity == M.MAV_SEVERITY_CRITICAL
    t_fail = gcs.wait_type("LOCAL_POSITION_NED", 2.0).time_boot_ms
    assert 1900 <= t_fail - t_last <= 2400
    _heartbeat(gcs, lambda m: m.custom_mode == HOLD, 3.0)
    assert gcs.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    _heartbeat(gcs, lambda m: m.custom_mode == LAND, 2.0)
    _wait_disarmed(gcs, 10.0)


def test_mission_upload_download_clear_and_fly(gcs):
    home = gcs.wait_type("HOME_POSITION", 3.0)
    items = [
        (M.MAV_CMD_NAV_TAKEOFF, 0, 0, 2.0),
        (M.MAV_CMD_NAV_WAYPOINT, home.latitude + int(2.0 / 111_195 * 1e7), home.longitude, 2.0),
        (M.MAV_CMD_NAV_LAND, home.latitude + int(2.0 / 111_195 * 1e7), home.longitude, 0.0),
    ]
    gcs.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
    for seq, (cmd, lat, lon, alt) in enumerate(items):
        req = gcs.wait_type("MISSION_REQUEST_INT", 2.0)
        assert req.seq == seq
        gcs.send(
            M.MAVLink_mission_item_int_message(
                1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, int(seq == 0), 1, 0, 0.5, 0, NAN, lat, lon, alt, 0
            )
        )
    assert gcs.wait_type("MISSION_ACK", 2.0).type == M.MAV_MISSION_ACCEPTED
    gcs.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    assert gcs.wait_type("MISSION_COUNT", 2.0).count == 3
    gcs.send(M.MAVLink_mission_request_int_message(1, 1, 1, 0))
    item = gcs.wait_type("MISSION_ITEM_INT", 2.0)
    assert (item.seq, item.command, item.x) == (1, M.MAV_CMD_NAV_WAYPOINT, items[1][1])
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, [1, 4, 3]) == M.MAV_RESULT_ACCEPTED  # out of Land
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1]) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, [129, 4, 4]) == M.MAV_RESULT_ACCEPTED
    reached = set()
    deadline = gcs.sim_ms + 20 * SPEED * 1000.0
    wall_deadline = time.monotonic() + WALL_BACKSTOP + 400.0
    while len(reached) < 2 and gcs.sim_ms < deadline and time.monotonic() < wall_deadline:
        for m in gcs.recv(0.5):
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.add(m.seq)
    assert {0, 1} <= reached
    _wait_disarmed(gcs, 12.0)
    m = _local(gcs)
    assert abs(m.x - 2.0) < 0.4 and m.z > -0.05
    gcs.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    assert gcs.wait_type("MISSION_ACK", 2.0).type == M.MAV_MISSION_ACCEPTED
    gcs.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    assert gcs.wait_type("MISSION_COUNT", 2.0).count == 0
