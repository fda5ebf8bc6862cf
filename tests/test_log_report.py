"""The report passes a clean run and fails one that broke its guarantee, naming what and when."""

from __future__ import annotations

import pytest

from spgc_drone.cli import main
from spgc_drone.log.reader import open_log
from spgc_drone.log.recorder import Recorder
from spgc_drone.log.report import compare_runs, safety_report
from spgc_drone.log.synthetic import write_synthetic_run


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    return {
        "clean": write_synthetic_run(d, 2.0, name="clean", mavlink=False),
        "violation": write_synthetic_run(d, 2.0, name="violation", violation_at=1.2, mavlink=False),
        "collision": write_synthetic_run(d, 2.0, name="collision", collision_at=1.9, mavlink=False),
        "failsafe": write_synthetic_run(d, 2.0, name="failsafe", failsafe_at=1.0, mavlink=False),
        "arm": write_synthetic_run(d, 2.0, name="arm", m=2, eps=0.3, mavlink=False),
    }


def test_clean_run_passes_with_the_expected_numbers(logs):
    rep = safety_report(open_log(logs["clean"].path))
    assert rep.ok and rep.verdict == "PASS", rep.reasons
    assert rep.source == "truth" and rep.window_source == "the phases with a reference: capture, track, hold"
    assert rep.window == pytest.approx((0.0, 1.999), abs=1e-3)  # the whole flight, not the tracking window
    assert [p.name for p in rep.phases] == ["capture", "track", "hold"]
    assert rep.inside_pct == 100.0
    # injected error is 0.3 eps sin(...): max |e| <= 0.015, so the margin is >= 0.035
    for axis in rep.axes:
        assert axis.max_abs_e <= 0.015 + 1e-12 and axis.min_margin >= 0.035 - 1e-12
    assert "VERDICT: PASS" in rep.text()


def test_injected_violation_is_flagged_with_its_time(logs):
    rep = safety_report(open_log(logs["violation"].path))
    assert not rep.ok
    assert rep.axis_min_margin == "x" and rep.t_min_margin == pytest.approx(1.2, abs=1e-3)
    assert rep.min_margin == pytest.approx(0.05 - 0.08, abs=1e-9)
    assert rep.inside_pct < 100.0
    assert any("left the bound" in r for r in rep.reasons)
    assert "VERDICT: FAIL" in rep.text()


def test_collision_outside_the_window_still_fails(logs):
    rep = safety_report(open_log(logs["collision"].path))
    assert rep.inside_pct == 100.0  # the tracking window ends at 1.8 s, the collision is at 1.9 s
    assert not rep.ok and rep.collisions[0].t == pytest.approx(1.9, abs=1e-3)
    assert rep.min_distance == pytest.approx(-0.01)


def test_failsafe_fails_the_run(logs):
    rep = safety_report(open_log(logs["failsafe"].path))
    assert not rep.ok and rep.failsafes and "offboard signal lost" in rep.failsafes[0].text


def test_arm_case_with_two_axes(logs):
    rep = safety_report(open_log(logs["arm"].path))
    assert rep.ok and [a.axis for a in rep.axes] == ["x", "y"]


def test_measured_error_is_judged_when_there_is_no_ground_truth(tmp_path):
    with Recorder.create(tmp_path, "real", {"eps_lo": 0.1, "eps_hi": 0.1}) as rec:
        for k in range(100):
            rec.signal("/control/position", k * 0.01, e1=[0.02, -0.12 if k == 50 else 0.0, 0.0])
    rep = safety_report(open_log(rec.path))
    assert rep.source == "measured" and not rep.ok and rep.verdict == "FAIL"
    assert rep.axis_min_margin == "y" and rep.min_margin == pytest.approx(-0.02)


def test_report_exit_status_gates_ci(logs, tmp_path, capsys):
    assert main(["log", "report", str(logs["clean"].path)]) == 0
    assert main(["report", str(logs["violation"].path)]) == 1
    cut = write_synthetic_run(tmp_path, 1.0, name="cut", mavlink=False, flight_end=None)
    assert main(["report", str(cut.path)]) == 5
    assert main(["log", "report", "/nonexistent.mcap"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_compare_lists_each_run(logs):
    cmp = compare_runs([open_log(logs["clean"].path), open_log(logs["violation"].path)], ["sp-pgc", "baseline"])
    text = cmp.text()
    assert "sp-pgc" in text and "baseline" in text and "PASS" in text and "FAIL" in text
