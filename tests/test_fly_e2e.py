"""`spgc fly` end to end over real UDP with the real simulator process, in lockstep.

Each flight: mission -> whole-flight plan and certificates -> `python -m sim` child -> arm, offboard on the ground,
climb, capture, track, hold, descend, disarm -> MCAP log -> safety report from the log.
"""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from spgc_drone.companion.launcher import start_sim
from spgc_drone.companion.run import (
    EXIT_ABORTED,
    EXIT_INCOMPLETE,
    EXIT_OK,
    EXIT_REFUSED,
    FlyRequest,
    fly_mission,
)
from spgc_drone.log import events as ev
from spgc_drone.log.reader import open_log

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def _texts(log) -> list[str]:
    return [e.text for e in log.events]


@pytest.fixture(scope="module")
def paper_world_flight(tmp_path_factory):
    """One lockstep flight of the paper's first world as the mission file sets it, shared by several tests."""
    out = fly_mission(FlyRequest(mission=str(MISSIONS / "paper_world_1.yaml"), quiet=True,
                                 log_dir=str(tmp_path_factory.mktemp("logs"))))
    return out, open_log(out.log_path)


def test_hover_mission_flies_and_keeps_its_bound(tmp_path):
    out = fly_mission(FlyRequest(mission=str(MISSIONS / "hover.yaml"), quiet=True, log_dir=str(tmp_path)))
    assert out.exit_code == EXIT_OK, out.error
    assert out.report.ok
    log = open_log(out.log_path)
    texts = _texts(log)
    for text in (ev.ARMED, ev.TOOK_OFF, ev.OFFBOARD, ev.TRACKING_START, ev.TRACKING_END, ev.LANDED, ev.DISARMED):
        assert any(t.startswith(text) for t in texts), text
    # Every phase change, in order, and exactly one flight end, the last event.
    phases = [t.split("-> ")[1] for t in texts if t.startswith(f"{ev.PHASE}:")]
    assert phases == ["preflight", "arming", "offboard switch", "takeoff", "capture", "track", "hold", "land",
                      "touchdown", "done"]
    assert [t for t in texts if t.startswith(ev.FLIGHT_END)] == [f"{ev.FLIGHT_END}: complete: mission complete"]
    assert texts[-1].startswith(ev.FLIGHT_END)
    # The whole airborne flight is flown and logged under SP-PGC, from the ground to the landing spot.
    ref, truth = log.series("/reference"), log.series("/truth")
    ground = -0.0
    assert ref["p_d"][0][2] == pytest.approx(ground) and ref["p_d"][-1][2] == pytest.approx(ground)
    assert min(p[2] for p in ref["p_d"]) == pytest.approx(-1.5)
    assert len(truth["t"]) == len(np.unique(truth["t"]))  # each truth sample logged once


def test_paper_world_reaches_the_goal_inside_the_bound_without_collision(paper_world_flight):
    out, log = paper_world_flight
    assert out.exit_code == EXIT_OK, out.error
    truth = log.series("/truth")
    ref = log.series("/reference")
    assert len(truth["t"]) > 10_000 and len(ref["t"]) > 10_000
    assert not np.any(truth["collision"])
    assert np.min(truth["min_distance"]) > 0.0
    # The guarantee window: max |e_i| < eps_i for every tracking sample (true error, ground truth).
    t0, t1 = (next(e.t for e in log.events if e.text.startswith(name))
              for name in (ev.TRACKING_START, ev.TRACKING_END))
    window = (ref["t"] >= t0) & (ref["t"] <= t1)
    idx = np.searchsorted(truth["t"], ref["t"][window])
    e = truth["p"][idx] - ref["p_d"][window]
    assert np.all(np.max(np.abs(e), axis=0) < 0.05), np.max(np.abs(e), axis=0)
    # The vehicle ends at the goal (it lands below it): horizontal distance from the goal.
    from spgc_drone.mission import load_mission

    goal = load_mission(MISSIONS / "paper_world_1.yaml").goal
    assert np.linalg.norm(truth["p"][-1][:2] - goal[:2]) < 0.3


def test_the_log_holds_the_whole_run(paper_world_flight):
    out, log = paper_world_flight
    texts = _texts(log)
    assert texts.index(next(t for t in texts if t.startswith(ev.ARMED))) < texts.index(
        next(t for t in texts if t.startswith(ev.DISARMED)))
    frames_in = log.mavlink("in")
    frames_out = log.mavlink("out")
    assert len(frames_in) == out.flight.stats["received"]
    assert len(frames_out) == out.flight.stats["sent"]
    assert "mission_text" in log.metadata


