"""Telemetry is lost when no complete measurement comes, whatever else does; a real autopilot is flown in real time.

The companion's clock of telemetry runs from the last complete measurement (HIGHRES_IMU + ODOMETRY +
ACTUATOR_OUTPUT_STATUS), not from the last frame: heartbeats from an autopilot whose estimator died do not keep
a flight alive. The simulator drops one fast stream from a sim time on (SIM_DROP_MSG_ID, SIM_DROP_AT) and
refuses SET_MESSAGE_INTERVAL (SIM_REFUSE_INTERVAL): real processes, real UDP, real logs.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import flight_stack_priority
from test_realtime_streams import SHORT_HOP

from spgc_drone.companion.launcher import start_sim
from spgc_drone.companion.link import mavlink
from spgc_drone.companion.measurewatch import MeasurementWatch
from spgc_drone.companion.run import EXIT_ABORTED, FlyRequest, fly_mission, resolve_connection
from spgc_drone.log import events as ev
from spgc_drone.log.mavstream import iter_mavlink
from spgc_drone.log.reader import open_log
from spgc_drone.mission import MissionError, load_mission

M = mavlink
ODOMETRY_ID = M.MAVLINK_MSG_ID_ODOMETRY
HOVER = Path(__file__).resolve().parents[1] / "missions" / "hover.yaml"


def _hop(tmp_path: Path, extra: str = "") -> str:
    path = tmp_path / "rt_hop.yaml"
    path.write_text(SHORT_HOP + extra)
    return str(path)


def _drop(mid: int, at: float) -> tuple[str, ...]:
    return ("--param", f"SIM_DROP_MSG_ID={mid}", "--param", f"SIM_DROP_AT={at:g}")


def _texts(out) -> list[str]:
    return [e.text for e in open_log(out.log_path).events]


# -- the watch, message by message (real MAVLink messages, explicit wall times) ---------------------------

def _msgs(*names: str, truth: bool = False) -> list:
    mav = M.MAVLink(None, srcSystem=1, srcComponent=25 if truth else 1)
    made = {"HEARTBEAT": lambda: M.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3),
            "HIGHRES_IMU": lambda: M.MAVLink_highres_imu_message(0, *[0.0] * 13, 0, 0),
            "ODOMETRY": lambda: M.MAVLink_odometry_message(0, 1, 8, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0,
                                                          0.0, 0.0, 0.0, 0.0, 0.0, [0.0] * 21, [0.0] * 21, 0, 0,
                                                          0),
            "ACTUATOR_OUTPUT_STATUS": lambda: M.MAVLink_actuator_output_status_message(0, 15, [0.0] * 32)}
    return [mav.decode(bytearray(made[n]().pack(mav))) for n in names]


def test_heartbeats_without_a_measurement_end_the_wait_and_name_what_is_missing():
    w = MeasurementWatch(0.0, connect_timeout=60.0, first_timeout=10.0, timeout=2.0)
    assert w.expired(59.0, "connect") is None
    w.batch(5.0, _msgs("HEARTBEAT", "HIGHRES_IMU"), False)
    w.batch(6.0, _msgs("ODOMETRY", truth=True), False)  # the simulator's ground truth is no measurement
    assert w.expired(15.0, "connect") is None  # 10 s from the first frame
    why = w.expired(15.1, "connect")
    assert why is not None and why.startswith("no complete measurement in 10.0 s since the autopilot answered")
    assert "no ODOMETRY and ACTUATOR_OUTPUT_STATUS (heartbeats and HIGHRES_IMU came)" in why


def test_a_stream_that_stops_mid_flight_is_telemetry_lost_though_heartbeats_go_on():
    w = MeasurementWatch(0.0, connect_timeout=60.0, first_timeout=10.0, timeout=2.0)
    w.batch(0.1, _msgs("HIGHRES_IMU", "ODOMETRY", "ACTUATOR_OUTPUT_STATUS"), True)
    for k in range(1, 30):  # heartbeats and two of the three, every 0.1 s
        w.batch(0.1 + 0.1 * k, _msgs("HEARTBEAT", "HIGHRES_IMU", "ACTUATOR_OUTPUT_STATUS"), False)
        assert w.expired(0.1 + 0.1 * k, "track") is None or k > 20
    why = w.expired(2.2, "track")
    assert why is not None and why.startswith("telemetry lost for 2.0 s in phase track: no ODOMETRY")
    assert "(heartbeats, HIGHRES_IMU and ACTUATOR_OUTPUT_STATUS came)" in why
    w.batch(2.3, _msgs("HIGHRES_IMU", "ODOMETRY", "ACTUATOR_OUTPUT_STATUS"), True)  # a measurement resets it
    assert w.expired(4.2, "track") is None


def test_all_three_without_a_complete_measurement_and_nothing_at_all_are_told_apart():
    w = MeasurementWatch(0.0, connect_timeout=60.0, first_timeout=1.0, timeout=2.0)
    w.batch(0.5, _msgs("HIGHRES_IMU", "ODOMETRY", "ACTUATOR_OUTPUT_STATUS"), False)  # stamps never renewed alike
    why = w.expired(2.6, "connect")  # first_timeout is at least the telemetry timeout
    assert why is not None and "came but never made a complete measurement" in why
    silent = MeasurementWatch(0.0, connect_timeout=1.0, first_timeout=10.0, timeout=2.0)
    assert (silent.expired(1.1, "connect") or "").startswith("no autopilot answered in 1.0 s: nothing received")
    quiet = MeasurementWatch(0.0, connect_timeout=60.0, first_timeout=10.0, timeout=2.0)
    quiet.batch(0.1, _msgs("HIGHRES_IMU", "ODOMETRY", "ACTUATOR_OUTPUT_STATUS"), True)
    assert (quiet.expired(2.2, "hold") or "").startswith("telemetry lost for 2.0 s in phase hold: nothing received")


# -- real processes ---------------------------------------------------------------------------------------

def test_a_simulator_that_never_sends_odometry_ends_the_flight_at_preflight_naming_it(tmp_path):
    """Lockstep: the simulator repeats its first batch (heartbeat, IMU, outputs, no ODOMETRY) until a setpoint
    comes, which none does: the companion gives up after the first-measurement limit, never armed."""
    out = fly_mission(FlyRequest(mission=_hop(tmp_path), lockstep=True, quiet=True, log_dir=str(tmp_path),
                                 telemetry_timeout=2.0, sim_args=_drop(ODOMETRY_ID, 0.0)))
    assert out.exit_code == EXIT_ABORTED
    assert out.error.startswith("no complete measurement in 10.0 s since the autopilot answered"), out.error
    assert "no ODOMETRY (heartbeats, HIGHRES_IMU and ACTUATOR_OUTPUT_STATUS came)" in out.error
    assert out.report is not None and out.report.verdict == "INCOMPLETE"
    texts = _texts(out)
    assert ev.ARMED not in texts and texts[-1].startswith(f"{ev.FLIGHT_END}: aborted: no complete measurement")
    assert any(t.startswith(f"{ev.FAILSAFE}: no complete measurement") for t in texts)


def test_the_first_measurement_limit_comes_from_the_mission_and_the_flag_overrides_it(tmp_path):
    """A real simulator that never streams ODOMETRY: the mission's connection.measurement_timeout sets how long
    the unarmed companion waits, and --measurement-timeout (FlyRequest.measurement_timeout) wins over it."""
    mission = _hop(tmp_path, "connection: {measurement_timeout: 3}\n")
    by_key = fly_mission(FlyRequest(mission=mission, lockstep=True, quiet=True, log_dir=str(tmp_path),
                                    telemetry_timeout=1.0, sim_args=_drop(ODOMETRY_ID, 0.0)))
    assert by_key.exit_code == EXIT_ABORTED
    assert by_key.error.startswith("no complete measurement in 3.0 s since the autopilot answered"), by_key.error
    by_flag = fly_mission(FlyRequest(mission=mission, lockstep=True, quiet=True, log_dir=str(tmp_path),
                                     telemetry_timeout=1.0, measurement_timeout=1.5,
                                     sim_args=_drop(ODOMETRY_ID, 0.0)))
    assert by_flag.error.startswith("no complete measurement in 1.5 s since the autopilot answered"), by_flag.error
    assert ev.ARMED not in _texts(by_flag)


@pytest.mark.parametrize(("value", "expected"), [("0", "a positive time (s)"), ("-2", "a positive time (s)"),
                                                 (".nan", "a finite number")])
def test_a_measurement_timeout_that_is_not_a_positive_time_is_refused_with_its_line(tmp_path, value, expected):
    path = _hop(tmp_path, f"connection:\n  lockstep: true\n  measurement_timeout: {value}\n")
    with pytest.raises(MissionError) as err:
        load_mission(path)
    text = str(err.value)
    assert "rt_hop.yaml:18: connection.measurement_timeout" in text, text
    assert f"expected {expected}" in text, text


def test_the_measurement_timeout_flag_refuses_a_time_that_is_not_positive(capsys):
    from spgc_drone.cli import main

    assert main(["fly", str(HOVER), "--measurement-timeout", "0"]) == 2
    assert "--measurement-timeout: expected a positive number of seconds, found 0.0" in capsys.readouterr().err


def _after_last_odometry(out) -> tuple[list[str], int]:
    """The messages the companion received after the autopilot's last ODOMETRY, and the setpoints it sent."""
    came: list[str] = []
    setpoints = 0
    for rec in iter_mavlink(open_log(out.log_path)):
        if rec.msg is None or rec.msg.get_srcComponent() == 25:
            continue
        name = rec.msg.get_type()
        if rec.direction == "in" and name == "ODOMETRY":
            came, setpoints = [], 0
        elif rec.direction == "in":
            came.append(name)
        elif name == "SET_ACTUATOR_CONTROL_TARGET":
            setpoints += 1
    return came, setpoints


