"""`spgc sim`'s start line says where it sends: PX4 SITL's onboard port, or with --no-remote only the peers that
send to it (the real process, a fraction of a second of real time)."""

from __future__ import annotations

import subprocess
import sys


def _first_line(*flags: str) -> str:
    out = subprocess.run([sys.executable, "-m", "spgc_drone", "sim", "--duration", "0.05", "--bind", "127.0.0.1:0",
                          *flags], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()[0]


def test_the_start_line_names_the_remote_it_sends_to_or_none():
    assert " -> 127.0.0.1:14540 (real time, " in _first_line("--remote", "127.0.0.1:14540")
    line = _first_line("--no-remote")
    assert " -> the peers that send to it (--no-remote) (real time, " in line and "14540" not in line
