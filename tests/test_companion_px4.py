"""The companion's and the simulator's PX4 modes against PX4's published encoding, and MAV_RESULT against
pymavlink's numbers."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

from sim.autopilot.heartbeat_modes import FlightMode as SimMode
from spgc_drone.companion.link import mavlink
from spgc_drone.companion.px4 import FlightMode, MavResult, px4_mode_name
from spgc_drone.companion.telemetry import TelemetryAssembler

# custom_mode of each mode as PX4's px4_custom_mode.h lays it out (main << 16 | sub << 24), written out here
# from the header, not from the code under test.
PX4_CUSTOM_MODE = {
    "MANUAL": 0x00010000, "ALTCTL": 0x00020000, "POSCTL": 0x00030000, "ACRO": 0x00050000,
    "OFFBOARD": 0x00060000, "STABILIZED": 0x00070000, "RATTITUDE": 0x00080000,
    "READY": 0x01040000, "TAKEOFF": 0x02040000, "HOLD": 0x03040000, "MISSION": 0x04040000,
    "RTL": 0x05040000, "LAND": 0x06040000, "FOLLOW_TARGET": 0x08040000, "ORBIT": 0x01030000,
}
# pymavlink's names where they differ from QGroundControl's and MAVSDK's
PYMAVLINK_NAME = {"HOLD": "LOITER", "FOLLOW_TARGET": "FOLLOWME"}


@pytest.mark.parametrize("mode", [m for m in FlightMode if m is not FlightMode.UNKNOWN])
def test_each_companion_mode_is_px4s_number(mode):
    assert mode.custom_mode == PX4_CUSTOM_MODE[mode.value]
    assert FlightMode.from_custom_mode(PX4_CUSTOM_MODE[mode.value]) is mode
    if mode is not FlightMode.READY:  # pymavlink names no AUTO.READY
        assert mavutil.interpret_px4_mode(0, mode.custom_mode) == PYMAVLINK_NAME.get(mode.value, mode.value)


@pytest.mark.parametrize("sim_mode", list(SimMode))
def test_each_simulated_mode_is_px4s_number(sim_mode):
    assert sim_mode.custom_mode == PX4_CUSTOM_MODE[sim_mode.name]
    assert SimMode.from_px4(*sim_mode.value) is sim_mode


def test_pymavlinks_mode_map_reads_back_by_name():
    """Every mode pymavlink's px4_map can request is one the companion names alike (RTGS aside: no name)."""
    names = {v: k for k, v in PYMAVLINK_NAME.items()}
    for name, (_, main, sub) in mavutil.px4_map.items():
        if name != "RTGS":
            assert FlightMode.from_custom_mode(main << 16 | sub << 24).value == names.get(name, name)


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
