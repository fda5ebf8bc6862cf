"""PX4 behaviour of the simulator's autopilot, through its real protocol code in-process (sim time, no sockets).

Each test builds the Server as ``python -m sim`` does and talks pymavlink to it through in-memory queues.
"""

from __future__ import annotations

import math

import pytest

from sim.autopilot.heartbeat_modes import FlightMode
from sim.autopilot.inprocess_peer import InProcessPeer
from sim.autopilot.transport import mavlink

M = mavlink
NAN = math.nan
OFFBOARD_CUSTOM = 6 << 16


def _pos_sp(x: float, y: float, z: float) -> M.MAVLink_message:
    return M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, 2552, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0
    )


def _takeoff(peer: InProcessPeer, alt: float = 3.0) -> None:
    peer.ap.params.set("MIS_TAKEOFF_ALT", alt)
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(22) == M.MAV_RESULT_ACCEPTED
    assert peer.run(15.0, lambda: peer.ap.mode is FlightMode.HOLD and -peer.ap.state.p[2] > alt - 0.3)


def test_set_mode_message_is_do_set_mode_and_a_mavros_offboard_takeoff_climbs():
    peer = InProcessPeer()
    peer.stream = _pos_sp(0.0, 0.0, -2.0)
    peer.run(1.0)  # MAVROS's tutorial streams setpoints before asking for OFFBOARD
    peer.send(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD_CUSTOM))
    acks = peer.take("COMMAND_ACK")
    assert [(a.command, a.result) for a in acks] == [(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_ACCEPTED)]
    assert acks[0].target_system == 255 and acks[0].target_component == 190
    assert peer.ap.mode is FlightMode.OFFBOARD
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.run(8.0, lambda: -peer.ap.state.p[2] > 1.9)
    hb = peer.take("HEARTBEAT")[-1]
    assert hb.custom_mode == OFFBOARD_CUSTOM and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_set_mode_refusals_are_acked_like_do_set_mode():
    peer = InProcessPeer()
    _takeoff(peer, 2.0)
    # Armed, no setpoints: PX4 refuses OFFBOARD with TEMPORARILY_REJECTED and says why.
    peer.send(M.MAVLink_set_mode_message(1, 1 | 128, OFFBOARD_CUSTOM))
    ack = peer.take("COMMAND_ACK")[-1]
    assert ack.command == M.MAV_CMD_DO_SET_MODE and ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
    peer.run(0.1)
    assert any("offboard" in t for t in peer.texts())
    # RTL through SET_MODE (main 4, sub 5).
    peer.send(M.MAVLink_set_mode_message(1, 1 | 128, (4 << 16) | (5 << 24)))
    assert peer.take("COMMAND_ACK")[-1].result == M.MAV_RESULT_ACCEPTED and peer.ap.mode is FlightMode.RTL
    # A SET_MODE for another vehicle is not ours.
    peer.send(M.MAVLink_set_mode_message(7, 1, (4 << 16) | (3 << 24)))
    assert not peer.take("COMMAND_ACK") and peer.ap.mode is FlightMode.RTL


@pytest.mark.parametrize("base", [0, 1])
def test_set_mode_without_custom_bit_is_unsupported_as_px4(base):
    peer = InProcessPeer()
    peer.send(M.MAVLink_set_mode_message(1, base, (4 << 16) | (3 << 24) if base else 0))
    ack = peer.take("COMMAND_ACK")[-1]
    assert ack.result == (M.MAV_RESULT_ACCEPTED if base else M.MAV_RESULT_UNSUPPORTED)
