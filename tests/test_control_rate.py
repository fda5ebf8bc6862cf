"""A real-time flight's law runs at the control rate it was built for, and asks the autopilot for it.

In lockstep the law runs at the physics step; in real time (and over --connect) at a control rate (default
250 Hz) that the companion requests with SET_MESSAGE_INTERVAL before arming and measures; an autopilot that
streams slower keeps the vehicle on the ground. The flights are real: `python -m sim` paced to the wall clock
on free loopback ports, the companion over UDP, MCAP logs read back.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import flight_stack_priority
from test_realtime_streams import SHORT_HOP

from sim.autopilot.telemetry import FAST_IDS, Streams
from spgc_drone.companion.codec import mavlink
from spgc_drone.companion.command import Command
from spgc_drone.companion.replay import ReplayLink, replay_log
from spgc_drone.companion.run import EXIT_ABORTED, EXIT_BAD_MISSION, EXIT_OK, FlyRequest, fly_mission
from spgc_drone.companion.streamrate import DEFAULT_CONTROL_RATE_HZ, StreamRequest, control_rate
from spgc_drone.companion.telemetry import TelemetryAssembler
from spgc_drone.control.config import controller_preset
from spgc_drone.control.quad import loop_derived_cap
from spgc_drone.log import events as ev
from spgc_drone.log.coverage import law_period
from spgc_drone.log.reader import open_log
from spgc_drone.log.theorem import _loop_derived_cap
from spgc_drone.mission import MissionError
from spgc_drone.mission.limits import control_rate_problem
from spgc_drone.mission.loader import mission_from_text

M = mavlink
MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def _hop(tmp_path, extra: str = ""):
    mission = tmp_path / "rt_hop.yaml"
    mission.write_text(SHORT_HOP + extra)
    return str(mission)


# -- the rate and its checks -----------------------------------------------------------------------------------

def test_the_control_rate_is_the_physics_rate_in_lockstep_and_250_hz_in_real_time():
    assert control_rate(True, 1000.0, 100.0) == 1000.0
    assert control_rate(False, 1000.0, None) == DEFAULT_CONTROL_RATE_HZ == 250.0
    assert control_rate(False, 1000.0, 100.0) == 100.0
    assert control_rate_problem(250.0, 1000.0) is None and control_rate_problem(1000.0, 1000.0) is None
    assert "divides" in control_rate_problem(300.0, 1000.0)
    assert "from 10 Hz" in control_rate_problem(2000.0, 1000.0) and "from 10 Hz" in control_rate_problem(5.0, 1000.0)


def test_a_mission_control_rate_that_no_physics_step_fits_is_refused_with_its_line():
    text = SHORT_HOP + "connection: {lockstep: false,\n  control_rate_hz: 300}\n"
    with pytest.raises(MissionError) as err:
        mission_from_text(text, "hop.yaml")
    line = SHORT_HOP.count("\n") + 2
    assert err.value.line == line and "connection.control_rate_hz" in str(err.value) and "300" in str(err.value)
    ok = mission_from_text(SHORT_HOP + "connection: {lockstep: false, control_rate_hz: 100}\n", "hop.yaml")
    assert ok.connection.control_rate_hz == 100.0


def test_a_control_rate_flag_on_a_lockstep_flight_is_refused_before_anything_runs(tmp_path):
    out = fly_mission(FlyRequest(mission=_hop(tmp_path), control_rate_hz=250.0, quiet=True, log_dir=str(tmp_path)))
    assert out.exit_code == EXIT_BAD_MISSION and "lockstep" in out.error and out.log_path is None
    out = fly_mission(FlyRequest(mission=_hop(tmp_path), lockstep=False, control_rate_hz=300.0, quiet=True,
                                 log_dir=str(tmp_path)))
    assert out.exit_code == EXIT_BAD_MISSION and "divides" in out.error and out.log_path is None


def test_the_law_period_is_the_logged_control_rate_else_the_physics_rate():
    old = {"parameters": {"sim": {"rate_hz": 1000.0}}}
    assert law_period(old) == pytest.approx(1e-3)
    assert law_period({**old, "control_rate_hz": 250.0}) == pytest.approx(4e-3)


def test_a_fast_message_retimed_alone_keeps_the_trio_on_one_time_usec():
    """The companion asks for each message in turn, steps apart: the three still meet on every sample."""
    streams = Streams(lockstep=False, fast_rate_hz=100.0)
    times: dict[int, list[float]] = {mid: [] for mid in FAST_IDS}
    asks = {21: FAST_IDS[0], 37: FAST_IDS[1], 50: FAST_IDS[2]}  # the steps each request is handled at
    for k in range(1, 400):
        t = k * 1e-3
        if k in asks:
            assert streams.set_interval(asks[k], 4000)
        for mid in streams.due(t):
            if mid in times:
                times[mid].append(round(t, 6))
    after = [set(x for x in v if x > 0.06) for v in times.values()]
    assert after[0] == after[1] == after[2]  # one grid for the three once all are re-timed
    grid = sorted(after[0])
    assert len(grid) > 70 and np.allclose(np.diff(grid), 4e-3)
    # while they were re-timed one by one, complete samples (all three at one time) kept coming
    both = set(times[FAST_IDS[0]]) & set(times[FAST_IDS[1]]) & set(times[FAST_IDS[2]])
    assert any(0.02 < t < 0.06 for t in both)


# -- real-time flights -------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fast_loop_flight(tmp_path_factory):
    """A real-time `fast-loop` hop whose simulator starts streaming at 100 Hz: the companion asks for 250."""
    tmp = tmp_path_factory.mktemp("rate")
    with flight_stack_priority():
        out = fly_mission(FlyRequest(mission=_hop(tmp), lockstep=False, preset="fast-loop", quiet=True,
                                     log_dir=str(tmp), telemetry_timeout=10.0, sim_args=("--telemetry-rate", "100")))
    return out


def test_a_real_time_flight_runs_the_law_at_250_hz_with_its_cap(fast_loop_flight):
    out = fast_loop_flight
    assert out.exit_code == EXIT_OK, (out.error, out.report.text() if out.report else "")
    log = open_log(out.log_path)
    meta = log.metadata
    assert meta["control_rate_hz"] == 250.0 and meta["lockstep"] is False
    cap_250, cap_1k = (loop_derived_cap(controller_preset("fast-loop"), r) for r in (250.0, 1000.0))
    assert abs(cap_250 - cap_1k) > 5.0  # the preset's cap depends on the rate
    assert meta["controller_P_max"] == pytest.approx(cap_250, rel=1e-12)
    ctrl = out.report.control
    assert ctrl is not None and ctrl.T is not None and abs(ctrl.T - 4e-3) < 1e-12
    line = ctrl.line()
    assert line in out.report.text()
    if ctrl.held:  # every step at T: the line says so
        assert "4.000 ms at all" in line and "the law's period T" in line
    else:
        assert "T = 4.000 ms" in line
    # The simulator was started at 100 Hz: the request reached it, the controller ran at 250 Hz.
    t = np.asarray(log.series("/control/position")["t"])
    assert np.median(np.diff(t)) == pytest.approx(4e-3, abs=1e-4)
    texts = [e.text for e in log.events]
    asked = [x for x in texts if x.startswith("measurement stream asked at 250 Hz")]
    assert len(asked) == 1 and "HIGHRES_IMU 250.0 Hz" in asked[0] and "ODOMETRY 250.0 Hz" in asked[0]
    assert texts.index(asked[0]) < texts.index(ev.ARMED)
    dec = mavlink.MAVLink(None)
    sent = [m for raw in log.mavlink("out").frames for m in (dec.parse_buffer(raw) or [])
            if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert {(int(m.param1), int(m.param2)) for m in sent} == {(mid, 4000) for mid in FAST_IDS}


def test_the_replay_of_a_real_time_flight_rebuilds_the_law_at_its_logged_rate(fast_loop_flight):
    res = replay_log(fast_loop_flight.log_path)
    assert res.bit_identical, res.text()
    assert res.frames_compared > 1000


def test_an_autopilot_that_streams_slower_than_the_law_keeps_the_vehicle_on_the_ground(tmp_path):
    """A link that honours at most 100 Hz accepts the request and streams slower: the companion does not arm."""
    with flight_stack_priority():
        out = fly_mission(FlyRequest(mission=_hop(tmp_path), lockstep=False, quiet=True, log_dir=str(tmp_path),
                                     telemetry_timeout=10.0, sim_args=("--param", "SIM_MAX_STREAM_HZ=100")))
    assert out.exit_code == EXIT_ABORTED
    assert "slower than asked" in out.error and "asked 250 Hz" in out.error and "seen 100.0 Hz" in out.error
    assert any(name in out.error for name in ("HIGHRES_IMU", "ODOMETRY", "ACTUATOR_OUTPUT_STATUS"))
    assert out.report is not None and out.report.verdict != "PASS"
    texts = [e.text for e in open_log(out.log_path).events]
    assert ev.ARMED not in texts and not any(t.startswith("autopilot: Armed") for t in texts)
    assert texts[-1].startswith(f"{ev.FLIGHT_END}: aborted: the autopilot streams")


# -- the request and the check, message by message (real MAVLink messages, the companion's own link codec) ----

def _trio(t_us: int) -> list:
    return [M.MAVLink_highres_imu_message(t_us, *[0.0] * 13, 0, 0),
            M.MAVLink_odometry_message(t_us, 1, 8, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                       [0.0] * 21, [0.0] * 21, 0, 0, 0),
            M.MAVLink_actuator_output_status_message(t_us, 15, [0.0] * 32)]


class _Autopilot:
    """The companion's side of the exchange: its StreamRequest on a link that keeps what it sends, and the ACKs
    and samples an autopilot would answer with, fed through the companion's telemetry assembler."""

    def __init__(self, rate_hz: float = 250.0) -> None:
        self.link = ReplayLink([])
        self.asm = TelemetryAssembler()
        self.req = StreamRequest(Command(self.link, self.asm.status, 1.0), rate_hz)
        self.t = 0.0

    def asked(self) -> list[tuple[int, int]]:
        dec = M.MAVLink(None)
        msgs = [m for raw in self.link.sent for m in (dec.parse_buffer(raw) or [])]
        return [(int(m.param1), int(m.param2)) for m in msgs if m.command == M.MAV_CMD_SET_MESSAGE_INTERVAL]

    def ack(self, result: int) -> None:
        self.asm.feed(M.MAVLink_command_ack_message(M.MAV_CMD_SET_MESSAGE_INTERVAL, result, 0, 0, 255, 191))

    def step(self, dt: float = 0.004) -> tuple[str, str]:
        self.t += dt
        return self.req.step(self.t)

    def stream(self, interval_us: int, seconds: float, ids=FAST_IDS) -> tuple[str, str]:
        state = ("wait", "")
        t_us = int(round(self.t * 1e6))
        while state[0] == "wait" and t_us < (self.t + seconds) * 1e6:
            t_us += interval_us
            for msg in _trio(t_us):
                if msg.get_msgId() in ids:
                    self.req.feed(msg)
            state = self.req.step(t_us * 1e-6)
        return state


