"""The flight's lifecycle end to end: monitored in every phase, capped, keys honoured, processes that clean up.

Real simulator processes on free loopback ports (always stopped), real MCAP logs; in-process where MAVLink is
not the point.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from spgc_drone.companion.launcher import start_sim
from spgc_drone.companion.run import EXIT_INCOMPLETE, EXIT_OK, FlyRequest, fly_mission, resolve_connection
from spgc_drone.log import events as ev
from spgc_drone.log.reader import open_log
from spgc_drone.mission import load_mission

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
HOVER = MISSIONS / "hover.yaml"


def _texts(path) -> list[str]:
    return [e.text for e in open_log(path).events]


def _mission(tmp_path: Path, extra: str, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    path.write_text(HOVER.read_text() + extra)
    return path


def _flight_end(texts: list[str]) -> str:
    ends = [t for t in texts if t.startswith(ev.FLIGHT_END)]
    assert len(ends) == 1, ends
    return ends[0]


def test_a_shove_during_the_hold_is_a_safety_event_and_lands_along_a_certified_path(tmp_path):
    """2 g sideways for 0.3 s in the hold at the goal (10.9-13.9 s): monitored there, and the landing response
    brakes, then descends the certified column below."""
    mission = _mission(tmp_path, "sim:\n  disturbances:\n    pushes: [{t_start: 12.0, duration: 0.3, "
                                 "force: [29.4, 0.0, 0.0]}]\n")
    out = fly_mission(FlyRequest(mission=str(mission), quiet=True, inprocess=True, log_dir=str(tmp_path),
                                 safety_response="land"))
    texts = _texts(out.log_path)
    assert any(t.startswith(ev.SAFETY) and "in phase hold" in t for t in texts), texts
    assert "safety response: land" in texts
    assert any(t.startswith("landing straight down") and "certified" in t for t in texts)
    assert any(t.startswith(ev.DISARMED) for t in texts)
    assert _flight_end(texts).startswith(f"{ev.FLIGHT_END}: interrupted: safety response: land")
    assert out.exit_code == EXIT_INCOMPLETE and not out.flight.ok


def test_a_landing_into_a_block_is_refused_before_anything_starts(tmp_path):
    from spgc_drone.companion.run import EXIT_REFUSED

    path = tmp_path / "blocked.yaml"
    path.write_text(HOVER.read_text().replace(
        "  obstacles:\n", "  obstacles:\n    - {type: box, lo: [5.5, 4.5, 0.0], hi: [6.5, 5.5, 1.0]}\n"))
    out = fly_mission(FlyRequest(mission=str(path), quiet=True, log_dir=str(tmp_path)))
    assert out.exit_code == EXIT_REFUSED and out.log_path is None
    assert "landing spot" in out.error and "obstacle 0 (Box)" in out.error


def test_the_connection_keys_and_the_flight_time_cap_are_honoured(tmp_path):
    """connection.url points at a running simulator; max_flight_time 3 s ends the flight as 'time cap', landed."""
    sim = start_sim(str(HOVER), lockstep=True)
    try:
        mission = _mission(tmp_path, "max_flight_time: 3.0\n", "capped.yaml")
        text = mission.read_text().replace("connection: {lockstep: true}",
                                           f"connection: {{url: '{sim.url}', lockstep: true, telemetry_timeout: 30}}")
        mission.write_text(text)
        out = fly_mission(FlyRequest(mission=str(mission), quiet=True, log_dir=str(tmp_path)))
    finally:
        sim.stop()
    log = open_log(out.log_path)
    assert log.metadata["connect"] == sim.url
    texts = [e.text for e in log.events]
    assert _flight_end(texts).startswith(f"{ev.FLIGHT_END}: time cap:")
    assert not any("mission complete" in t for t in texts)
    assert any(t.startswith(ev.DISARMED) for t in texts)
    assert not any(t.startswith(ev.TRACKING_START) for t in texts)  # capped in the climb or the capture
    assert out.exit_code == EXIT_INCOMPLETE and out.flight.outcome == "time cap"


def test_flags_override_the_mission_connection_keys(tmp_path):
    path = tmp_path / "rt.yaml"
    path.write_text(HOVER.read_text().replace("connection: {lockstep: true}",
                                              "connection: {lockstep: false, telemetry_timeout: 4.5}"))
    mission = load_mission(path)
    assert resolve_connection(FlyRequest(mission=""), mission) == (None, False, 4.5)
    assert resolve_connection(FlyRequest(mission="", lockstep=True, telemetry_timeout=9.0), mission) == (
        None, True, 9.0)
    assert resolve_connection(FlyRequest(mission="", connect="udpin://127.0.0.1:1"), mission)[0] == (
        "udpin://127.0.0.1:1")
    assert resolve_connection(FlyRequest(mission=""), load_mission(HOVER)) == (None, True, 10.0)


# --- processes ----------------------------------------------------------------------------------------------
def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry))
    return out


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _spgc_fly(tmp_path: Path, *args: str) -> subprocess.Popen:
    """`spgc fly` on the hover mission at the priority of the machine's other work (``--no-priority``): these
    flights are about starvation and signals, and must stay below the real-time tests that hold the flight-stack
    lock; the raised default is tested in test_priority."""
    return subprocess.Popen([sys.executable, "-m", "spgc_drone", "fly", str(HOVER), "--log-dir", str(tmp_path),
                             "--no-priority", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _read_until(proc: subprocess.Popen, marker: str, timeout: float = 600.0) -> str:
    seen, deadline = [], time.monotonic() + timeout
    for line in proc.stdout:
        seen.append(line)
        if marker in line or time.monotonic() > deadline:
            break
    return "".join(seen)


def test_the_start_up_wait_says_why_the_simulator_exited():
    from spgc_drone.companion.link import LinkError, MavlinkLink

    sim = start_sim(str(HOVER), lockstep=True, extra=["--speed", "1000"])  # refused by the child: exits 2
    link = MavlinkLink(sim.url)
    try:
        with pytest.raises(LinkError, match=r"exited \(code 2\) before its first heartbeat.*--speed"):
            sim.wait_ready(link, timeout=120)
    finally:
        link.close()
        sim.stop()


def test_a_lockstep_simulator_nobody_commands_exits_on_its_idle_timeout():
    sim = start_sim(str(HOVER), lockstep=True, idle_timeout=1.0)
    try:
        assert sim.process.wait(120) == 3
    finally:
        sim.stop()


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_companion_leaves_no_simulator_behind(tmp_path, signum):
    proc = _spgc_fly(tmp_path)
    try:
        head = _read_until(proc, "take-off along the certified climb")
        sims = _children(proc.pid)
        assert sims, head
        proc.send_signal(signum)
        output = head + proc.communicate(timeout=600)[0]
        deadline = time.monotonic() + 5.0
        while any(_running(p) for p in sims) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_running(p) for p in sims), f"simulator {sims} outlived its parent"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    if signum == signal.SIGTERM:  # as Ctrl-C: land along a certified path, disarm, complete the log
        assert proc.returncode == EXIT_INCOMPLETE, output
        texts = _texts(next(tmp_path.glob("*.mcap")))
        assert _flight_end(texts).startswith(f"{ev.FLIGHT_END}: interrupted: interrupted by SIGTERM")
        assert any(t.startswith(ev.LANDED) for t in texts) and any(t.startswith(ev.DISARMED) for t in texts)
    else:  # no cleanup at all in the flight's process: its log's writer process still ends the file
        with open(next(tmp_path.glob("*.mcap")), "rb") as f:
            assert make_reader(f).get_summary() is not None, output


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def test_a_dead_log_writer_leaves_the_flight_flying_and_the_verdict_incomplete(tmp_path):
    proc = _spgc_fly(tmp_path)
    try:
        head = _read_until(proc, "take-off along the certified climb")
        writers = [p for p in _children(proc.pid) if "spgc_drone.log.recorder_process" in _cmdline(p)]
        assert len(writers) == 1, head
        os.kill(writers[0], signal.SIGKILL)
        output = head + proc.communicate(timeout=600)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == EXIT_INCOMPLETE, output
    assert "log: the log writer process ended (killed by signal 9); the log ends here, the flight goes on" in output
    assert "flight: mission complete" in output  # landed and disarmed all the same
    assert "TRUNCATED log" in output and "VERDICT: INCOMPLETE" in output


def test_spgc_fly_completes_and_passes_with_every_core_busy(tmp_path):
    """Every core held by a busy loop (at least two): the start-up wait and the lockstep timeouts hold."""
    loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
             for _ in range(max(2, os.cpu_count() or 2))]
    try:
        proc = _spgc_fly(tmp_path)
        output = proc.communicate(timeout=3000)[0]
    finally:
        for p in loops:
            p.kill()
        for p in loops:
            p.wait(10)
    assert proc.returncode == EXIT_OK, output
    assert "VERDICT: PASS" in output
    assert _flight_end(_texts(next(tmp_path.glob("*.mcap")))) == f"{ev.FLIGHT_END}: complete: mission complete"
