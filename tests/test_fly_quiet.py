"""`spgc fly --quiet` hides the progress lines, never the evidence: the verdict line and the log path stay."""

from pathlib import Path

from spgc_drone.companion.run import FlyRequest, fly_mission

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def test_quiet_flight_prints_only_the_verdict_and_the_log_path(tmp_path, capsys):
    out = fly_mission(FlyRequest(mission=str(MISSIONS / "hover.yaml"), quiet=True, inprocess=True,
                                 log_dir=str(tmp_path)))
    lines = capsys.readouterr().out.splitlines()
    assert out.log_path is not None and out.log_path.exists()
    assert len(lines) == 2, lines
    assert lines[0].startswith("VERDICT: ") and lines[1] == f"log: {out.log_path}"
    assert ("PASS" in lines[0]) == (out.exit_code == 0)