def test_odometry_that_stops_in_a_lockstep_flight_ends_it_within_the_timeout(tmp_path):
    out = fly_mission(FlyRequest(mission=_hop(tmp_path), lockstep=True, quiet=True, log_dir=str(tmp_path),
                                 telemetry_timeout=2.0, sim_args=_drop(ODOMETRY_ID, 3.0)))
    assert out.exit_code == EXIT_ABORTED
    assert out.error.startswith("telemetry lost for 2.0 s in phase takeoff: no ODOMETRY"), out.error
    assert out.report is not None and out.report.verdict != "PASS"
    assert out.flight is not None and out.flight.outcome == "aborted" and 2.99 <= out.flight.sim_time < 3.0
    texts = _texts(out)
    assert ev.ARMED in texts and texts[-1].startswith(f"{ev.FLIGHT_END}: aborted: telemetry lost")
    came, setpoints = _after_last_odometry(out)
    assert "HIGHRES_IMU" in came and setpoints <= 1  # the last measurement's own setpoint at most


def test_odometry_that_stops_in_real_time_while_heartbeats_go_on_is_telemetry_lost(tmp_path):
    """The estimator dies at t = 3 s: the autopilot keeps sending heartbeats, the IMU and its outputs. The
    companion stops commanding after the telemetry timeout, naming ODOMETRY, and the verdict is no PASS."""
    with flight_stack_priority():
        out = fly_mission(FlyRequest(mission=_hop(tmp_path), lockstep=False, quiet=True, log_dir=str(tmp_path),
                                     telemetry_timeout=2.0, sim_args=_drop(ODOMETRY_ID, 3.0)))
    assert out.exit_code == EXIT_ABORTED
    assert out.error.startswith("telemetry lost for 2.0 s in phase "), out.error
    assert "no ODOMETRY (heartbeats, HIGHRES_IMU and ACTUATOR_OUTPUT_STATUS came)" in out.error
    assert out.report is not None and out.report.verdict != "PASS"
    assert "flight ended aborted" in out.report.text()
    texts = _texts(out)
    assert ev.ARMED in texts
    assert any(t.startswith(f"{ev.FAILSAFE}: telemetry lost") and "no ODOMETRY" in t for t in texts)
    came, setpoints = _after_last_odometry(out)
    assert came.count("HEARTBEAT") >= 1 and came.count("HIGHRES_IMU") > 100  # 2 s of them came on
    assert setpoints <= 1


