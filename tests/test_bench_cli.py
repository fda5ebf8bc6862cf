"""The benchmark modules the README runs with `python -m` take --help as every command does: they print their
usage and exit 0, and do not start a 30-minute measurement; `spgc bench` prints each area's rows as it ends, so
Ctrl-C keeps what finished (the real processes)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest


@pytest.mark.parametrize("module, flag", [("spgc_drone.bench.logread", "--file LOG SECONDS"),
                                          ("spgc_drone.bench.mcap", "--quick")])
def test_help_prints_the_usage_and_measures_nothing(module, flag, tmp_path):
    env = {**os.environ, "TMPDIR": str(tmp_path)}  # a measurement would write its log here
    out = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120,
                         env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"usage: python -m {module}") and flag in out.stdout
    assert list(tmp_path.iterdir()) == []


def test_each_area_prints_its_rows_when_it_ends_and_ctrl_c_keeps_them(tmp_path):
    """`spgc bench physics planner --quick` stopped with SIGINT once planner starts: physics's rows are already on
    stdout under the table's header, planner's are not, and the command says where it stopped (exit 130)."""
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "spgc_drone.cli", "bench", "physics", "planner", "--quick"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            if line.startswith("running planner"):
                proc.send_signal(signal.SIGINT)
                break
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    lines = out.splitlines()
    assert lines[0].startswith("area ") and set(lines[1]) == {"-"}
    areas = [ln.split()[0] for ln in lines[2:]]
    assert areas and set(areas) == {"physics"}, out
    assert proc.returncode == 130
    assert "interrupted in planner" in err and "the rows above are the areas that finished" in err
