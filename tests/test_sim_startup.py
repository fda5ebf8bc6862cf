"""The simulator's start-up: building its server for a mission must not import what only the planner needs.

A lockstep flight's simulator process spends its start-up CPU once per flight; scipy (the planner's sparse
solves, grid search and filters) took about half of it before, for nothing the simulator runs.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import dataclasses, sys
from sim.cli import setup_from_argv
from sim.setup import build_server
setup = setup_from_argv(["--lockstep", "--mission", sys.argv[1], "--bind", "127.0.0.1:0"])
srv = build_server(dataclasses.replace(setup, quiet=True, remote=None))
assert srv.ap.world is not None, "the mission's world was not built"
srv.close()
print(sorted(m for m in sys.modules if m == "scipy" or m.startswith("scipy.")))
"""


def test_simulator_builds_a_mission_without_scipy() -> None:
    out = subprocess.run([sys.executable, "-c", _CHILD, str(ROOT / "missions" / "paper_world_1.yaml")],  # noqa: S603
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", f"the simulator imported scipy: {out.stdout.strip()[:300]}"