def test_an_autopilot_that_refuses_the_stream_keeps_the_vehicle_on_the_ground(tmp_path):
    """--connect to a real-time simulator (no --realtime: a real autopilot is flown in real time) that answers
    SET_MESSAGE_INTERVAL with MAV_RESULT_DENIED: exit 4 before arming, naming the stream."""
    with flight_stack_priority():
        sim = start_sim(_hop(tmp_path), lockstep=False, extra=["--param", "SIM_REFUSE_INTERVAL=1"])
        try:
            out = fly_mission(FlyRequest(mission=_hop(tmp_path), connect=sim.url, quiet=True, log_dir=str(tmp_path)))
        finally:
            sim.stop()
    assert out.exit_code == EXIT_ABORTED
    assert out.error.startswith("the autopilot refused SET_MESSAGE_INTERVAL for HIGHRES_IMU at 250 Hz"), out.error
    assert "MAV_RESULT DENIED" in out.error
    log = open_log(out.log_path)
    assert log.metadata["lockstep"] is False and log.metadata["connect"] == sim.url
    texts = [e.text for e in log.events]
    assert ev.ARMED not in texts and not any(t.startswith("autopilot: Armed") for t in texts)
    assert out.report is not None and out.report.verdict != "PASS"


# -- which links are step-locked --------------------------------------------------------------------------

