"""The README's MAVSDK example flies ``spgc sim`` unchanged; ``spgc sim`` and ``python -m sim`` start and stop."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import flight_stack_priority

from sim.autopilot.client import ROOT, MavClient, SimProcess, free_udp_port

pytest.importorskip("mavsdk")


@pytest.fixture(scope="module", autouse=True)
def _flight_stack_priority():
    with flight_stack_priority():  # the simulators these clients fly run in real time
        yield


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_mavsdk_example_script_flies_the_simulator():
    port = free_udp_port()
    sim_port = free_udp_port()
    # `spgc sim` with PX4 SITL's convention (sends to the MAVSDK port), as a user would start it.
    sim = subprocess.Popen(
        [sys.executable, "-m", "spgc_drone", "sim", "--bind", f"127.0.0.1:{sim_port}", "--remote", f"127.0.0.1:{port}"],
        cwd=ROOT,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        example = subprocess.run(
            [
                sys.executable,
                str(ROOT / "sim" / "examples" / "mavsdk_offboard.py"),
                "--url",
                f"udpin://127.0.0.1:{port}",
                "--altitude",
                "2.0",
                "--leg",
                "1.5",
            ],
            cwd=ROOT,
            env=_env(),
            capture_output=True,
            text=True,
            timeout=300,  # the flight must end; a busy machine slows the real time it flies in
        )
    finally:
        sim.send_signal(signal.SIGINT)
        out, _ = sim.communicate(timeout=10)
    assert example.returncode == 0, example.stdout + example.stderr
    assert "-- landed and disarmed" in example.stdout
    assert sim.returncode == 0, out
    assert "sim: stopped" in out


def test_python_m_sim_exits_cleanly_on_sigterm_and_reports_counters():
    sim = SimProcess().start()
    with MavClient(sim.client_port, sim.sim_port, speed=1.0) as c:
        c.wait_type("HEARTBEAT", 5.0)
    t0 = time.monotonic()
    code = sim.stop()
    assert code == 0 and time.monotonic() - t0 < 2.0
    assert "sim: stopped at t=" in sim.output


def test_bad_flags_give_a_clear_error():
    res = subprocess.run(
        [sys.executable, "-m", "sim", "--wind", "1,2"], cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=30
    )
    assert res.returncode == 2 and "expected three finite numbers" in res.stderr
    res = subprocess.run(
        [sys.executable, "-m", "sim", "--bind", "0.0.0.0:0", "--duration", "0.1"],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert res.returncode == 2 and "not loopback" in res.stderr
    res = subprocess.run(
        [sys.executable, "-m", "sim", "--param", "NOPE=1"],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert res.returncode != 0 and "NOPE=1" in res.stderr


def test_two_vehicles_in_two_processes_each_answer_only_for_their_sysid():
    with (
        SimProcess("--sysid", "1") as a,
        SimProcess("--sysid", "2") as b,
        MavClient(a.client_port, a.sim_port, speed=1.0) as ca,
        MavClient(b.client_port, b.sim_port, speed=1.0) as cb,
    ):
        assert ca.wait_type("HEARTBEAT", 5.0).get_srcSystem() == 1
        assert cb.wait_type("HEARTBEAT", 5.0).get_srcSystem() == 2
        assert cb.command(400, [1], target=2) == 0
        with pytest.raises(TimeoutError):
            cb.command(400, [1], timeout=1.0, target=1)  # vehicle 2 ignores commands for vehicle 1
        assert cb.command(400, [0], target=2) == 0


def test_spgc_help_lists_the_sim_command():
    res = subprocess.run(
        [sys.executable, "-m", "spgc_drone", "sim", "--help"],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert res.returncode == 0 and "--lockstep" in res.stdout and "--signing-key" in res.stdout