def test_baseline_mode_flies_the_same_world_and_reports_its_figures(tmp_path):
    out = fly_mission(FlyRequest(mission=str(MISSIONS / "paper_world_1.yaml"), mode="baseline", quiet=True,
                                 log_dir=str(tmp_path)))
    assert out.exit_code in (0, 1), out.error  # its own verdict, whatever it is; it must fly and report
    assert out.flight.phase.value == "done"
    assert out.report.axes and all(np.isfinite(a.max_abs_e) for a in out.report.axes)


def test_an_infeasible_mission_is_refused_before_arming(tmp_path):
    text = (MISSIONS / "narrow_gap.yaml").read_text()
    bad = tmp_path / "narrow_gap_eps03.yaml"
    bad.write_text(text.replace("eps: 0.05", "eps: 0.3"))
    out = fly_mission(FlyRequest(mission=str(bad), quiet=True, log_dir=str(tmp_path)))
    assert out.exit_code == EXIT_REFUSED
    assert "refused" in out.error
    assert out.log_path is None  # nothing flew, nothing was started


def _fly_in_thread(request: FlyRequest) -> tuple[threading.Thread, dict]:
    box: dict = {}

    def target():
        box["out"] = fly_mission(request)

    th = threading.Thread(target=target, daemon=True)
    th.start()
    return th, box


