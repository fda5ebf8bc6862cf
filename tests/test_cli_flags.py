"""The flags `spgc fly --help` names are the ones it takes: every controller preset, every registry controller,
a name it does not know and flags that exclude each other refused as usage errors before anything is planned
(the real CLI, a subprocess)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from spgc_drone.control.config import PRESETS
from spgc_drone.evaluation.registry import CONTROLLERS

SPGC = [sys.executable, "-m", "spgc_drone"]
HOVER = Path(__file__).resolve().parent.parent / "missions" / "hover.yaml"


def _run(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "COLUMNS": "1000"}  # one line per flag: names are not wrapped at their hyphens
    return subprocess.run([*SPGC, *args], capture_output=True, text=True, timeout=120, env=env)


def _help_of(flag: str, command: str = "fly") -> str:
    out = _run(command, "--help")
    assert out.returncode == 0, out.stderr
    return next(line for line in out.stdout.splitlines() if line.strip().startswith(flag))


def test_fly_and_demo_help_name_every_preset_and_fly_every_controller():
    presets, controllers = _help_of("--preset"), _help_of("--controller")
    assert [p for p in PRESETS if p not in presets] == []
    assert [c for c in CONTROLLERS if c not in controllers] == []
    assert [p for p in PRESETS if p not in _help_of("--preset", "demo")] == []


def test_an_unknown_controller_is_a_usage_error_before_the_plan(tmp_path):
    out = _run("fly", str(HOVER), "--controller", "nope", "--log-dir", str(tmp_path))
    assert out.returncode == 2
    assert "argument --controller: expected one of" in out.stderr and "'nope'" in out.stderr
    assert "Traceback" not in out.stderr and "plan:" not in out.stdout
    assert list(tmp_path.iterdir()) == []


def test_flags_that_exclude_each_other_are_refused_before_the_plan(tmp_path):
    for flags, says in ((["--realtime", "--lockstep"], "--realtime and --lockstep exclude each other"),
                        (["--inprocess", "--realtime"], "--inprocess and --realtime exclude each other"),
                        (["--inprocess", "--connect", "udpin://127.0.0.1:14550"],
                         "--inprocess and --connect exclude each other"),
                        (["--separate-cores", "--inprocess"], "--separate-cores and --inprocess exclude each other"),
                        (["--separate-cores", "--realtime"], "--separate-cores and --realtime exclude each other"),
                        (["--separate-cores", "--connect", "udpin://127.0.0.1:14550"],
                         "--separate-cores and --connect exclude each other"),
                        (["--one-core", "--separate-cores"], "--one-core and --separate-cores exclude each other"),
                        (["--one-core", "--inprocess"], "--one-core and --inprocess exclude each other"),
                        (["--one-core", "--realtime"], "--one-core and --realtime exclude each other"),
                        (["--one-core", "--connect", "udpin://127.0.0.1:14550"],
                         "--one-core and --connect exclude each other")):
        out = _run("fly", str(HOVER), *flags, "--log-dir", str(tmp_path))
        assert out.returncode == 2, (flags, out.stdout[-300:])
        assert out.stderr.startswith(f"spgc fly: {says}") and "Traceback" not in out.stderr
        assert "plan:" not in out.stdout and list(tmp_path.iterdir()) == []


def test_telemetry_timeout_help_gives_the_start_up_wait_the_flight_uses():
    from spgc_drone.companion.run import STARTUP_TIMEOUT

    out = _run("fly", "--help").stdout
    text = out[out.index("--telemetry-timeout S\n"):].split("\n  --", 1)[0]
    assert f"max(S, {STARTUP_TIMEOUT:.0f}) s" in text and "once it has started" in text


def test_inline_log_writes_the_log_in_the_flights_process(tmp_path):
    from spgc_drone.log.reader import open_log

    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    for args, writer in (((), "process"), (("--inline-log",), "inline")):
        out = _run("fly", str(HOVER), "--inprocess", "--quiet", "--log-dir", str(tmp_path / writer), *args)
        assert out.returncode == 0, out.stdout + out.stderr
        (log,) = (tmp_path / writer).glob("*.mcap")
        assert open_log(log).metadata["recorder"]["writer"] == (writer if cpus > 1 else "inline")  # one CPU: inline
    assert "record the log in the flight's process" in _help_of("--inline-log")
