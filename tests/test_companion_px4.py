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


def _trio_frames(mav, t_imu: int, t_odom: int, t_act: int) -> dict[str, bytes]:
    """HIGHRES_IMU, ODOMETRY and ACTUATOR_OUTPUT_STATUS on the wire, each with its own time_usec (us)."""
    cov = [float("nan")] + [0.0] * 20
    msgs = {
        "imu": mav.highres_imu_encode(t_imu, 0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 1013.0, 0.0, 0.0, 20.0,
                                      0x1FFF, 0),
        "odom": mav.odometry_encode(t_odom, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
                                    1e-6 * t_odom, 0.0, -2.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                    cov, cov, 0, mavlink.MAV_ESTIMATOR_TYPE_VIO, 100),
        "act": mav.actuator_output_status_encode(t_act, 15, [700.0] * 4 + [0.0] * 28),
    }
    return {k: m.pack(mav) for k, m in msgs.items()}


def _feed(asm, frame: bytes):
    return asm.feed(mavlink.MAVLink(None).parse_char(frame))


def test_a_px4s_streams_with_their_own_timestamps_make_measurements_at_the_newest():
    # A real PX4 stamps each stream with its own uORB topic's time: the three never share a time_usec.
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    asm = TelemetryAssembler()
    times = []
    for k in range(20):
        base = 4000 * k
        f = _trio_frames(mav, base, base + 1300, base + 2600)
        for name in ("imu", "odom", "act"):
            m = _feed(asm, f[name])
            if m is not None:
                times.append(round(m.t * 1e6))
                assert name == "act" and m.p[0] == pytest.approx(1e-6 * (base + 1300))
    assert not asm.stamped_alike
    assert times == [4000 * k + 2600 for k in range(20)]  # one a period, at the newest of the three


def test_a_trio_stamped_alike_makes_a_measurement_only_when_complete():
    # The simulator stamps a step's three alike: a lost datagram skips that step, it never mixes two.
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    asm = TelemetryAssembler()
    got = []
    for k in range(6):
        f = _trio_frames(mav, 1000 * k, 1000 * k, 1000 * k)
        for name in ("imu", "odom", "act"):
            if k == 3 and name == "odom":
                continue  # lost
            m = _feed(asm, f[name])
            if m is not None:
                got.append((round(m.t * 1e6), name))
    assert asm.stamped_alike
    assert got == [(0, "act"), (1000, "act"), (2000, "act"), (4000, "act"), (5000, "act")]


def test_a_real_time_flight_on_streams_stamped_as_a_px4_stamps_them_passes(tmp_path):
    """The simulator stamps ODOMETRY 1 ms and ACTUATOR_OUTPUT_STATUS 2 ms before HIGHRES_IMU (SIM_STAMP_SKEW_US), as
    a PX4's topics each carry their own time: the companion still gets its measurements and flies the whole hop."""
    from conftest import flight_stack_priority
    from test_realtime_streams import SHORT_HOP

    from spgc_drone.companion.run import EXIT_OK, FlyRequest, fly_mission
    from spgc_drone.log.mavstream import iter_mavlink
    from spgc_drone.log.reader import open_log

    mission = tmp_path / "rt_hop.yaml"
    mission.write_text(SHORT_HOP)
    with flight_stack_priority():
        out = fly_mission(FlyRequest(mission=str(mission), lockstep=False, quiet=True, log_dir=str(tmp_path),
                                     sim_args=("--param", "SIM_STAMP_SKEW_US=1000")))
    assert out.exit_code == EXIT_OK, out.error
    assert out.report is not None and out.report.verdict == "PASS"
    stamps: dict[str, list[int]] = {}
    for rec in iter_mavlink(open_log(out.log_path), ("in",), types={"HIGHRES_IMU", "ODOMETRY",
                                                                     "ACTUATOR_OUTPUT_STATUS"}):
        if rec.msg.get_srcComponent() == 1:
            stamps.setdefault(rec.msg.get_type(), []).append(rec.msg.time_usec)
    imu, odom, act = (set(stamps[k][-200:]) for k in ("HIGHRES_IMU", "ODOMETRY", "ACTUATOR_OUTPUT_STATUS"))
    assert imu.isdisjoint(odom) and imu.isdisjoint(act)  # no time_usec shared: never stamped alike
    assert {t - 1000 for t in imu} & odom and {t - 2000 for t in imu} & act
