"""The report of a real `spgc fly missions/hover.yaml` (in-process lockstep): rows, verdict, exit code, Theorem 1."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import hover_flown_inprocess

from spgc_drone.cli import main
from spgc_drone.companion.run import EXIT_INCOMPLETE, EXIT_OK
from spgc_drone.log import events as ev
from spgc_drone.log.reader import open_log

HOVER = Path(__file__).resolve().parents[1] / "missions" / "hover.yaml"


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    return hover_flown_inprocess(tmp_path_factory.mktemp("fly"))


def test_the_verdict_covers_the_whole_flight_and_sets_the_exit_code(flown, capsys):
    rep, run = flown.report, open_log(flown.log_path)
    ends = [e for e in run.events if e.kind is ev.EventKind.FLIGHT_END]
    if ends and ends[-1].text.startswith(f"{ev.FLIGHT_END}: complete"):
        assert rep.verdict == "PASS" and flown.exit_code == EXIT_OK, rep.reasons
    else:  # a companion that does not (yet) end its log with a flight-end event: never a PASS
        assert rep.verdict == "INCOMPLETE" and flown.exit_code == EXIT_INCOMPLETE
        assert rep.missing == ("no flight-end event (the flight did not finish: killed, crashed, or an older log)",)
    assert not rep.failures
    names = [p.name for p in rep.phases]
    assert {"capture", "track", "hold"} <= {p.name for p in rep.phases if p.judged}
    assert "land" in names[names.index("hold"):]
    for p in rep.phases:
        assert p.floor == p.airborne  # the floor counts in the airborne phases, not on take-off or landing
    assert rep.touchdown_speed is not None and 0.0 <= rep.touchdown_speed < 2.0  # a landing, not a crash
    truth_t = run.series("/truth")["t"]
    judged = [p for p in rep.phases if p.judged]
    assert rep.samples == sum(p.judged for p in judged) == len(np.unique(
        truth_t[(truth_t >= rep.window[0]) & (truth_t <= rep.window[1])]))
    assert main(["log", "report", str(flown.log_path)]) == flown.exit_code
    text = capsys.readouterr().out
    assert "Theorem 1 hypothesis: " in text and f"VERDICT: {rep.verdict}" in text


def test_the_hover_is_checked_against_theorem_1_with_the_cap_it_flew(flown):
    th1 = flown.report.theorem1
    # The default's cap is derived from its loop (1 at 1 kHz), and the take-off from the ground already asks
    # more than the 0.3 m/s^2 that leaves the proof: the line says so, while the flight keeps its bound.
    assert "preset 'default'" in th1.law and "cap P 1;" in th1.law and th1.samples > 5000
    assert th1.ratio > 0.0 and th1.held is (th1.ratio < 1.0)
    assert flown.report.verdict == "PASS"


def test_the_streamed_report_of_the_flight_is_the_full_array_report(flown):
    from test_report_stream import assert_same_report

    rep = assert_same_report(flown.log_path)
    assert rep.text() == flown.report.text() and rep.theorem1.samples > 5000
