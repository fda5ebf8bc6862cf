"""`spgc plan`'s summary prints vectors as a reader wants them: rounded, no -0.0 (the real CLI)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def test_summary_rounds_an_envelope_eps_and_prints_no_negative_zero():
    out = subprocess.run([sys.executable, "-m", "spgc_drone", "plan", str(MISSIONS / "paper_world_1_auto.yaml")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = {line[:12].strip(): line for line in out.stdout.splitlines()}
    assert lines["world"].endswith("box [-10.0, 0.0, -6.0] .. [10.0, 20.0, 0.0] (NED)")
    assert lines["eps"] == "eps          lo [0.0265, 0.0265, 0.0265]  hi [0.0265, 0.0265, 0.0265] m, d_q 0.27 m"