def test_each_message_is_asked_for_in_turn_and_a_refusal_names_it():
    ap = _Autopilot()
    assert ap.step() == ("wait", "") and ap.asked() == [(FAST_IDS[0], 4000)]
    ap.ack(M.MAV_RESULT_TEMPORARILY_REJECTED)
    assert ap.step() == ("wait", "") and len(ap.asked()) == 1  # retried after a second, not at once
    for _ in range(300):
        ap.step()
    assert ap.asked() == [(FAST_IDS[0], 4000)] * 2
    ap.ack(M.MAV_RESULT_ACCEPTED)
    assert ap.step() == ("wait", "") and ap.asked()[-1] == (FAST_IDS[1], 4000)
    ap.ack(M.MAV_RESULT_DENIED)
    state, why = ap.step()
    assert state == "refused" and "ODOMETRY" in why and "250 Hz" in why and "DENIED" in why


def test_an_autopilot_that_does_not_answer_is_refused():
    ap = _Autopilot()
    state = ap.step()
    while state[0] == "wait" and ap.t < 10.0:
        state = ap.step(0.01)
    assert state[0] == "refused" and "did not answer" in state[1] and "HIGHRES_IMU" in state[1]
    assert 5.0 < ap.t < 5.1


def _accepted(ap: _Autopilot) -> None:
    for _ in FAST_IDS:
        ap.step()
        ap.ack(M.MAV_RESULT_ACCEPTED)
    assert ap.step() == ("wait", "") and ap.req.measuring


