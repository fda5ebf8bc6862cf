"""The companion's PX4 modes and MAV_RESULT against the simulator's encoding and pymavlink's numbers."""

from __future__ import annotations

import pytest

from sim.autopilot.heartbeat_modes import FlightMode as SimMode
from spgc_drone.companion.link import mavlink
from spgc_drone.companion.px4 import FlightMode, MavResult, px4_mode_name
from spgc_drone.companion.telemetry import TelemetryAssembler


@pytest.mark.parametrize("sim_mode", [m for m in SimMode if m is not SimMode.ORBIT])
def test_each_simulated_mode_reads_back_by_name(sim_mode):
    """What the simulator's heartbeat says is what the companion reads (HOLD is PX4's AUTO.LOITER)."""
    mode = FlightMode.from_custom_mode(sim_mode.custom_mode)
    assert mode.value == sim_mode.name
    assert mode.custom_mode == sim_mode.custom_mode


def test_unknown_modes_keep_their_numbers_in_messages():
    assert FlightMode.from_custom_mode(4 << 16 | 9 << 24) is FlightMode.UNKNOWN
    assert px4_mode_name(4 << 16 | 9 << 24) == "AUTO.9"
    assert px4_mode_name(12 << 16) == "MODE12"
    assert px4_mode_name(FlightMode.OFFBOARD.custom_mode) == "OFFBOARD"


def test_mav_result_numbers_are_mavlinks():
    known = {n[len("MAV_RESULT_"):]: v for n, v in vars(mavlink).items()
             if n.startswith("MAV_RESULT_") and n != "MAV_RESULT_ENUM_END"}
    assert known and set(known) <= {r.name for r in MavResult}
    for name, value in known.items():
        assert MavResult[name] == value
    assert MavResult.of(99) == 99 and MavResult.of(2) is MavResult.DENIED


def test_heartbeat_and_ack_become_enums():
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    asm = TelemetryAssembler()
    hb = mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                              mavlink.MAV_MODE_FLAG_SAFETY_ARMED, SimMode.LAND.custom_mode, 4)
    hb.pack(mav)
    asm.feed(mavlink.MAVLink(None).parse_char(hb.get_msgbuf()))
    assert asm.status.mode is FlightMode.LAND and asm.status.armed
    ack = mav.command_ack_encode(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_RESULT_DENIED)
    ack.pack(mav)
    asm.feed(mavlink.MAVLink(None).parse_char(ack.get_msgbuf()))
    assert asm.status.acks[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] is MavResult.DENIED
