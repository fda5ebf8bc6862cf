"""Compatibility with other stock clients over real UDP: a MAVROS-style pymavlink script (SET_MODE, setpoint
streaming), a MAVProxy session (where MAVProxy is installed) and the MAVSDK 3.x examples (where a MAVSDK 3 venv is
present: ``.venv-mavsdk3/bin/python`` or $SPGC_MAVSDK3_PYTHON)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import flight_stack_priority

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mavutil.set_dialect("common")  # MAVLink 2 even where another module imported pymavlink first (as MAVLink 1)

from sim.autopilot.client import ROOT, SimProcess  # noqa: E402


@pytest.fixture(scope="module", autouse=True)
def _flight_stack_priority():
    with flight_stack_priority():  # the simulators these clients fly run in real time
        yield


OFFBOARD = 6 << 16


MAVROS_SCRIPT = r"""
import os, sys, threading, time
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
OFFBOARD = 6 << 16
conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{sys.argv[1]}", source_system=1, source_component=191)
assert conn.wait_heartbeat(timeout=60) is not None, "no heartbeat"  # (a busy machine may be slow to start it)
stop = threading.Event()
lock = threading.Lock()

def stream():
    while not stop.wait(0.05):  # 20 Hz, as the tutorial's ros::Rate
        with lock:
            conn.mav.set_position_target_local_ned_send(
                0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, 0b0000111111111000, 0, 0, -2.0,
                0, 0, 0, 0, 0, 0, 0, 0)

threading.Thread(target=stream, daemon=True).start()
# Stream for a second before OFFBOARD, reading all the while as MAVROS does: a client that stops reading for a
# second finds its socket buffer full of telemetry, and the kernel drops what comes next (the ACK).
deadline = time.monotonic() + 1.0
while time.monotonic() < deadline:
    conn.recv_match(blocking=True, timeout=0.1)
with lock:
    conn.mav.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD)
ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=30, condition="COMMAND_ACK.command==176")
assert ack is not None and ack.result == 0, f"SET_MODE: {ack}"
with lock:
    conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=30, condition="COMMAND_ACK.command==400")
assert ack is not None and ack.result == 0, f"arm: {ack}"
# 15 s of the vehicle's time (its time_boot_ms) to climb: on a busy machine real time slips, the claim does not.
wall_deadline = time.monotonic() + 120
z, t0, t = 0.0, None, 0
while time.monotonic() < wall_deadline and z > -1.8 and (t0 is None or t - t0 < 15000):
    m = conn.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1)
    if m is not None:
        z, t = m.z, m.time_boot_ms
        t0 = t if t0 is None else t0
hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=30, condition="HEARTBEAT.get_srcComponent()==1")
stop.set()
assert z <= -1.8, f"did not climb (z={z} after {(t - (t0 or t)) / 1000} s of vehicle time)"
assert hb is not None, "no heartbeat after the climb"
assert hb.custom_mode == OFFBOARD and hb.base_mode & 128, "not armed in offboard"
print("climbed", z)
"""


def test_mavros_style_set_mode_offboard_takeoff_climbs():
    """MAVROS's offboard tutorial as its own client process: stream setpoints, SET_MODE(OFFBOARD) (its set_mode
    service), arm, climb."""
    with SimProcess() as sim:
        p = subprocess.run([sys.executable, "-c", MAVROS_SCRIPT, str(sim.client_port)], capture_output=True,
                           text=True, timeout=300)
    assert p.returncode == 0 and "climbed" in p.stdout, p.stderr[-2000:]


def _mavproxy() -> list[str] | None:
    exe = shutil.which("mavproxy.py") or str(Path(sys.executable).with_name("mavproxy.py"))
    if not Path(exe).exists():
        return None
    return [sys.executable, exe]


def test_mavproxy_session_params_log_list_and_download(tmp_path):
    state = tmp_path / "mavproxy"
    state.mkdir()
    logs = tmp_path / "logs"
    cmd = _mavproxy()
    if cmd is None:
        pytest.skip("MAVProxy is not installed")
    subprocess.run([sys.executable, "-m", "sim", "--duration", "0.3", "--no-remote", "--bind", "127.0.0.1:0",
                    "--quiet", "--log-dir", str(logs)], cwd=ROOT, check=True, timeout=60)
    with SimProcess("--log-dir", str(logs)) as sim:
        proc = subprocess.Popen(
            [*cmd, f"--master=udpin:127.0.0.1:{sim.client_port}", "--nowait",
             "--default-modules=log,param,mode", f"--state-basedir={state}"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=state,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},  # its output is read as it comes
        )
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)
        reader.start()

        def wait_for(text: str, timeout: float) -> bool:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                if any(text in line for line in list(lines)):
                    return True
                time.sleep(0.2)
            return False

        def send(command: str) -> None:
            proc.stdin.write(command + "\n")
            proc.stdin.flush()

        try:
            assert wait_for("Received 92 parameters", 30.0), "".join(lines)
            send("param show SYS_AUTOSTART")
            for _ in range(3):  # UDP: a lost request is retyped, as a user would
                send("log list")
                if wait_for("numLogs 2", 5.0):
                    break
            assert wait_for("numLogs 2", 1.0), "".join(lines)
            send(f"log download 0 {tmp_path / 'got.tlog'}")
            assert wait_for("Finished downloading", 30.0), "".join(lines)
            time.sleep(1.0)
            send("exit")
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()  # MAVProxy's exit waits on its own threads; it has done its part
                proc.wait(timeout=10)
        except AssertionError as exc:
            sim.stop()
            raise AssertionError(f"{exc}\nsimulator: {sim.output[-800:]}") from None
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        reader.join(timeout=5)
        out = "".join(lines)
    past = min(logs.glob("sim-*.tlog"), key=lambda p: p.stat().st_mtime)  # the past run ended before this one
    assert "SYS_AUTOSTART" in out and "4001" in out, out[-2000:]
    assert "numLogs 2" in out and "Mode LOITER" in out, out[-2000:]
    assert (tmp_path / "got.tlog").read_bytes() == past.read_bytes(), out[-2000:]


def _mavsdk3_python() -> str | None:
    env = os.environ.get("SPGC_MAVSDK3_PYTHON")
    for cand in (env, str(ROOT / ".venv-mavsdk3" / "bin" / "python")):
        if cand and Path(cand).exists():
            ok = subprocess.run([cand, "-c", "import mavsdk, sys; from importlib.metadata import version; "
                                 "sys.exit(0 if version('mavsdk').startswith('3.') else 1)"],
                                capture_output=True, timeout=60)
            if ok.returncode == 0:
                return cand
    return None


def test_mavsdk3_examples(tmp_path):
    py = _mavsdk3_python()
    if py is None:
        pytest.skip("no MAVSDK 3.x venv (.venv-mavsdk3 or $SPGC_MAVSDK3_PYTHON)")
    subprocess.run([sys.executable, "-m", "sim", "--duration", "0.3", "--no-remote", "--bind", "127.0.0.1:0",
                    "--quiet", "--log-dir", str(tmp_path)], cwd=ROOT, check=True, timeout=60)
    script = Path(__file__).with_name("compat_mavsdk3_examples.py")
    with SimProcess("--log-dir", str(tmp_path), "--param", "RTL_RETURN_ALT=3.0", "--param", "COM_DISARM_LAND=0.5",
                    "--param", "MPC_TKO_SPEED=2.5") as sim:
        try:
            run = subprocess.run([py, str(script), str(sim.client_port), str(tmp_path)], capture_output=True,
                                 text=True, timeout=420)
        except subprocess.TimeoutExpired as exc:
            partial = (exc.stdout or b"").decode(errors="replace") if isinstance(exc.stdout, bytes) else exc.stdout
            pytest.fail(f"MAVSDK 3 examples did not finish in 420 s; so far:\n{partial}\n{sim.output[-500:]}")
    out = run.stdout + run.stderr
    expected = ["takeoff_and_land", "offboard", "mission", "mission_raw", "geofence", "mission_import", "do_orbit",
                "failure_injection", "logfile_download"]
    passed = [line.split()[1] for line in out.splitlines() if line.startswith("PASS ")]
    assert passed == expected and run.returncode == 0, out[-3000:]