def _wait_until_flying(log_dir: Path, thread: threading.Thread, min_bytes: int = 300_000,
                       timeout: float = 120.0) -> None:
    """Until the flight's log has grown past min_bytes (it is airborne by then), however busy the machine."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and thread.is_alive():
        logs = list(log_dir.glob("*.mcap"))
        if logs and logs[0].stat().st_size >= min_bytes:
            return
        time.sleep(0.1)
    raise AssertionError(f"no flight log of {min_bytes} bytes in {log_dir} after {timeout:.0f} s")


def test_the_simulator_killed_mid_flight_ends_the_run_with_a_clear_message(tmp_path):
    sim = start_sim(str(MISSIONS / "hover.yaml"), lockstep=True)
    try:
        th, box = _fly_in_thread(FlyRequest(mission=str(MISSIONS / "hover.yaml"), connect=sim.url, lockstep=True,
                                            quiet=True, log_dir=str(tmp_path)))
        _wait_until_flying(tmp_path, th)
        sim.process.kill()
        th.join(60)
        assert not th.is_alive()
        out = box["out"]
        assert out.exit_code == EXIT_ABORTED
        assert "telemetry lost" in out.error
        log = open_log(out.log_path)  # the log is complete and readable
        assert any(ev.FAILSAFE in t for t in _texts(log))
    finally:
        sim.stop()


def test_a_stream_of_garbage_packets_is_ignored_and_counted(tmp_path):
    sim = start_sim(str(MISSIONS / "hover.yaml"), lockstep=True)
    port = int(sim.url.rsplit(":", 1)[1])
    stop = threading.Event()

    def garbage():
        rng = np.random.default_rng(7)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while not stop.is_set():
                s.sendto(rng.integers(0, 256, int(rng.integers(1, 280)), dtype=np.uint8).tobytes(),
                         ("127.0.0.1", port))
                time.sleep(0.002)

    g = threading.Thread(target=garbage, daemon=True)
    try:
        g.start()
        out = fly_mission(FlyRequest(mission=str(MISSIONS / "hover.yaml"), connect=sim.url, lockstep=True, quiet=True,
                                     log_dir=str(tmp_path)))
    finally:
        stop.set()
        g.join(5)
        sim.stop()
    assert out.exit_code == EXIT_OK, out.error
    assert out.flight.stats["bad_frames"] > 100


def test_in_process_harness_and_udp_lockstep_give_the_same_trajectory(tmp_path):
    """Same mission, same seed: the in-memory harness and the UDP lockstep path fly bit-identical truths."""
    mission = str(MISSIONS / "hover.yaml")
    udp = fly_mission(FlyRequest(mission=mission, quiet=True, log_dir=str(tmp_path / "udp")))
    mem = fly_mission(FlyRequest(mission=mission, quiet=True, inprocess=True, log_dir=str(tmp_path / "mem")))
    assert udp.exit_code == mem.exit_code == EXIT_OK
    a, b = open_log(udp.log_path).series("/truth"), open_log(mem.log_path).series("/truth")
    assert len(a["t"]) == len(b["t"]) > 10_000
    np.testing.assert_array_equal(a["t"], b["t"])
    np.testing.assert_allclose(a["p"], b["p"], rtol=0, atol=1e-9)
    out_a = open_log(udp.log_path).mavlink("out")
    out_b = open_log(mem.log_path).mavlink("out")
    assert len(out_a) == len(out_b)


def test_telemetry_that_stalls_stops_the_commands_and_fails_the_run(tmp_path):
    """SIGSTOP the simulator for longer than the telemetry timeout: the companion stops commanding."""
    import os
    import signal as sig

    sim = start_sim(str(MISSIONS / "hover.yaml"), lockstep=True)
    try:
        th, box = _fly_in_thread(FlyRequest(mission=str(MISSIONS / "hover.yaml"), connect=sim.url, lockstep=True,
                                            quiet=True, log_dir=str(tmp_path), telemetry_timeout=1.0))
        _wait_until_flying(tmp_path, th)
        os.kill(sim.process.pid, sig.SIGSTOP)
        th.join(30)
        os.kill(sim.process.pid, sig.SIGCONT)
        assert not th.is_alive()
        out = box["out"]
        assert out.exit_code == EXIT_ABORTED and "telemetry lost" in out.error
        log = open_log(out.log_path)
        assert any(ev.FAILSAFE in t for t in _texts(log))
        # After the last sample that came in, only that sample's own reply went out (setpoint, at most a
        # command and a heartbeat): nothing was computed from stale data.
        seq = [direction for _, direction, _ in log.mavlink_sequence()]
        last_in = len(seq) - 1 - seq[::-1].index("in")
        assert len(seq) - 1 - last_in <= 3
    finally:
        sim.stop()


def test_ctrl_c_lands_disarms_and_leaves_a_complete_log(tmp_path):
    import signal as sig
    import subprocess
    import sys

    # --no-priority: below the real-time tests that hold the flight-stack lock (the default: test_priority)
    proc = subprocess.Popen([sys.executable, "-m", "spgc_drone", "fly", str(MISSIONS / "paper_world_1.yaml"),
                             "--log-dir", str(tmp_path), "--no-priority"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.time() + 120
        for line in proc.stdout:
            if "tracking start" in line or time.time() > deadline:
                break
        proc.send_signal(sig.SIGINT)
        output, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == EXIT_INCOMPLETE, output
    log = open_log(next(tmp_path.glob("*.mcap")))
    texts = _texts(log)
    assert any("interrupted" in t for t in texts)
    assert any(t.startswith(ev.DISARMED) for t in texts)
    # It braked along the plan and came down only along a certified path, touching nothing.
    assert any(t.startswith("landing straight down") and "certified" in t
               or t.startswith("the column below") for t in texts), texts
    assert [t for t in texts if t.startswith(ev.FLIGHT_END)][0].startswith(f"{ev.FLIGHT_END}: interrupted:")
    assert np.min(log.series("/truth")["min_distance"]) > 0.0


def test_attitude_mode_flies_through_the_autopilots_own_attitude_loop(tmp_path):
    """SET_ATTITUDE_TARGET (PX4 1.14+ style): the autopilot's attitude and rate loops close the inner loop."""
    out = fly_mission(FlyRequest(mission=str(MISSIONS / "hover.yaml"), mode="attitude", quiet=True,
                                 inprocess=True, log_dir=str(tmp_path)))
    assert out.exit_code == EXIT_OK, out.error
    sent = {f[7] | (f[8] << 8) | (f[9] << 16) for f in open_log(out.log_path).mavlink("out").frames}
    assert 82 in sent and 139 not in sent  # SET_ATTITUDE_TARGET, never SET_ACTUATOR_CONTROL_TARGET


def test_a_predicted_violation_triggers_the_configured_landing(tmp_path):
    """margin_threshold 0.999: any error at all is 'nearly violating', so the response fires at once."""
    out = fly_mission(FlyRequest(mission=str(MISSIONS / "hover.yaml"), quiet=True, inprocess=True,
                                 log_dir=str(tmp_path), safety_response="land", margin_threshold=0.999))
    texts = _texts(open_log(out.log_path))
    assert any(t.startswith(ev.SAFETY) for t in texts)
    assert "safety response: land" in texts
    assert not any(t.startswith(ev.TRACKING_END) for t in texts)  # it never finished the plan
    assert any(t.startswith(ev.DISARMED) for t in texts)


def test_a_registry_controller_flies_the_same_loop_over_mavlink(tmp_path):
    """One argument away: the geometric SE(3) controller in the companion's torque-mode loop."""
    out = fly_mission(FlyRequest(mission=str(MISSIONS / "hover.yaml"), controller="se3", quiet=True,
                                 inprocess=True, log_dir=str(tmp_path)))
    assert out.flight.phase.value == "done", out.error
    log = open_log(out.log_path)
    assert log.metadata["controller_name"] == "se3"
    assert out.report.samples > 4000
