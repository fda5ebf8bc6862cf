"""The arm cases through the real CLI: `spgc fly` on a kind: arm mission prints the table `spgc arm` prints (and,
quiet, still that and the log path); `spgc plan` on one says what to run instead; `spgc arm`'s errors go to stderr."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SPGC = [sys.executable, "-m", "spgc_drone"]
MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*SPGC, *args], capture_output=True, text=True, timeout=300)


def test_fly_on_an_arm_mission_prints_the_arm_table_and_quiet_keeps_it_and_the_log(tmp_path):
    text = (MISSIONS / "arm_task1.yaml").read_text().replace("duration: 20.0", "duration: 2.5")
    mission = tmp_path / "arm_short.yaml"
    mission.write_text(text.replace("name: arm_task1", "name: arm_short"))
    out = _run("fly", str(mission), "--quiet", "--log-dir", str(tmp_path / "logs"))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("case") and "max|ex|mm" in lines[0] and "result" in lines[0]
    assert lines[1].startswith("arm_short") and lines[1].endswith("held")
    (log,) = (tmp_path / "logs").glob("*.mcap")
    assert lines[2] == f"log: {log}"


def test_plan_on_an_arm_mission_names_its_kind_and_the_command_for_it():
    out = _run("plan", str(MISSIONS / "arm_task1.yaml"))
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.strip() == (f"spgc plan: {MISSIONS / 'arm_task1.yaml'}: kind: expected 'quadrotor' for spgc "
                                  "plan, found 'arm' (`spgc arm` runs an arm case)")


def test_arm_errors_go_to_stderr(tmp_path):
    out = _run("arm", str(tmp_path / "missing.yaml"))
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.startswith(f"spgc arm: {tmp_path / 'missing.yaml'}: ") and "Traceback" not in out.stderr


def _tight_region_mission(tmp_path: Path) -> Path:
    """arm_task1 with a working region its certificate refuses (a collision possible inside it)."""
    text = (MISSIONS / "arm_task1.yaml").read_text()
    tight = text.replace("bounds: {lo: [1.55, -0.55], hi: [2.65, 0.55]}",
                         "bounds: {lo: [1.85, -0.25], hi: [2.35, 0.25]}")
    assert tight != text
    mission = tmp_path / "arm_tight.yaml"
    mission.write_text(tight)
    return mission


def test_arm_on_a_region_that_fails_its_certificate_exits_3_refused(tmp_path):
    out = _run("arm", str(_tight_region_mission(tmp_path)), "--log-dir", str(tmp_path / "logs"))
    assert out.returncode == 3, out.stderr  # refused before the run, as `spgc fly` says it
    assert list((tmp_path / "logs").glob("*.mcap")) == []


def test_fly_on_an_arm_mission_whose_region_fails_its_certificate_exits_3_refused(tmp_path):
    mission = _tight_region_mission(tmp_path)
    out = _run("fly", str(mission), "--log-dir", str(tmp_path / "logs"))
    assert out.returncode == 3  # as a drone's refused plan: nothing was run
    assert out.stderr.startswith("spgc fly: arm_task1: refused before the run: collision possible")
    assert list((tmp_path / "logs").glob("*.mcap")) == []