@pytest.mark.parametrize(("block", "connect", "flag", "lockstep"), [
    ("connection: {lockstep: true}", None, None, True),  # the bundled simulator: the mission's key
    ("", None, None, True),  # ... step-locked by default
    ("connection: {lockstep: false}", None, None, False),
    ("connection: {lockstep: true}", "udpin://127.0.0.1:14540", None, False),  # --connect: real time
    ("", "udpin://127.0.0.1:14540", None, False),
    ("connection: {lockstep: true}", "udpin://127.0.0.1:14540", True, True),  # --lockstep
    ("connection: {url: 'udpin://127.0.0.1:14540'}", None, None, False),  # a url without lockstep: real time
    ("connection: {url: 'udpin://127.0.0.1:14540', lockstep: true}", None, None, True),  # a block meant for it
    ("connection: {url: 'udpin://127.0.0.1:14540', lockstep: true}", "udpin://127.0.0.1:14550", None, True),
    ("connection: {url: 'udpin://127.0.0.1:14540', lockstep: true}", None, False, False),  # --realtime
])
def test_connect_flies_in_real_time_unless_told(tmp_path, block, connect, flag, lockstep):
    path = tmp_path / "m.yaml"
    path.write_text(HOVER.read_text().replace("connection: {lockstep: true}\n", block + "\n" if block else ""))
    mission = load_mission(path)
    assert resolve_connection(FlyRequest(mission="", connect=connect, lockstep=flag), mission)[1] is lockstep


def test_sigterm_while_no_measurement_comes_ends_the_wait_at_once(tmp_path):
    """Before arming, with heartbeats but no measurement, SIGTERM stops `spgc fly` now (exit 5, interrupted), not
    after the first-measurement limit (which would be exit 4): there is nothing to land."""
    import signal as sig
    import subprocess
    import sys
    import time

    from spgc_drone.companion.run import EXIT_INCOMPLETE

    sim = start_sim(_hop(tmp_path), lockstep=True, extra=list(_drop(ODOMETRY_ID, 0.0)))
    try:
        proc = subprocess.Popen([sys.executable, "-m", "spgc_drone", "fly", _hop(tmp_path), "--connect", sim.url,
                                 "--lockstep", "--log-dir", str(tmp_path), "--no-priority"],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            assert proc.stdout is not None
            for line in proc.stdout:
                if line.startswith("connecting to"):
                    break
            time.sleep(1.0)  # into the flight loop (its signal handlers are set right after the line)
            proc.send_signal(sig.SIGTERM)
            output, _ = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
    finally:
        sim.stop()
    assert proc.returncode == EXIT_INCOMPLETE, output
    texts = [e.text for e in open_log(next(tmp_path.glob("*.mcap"))).events]
    assert texts[-1].startswith(f"{ev.FLIGHT_END}: interrupted: interrupted by SIGTERM"), texts
    assert ev.ARMED not in texts and not any("no complete measurement" in t for t in texts)
