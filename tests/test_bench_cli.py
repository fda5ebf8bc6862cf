"""The benchmark modules the README runs with `python -m` take --help as every command does: they print their
usage and exit 0, and do not start a 30-minute measurement (the real processes)."""

from __future__ import annotations

import os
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