def test_the_measured_stream_is_judged_against_the_law_period():
    ap = _Autopilot()
    _accepted(ap)
    state, text = ap.stream(4000, 1.0)
    assert state == "ok" and "HIGHRES_IMU 250.0 Hz" in text and "faster" not in text
    slow = _Autopilot()
    _accepted(slow)
    state, why = slow.stream(10_000, 3.0)
    assert state == "refused" and "asked 250 Hz, seen 100.0 Hz" in why and "HIGHRES_IMU" in why
    fast = _Autopilot(100.0)
    _accepted(fast)
    state, text = fast.stream(4000, 1.0)
    assert state == "ok" and "faster than asked" in text
    missing = _Autopilot()
    _accepted(missing)
    state, why = missing.stream(4000, 3.0, ids=FAST_IDS[:2])  # no ACTUATOR_OUTPUT_STATUS at all
    assert state == "refused" and "ACTUATOR_OUTPUT_STATUS" in why and "seen none" in why


def test_the_theorem_check_recomputes_a_cap_at_the_logged_control_rate():
    meta = {"parameters": {"sim": {"rate_hz": 1000.0}}, "control_rate_hz": 250.0}
    cap = _loop_derived_cap(meta, "fast-loop")
    assert cap == pytest.approx(loop_derived_cap(controller_preset("fast-loop"), 250.0), rel=1e-12)
    assert _loop_derived_cap({"parameters": meta["parameters"]}, "fast-loop") == pytest.approx(
        loop_derived_cap(controller_preset("fast-loop"), 1000.0), rel=1e-12)


def test_the_control_rate_flag_needs_a_real_time_link(tmp_path):
    out = subprocess.run([sys.executable, "-m", "spgc_drone", "fly", str(MISSIONS / "hover.yaml"), "--control-rate",
                          "250", "--log-dir", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "--control-rate" in out.stderr and "--realtime or --connect" in out.stderr
    assert list(tmp_path.iterdir()) == []
