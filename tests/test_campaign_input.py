"""A campaign file whose every case could only fail is refused at load, through the real `spgc campaign`: a
non-positive eps, a start or goal outside the world box (file, line, key; exit 2; no results folder)."""

from __future__ import annotations

import subprocess
import sys

import pytest

BASE = """\
version: 1
name: bad
cases: 2
controllers: [spgc]
duration: 0.5
world:
  bounds_lo: [0.0, -3.0, -4.0]
  bounds_hi: [6.0, 3.0, 0.0]
  start: [1.0, 0.0, -2.0]
  goal: [5.0, 1.0, -2.0]
eps: 0.05
"""


@pytest.mark.parametrize("old, new, expect", [
    ("eps: 0.05", "eps: -0.05", ":11: eps: expected bounds > 0 m (one number, a list, or {lo, hi}), found -0.05"),
    ("eps: 0.05", "eps: [0.05, 0.0]", ":11: eps: expected bounds > 0 m"),
    ("  start: [1.0, 0.0, -2.0]", "  start: [1.0, 0.0, 2.0]",  # z down: 2 m under the floor
     ":9: world.start: expected a point inside the world box (NED [0.0, -3.0, -4.0] .. [6.0, 3.0, 0.0]), "
     "found [1.0, 0.0, 2.0]"),
    ("  goal: [5.0, 1.0, -2.0]", "  goal: [15.0, 1.0, -2.0]", ":10: world.goal: expected a point inside"),
])
def test_a_campaign_no_case_of_which_could_fly_is_refused(tmp_path, old, new, expect):
    path = tmp_path / "bad.yaml"
    assert old in BASE
    path.write_text(BASE.replace(old, new))
    out = subprocess.run([sys.executable, "-m", "spgc_drone", "campaign", str(path), "--out", str(tmp_path / "out"),
                          "--quiet"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.startswith(f"spgc campaign: {path}{expect}")
    assert not (tmp_path / "out").exists()
