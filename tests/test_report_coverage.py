"""The verdict shows it saw the whole flight: the judged phases' ground truth covers them in time (a gap is
INCOMPLETE, never FAIL), and the controller's samples and periods are said, in lockstep and in real time."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import flight_stack_priority, hover_flown_inprocess
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import Writer
from test_report_stream import assert_same_report

from spgc_drone.companion.run import FlyRequest, fly_mission
from spgc_drone.log import coverage as cv
from spgc_drone.log import events as ev
from spgc_drone.log.phases import Phase
from spgc_drone.log.reader import open_log
from spgc_drone.log.report import safety_report

HOVER = Path(__file__).resolve().parents[1] / "missions" / "hover.yaml"


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    return hover_flown_inprocess(tmp_path_factory.mktemp("cover"))


def without_truth(src: Path, dst: Path, t0: float, t1: float) -> int:
    """A copy of the log ``src`` without its /truth messages of times in [t0, t1) (the mcap reader and writer:
    schemas, channels, metadata and every other message as they were). Returns how many were left out."""
    t_first = float(open_log(src).series("/truth")["t"][0])
    dropped = 0
    with open(src, "rb") as fin, open(dst, "wb") as fout:
        reader = make_reader(fin)
        w = Writer(fout)
        w.start()
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        offset = None
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas.get(channel.schema_id, 0), dict(channel.metadata))
            if channel.topic == "/truth":
                if offset is None:  # the log time of the first truth sample is its t
                    offset = msg.log_time - round(t_first * 1e9)
                t = (msg.log_time - offset) * 1e-9
                if t0 <= t < t1:
                    dropped += 1
                    continue
            w.add_message(channels[channel.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, dict(m.metadata))
        w.finish()
    return dropped


def test_a_lockstep_flight_is_covered_at_its_period_every_measurement_used(flown):
    rep = flown.report
    assert rep.verdict == "PASS", rep.reasons
    judged = [p for p in rep.phases if p.judged]
    assert [c.name for c in rep.coverage] == [p.name for p in judged]
    for c in rep.coverage:
        # a phase's first sample may count in the phase before (the event's time is the log's nanoseconds, the
        # sample's the telemetry's microseconds in a float): one sample either way at a phase change
        assert not c.problem and c.max_gap == pytest.approx(rep.truth_period) and abs(c.present - c.expected) <= 1
        assert c.start_gap <= rep.truth_period and c.end_gap <= 1.5 * rep.truth_period
    assert rep.truth_period == pytest.approx(1e-3)
    assert sum(c.present for c in rep.coverage) == sum(c.expected for c in rep.coverage) == rep.samples
    ctrl = rep.control
    run = open_log(flown.log_path)
    assert ctrl is not None and ctrl.held and ctrl.T is not None and abs(ctrl.T - 1e-3) < 1e-12
    assert ctrl.median == ctrl.max == pytest.approx(1e-3)
    # lockstep: one measurement a step, each used; counted in the phases flown under SP-PGC, not before take-off
    assert ctrl.received == ctrl.used < flown.flight.samples and not ctrl.whole_flight
    assert ctrl.steps < run.topics["/control/position"].count <= ctrl.used
    text = rep.text()
    assert "every phase covered" in text and "the law's period T; " in text and "none skipped" in text
    assert "samples of" in text and f"{sum(c.present for c in rep.coverage)} samples of" in text


def test_a_gap_in_a_judged_phase_makes_it_incomplete_naming_the_phase_gap_and_time(flown, tmp_path):
    track = next(p for p in flown.report.phases if p.name == "track")
    t0 = round(track.t0 + 0.4 * (track.t1 - track.t0), 3)
    cut = tmp_path / "gap.mcap"
    assert without_truth(flown.log_path, cut, t0 - 5e-4, t0 + 0.0475) == 48
    rep = assert_same_report(cut)  # the one pass, the two passes and the whole arrays say the same
    assert rep.verdict == "INCOMPLETE" and not rep.failures
    gap = next(c for c in rep.coverage if c.name == "track")
    assert gap.max_gap == pytest.approx(0.049) and gap.t_gap == pytest.approx(t0 - 0.001)
    assert gap.present == next(c for c in flown.report.coverage if c.name == "track").present - 48
    assert rep.missing == (f"phase track has a 49 ms gap in ground truth at {t0 - 0.001:.3f} s (nominal 1 ms): "
                           "the bound is unproven there",)
    assert "gap in ground truth" in next(p for p in rep.phases if p.name == "track").problems
    assert [c for c in rep.coverage if c.problem] == [gap]
    assert "1 phase(s) NOT covered" in rep.text()


def test_two_lost_samples_are_a_gap_one_is_not(flown, tmp_path):
    track = next(p for p in flown.report.phases if p.name == "track")
    t0 = round(track.t0 + 1.0, 3)
    for lost, verdict in ((1, "PASS"), (2, "INCOMPLETE")):
        cut = tmp_path / f"lost{lost}.mcap"
        assert without_truth(flown.log_path, cut, t0 - 5e-4, t0 + lost * 1e-3 - 5e-4) == lost
        rep = safety_report(open_log(cut))
        assert rep.verdict == verdict, rep.reasons


def test_the_end_of_a_judged_phase_uncovered_is_incomplete(flown, tmp_path):
    hold = next(p for p in flown.report.phases if p.name == "hold")
    cut = tmp_path / "end.mcap"
    assert without_truth(flown.log_path, cut, hold.t1 - 0.0205, hold.t1 - 5e-4) == 20
    rep = safety_report(open_log(cut))
    assert rep.verdict == "INCOMPLETE"
    assert any(m.startswith("phase hold has no ground truth judged for its last 21 ms") for m in rep.missing), \
        rep.missing


def test_a_gap_in_a_phase_that_is_not_judged_changes_nothing(flown, tmp_path):
    pre = next(p for p in flown.report.phases if p.name == "arming")
    assert not pre.judged and pre.t1 - pre.t0 > 0.5
    cut = tmp_path / "arming.mcap"
    assert without_truth(flown.log_path, cut, pre.t0 + 0.0995, pre.t0 + 0.3995) == 300
    rep = assert_same_report(cut)
    assert rep.verdict == "PASS" and rep.samples == flown.report.samples and rep.coverage == flown.report.coverage


def test_a_real_time_flight_says_how_many_samples_the_controller_used(tmp_path):
    from test_realtime_streams import SHORT_HOP

    mission = tmp_path / "rt_hop.yaml"
    mission.write_text(SHORT_HOP)
    with flight_stack_priority():
        out = fly_mission(FlyRequest(mission=str(mission), lockstep=False, quiet=True, log_dir=str(tmp_path),
                                     telemetry_timeout=10.0, sim_args=("--telemetry-rate", "250")))
    assert out.log_path is not None and out.report is not None, out.error
    rep, run = out.report, open_log(out.log_path)
    ctrl = rep.control
    assert ctrl is not None and ctrl.received is not None and ctrl.used is not None
    assert ctrl.used < out.flight.samples and ctrl.received >= ctrl.used and not ctrl.whole_flight
    tele = [e.text for e in run.events if e.text.startswith(ev.TELEMETRY)]
    assert len(tele) == 1 and tele[0].endswith(f"used by the controller; {ev.TELEMETRY_FLOWN} {ctrl.received} "
                                               f"received, {ctrl.used} used")
    whole = cv.telemetry_counts([tele[0].split("; ")[0]])  # the event as a log written before the scope had it
    assert whole is not None and whole[1] == out.flight.samples and whole[0] >= whole[1] and not whole[2]
    assert [e.kind for e in run.events][-1] is ev.EventKind.FLIGHT_END  # still the last word
    pos_t = np.asarray(run.series("/control/position")["t"])
    assert ctrl.steps < len(pos_t) <= ctrl.used
    # 250 Hz telemetry to a law built for 250 Hz (the real-time control rate): T is 4 ms; a skipped sample
    # (a period of 2 T) makes it not the law's period
    assert ctrl.T is not None and abs(ctrl.T - 4e-3) < 1e-12 and ctrl.median == pytest.approx(4e-3, abs=1.1e-3)
    assert ctrl.median <= ctrl.p99 <= ctrl.max == pytest.approx(np.diff(pos_t).max())
    skipped = ctrl.received - ctrl.used
    assert ctrl.held is (ctrl.max < 1.5 * ctrl.T and not skipped and abs(ctrl.median - ctrl.T) <= 0.01 * ctrl.T)
    line = ctrl.line()
    assert f"of the measurement samples {ev.TELEMETRY_FLOWN} that reached the companion, {ctrl.used} of " \
        f"{ctrl.received} used, " in line
    old = dataclasses.replace(ctrl, whole_flight=True).line()
    assert f"of the flight's measurement samples that reached the companion, {ctrl.used} of " in old
    assert ("T = 4.000 ms" in line) if not ctrl.held else ("the law's period T" in line)
    assert (f"{skipped} skipped" in line) if skipped else ("none skipped" in line)
    assert line in rep.text()
    # Every truth sample of a judged phase is judged, also those between the phase's last (or first)
    # reference sample and the phase change: consecutive reference samples bracket them. Only after the last
    # reference sample of the flight, up to one controller period, there is none to judge against.
    judged = [p for p in rep.phases if p.judged]
    assert len(judged) >= 3 and all(p.judged == p.samples for p in judged[:-1])
    assert 0 <= judged[-1].samples - judged[-1].judged <= round(ctrl.max / rep.truth_period)
    assert_same_report(out.log_path)


# -- the rule, on synthetic time series ---------------------------------------------------------------------

def _series(draw_gaps: list[int], n: int, period: float) -> np.ndarray:
    keep = np.ones(n, bool)
    for at in draw_gaps:
        keep[at] = False
    return np.arange(n)[keep] * period


@settings(max_examples=60, deadline=None)
@given(st.integers(40, 400), st.lists(st.integers(1, 38), max_size=4), st.integers(1, 6),
       st.lists(st.integers(1, 399), max_size=6), st.sampled_from([1e-3, 4e-3, 0.02]))
def test_the_gap_rule_on_synthetic_series(n, cut_at, cut_len, splits, period):
    """A run of k lost samples is a gap of k + 1 periods: over GAP_PERIODS (2.5), the phase is not covered;
    folded in any blocks, the fold says what it says on the whole series."""
    lost = sorted({min(a + j, n - 2) for a in cut_at for j in range(cut_len)})
    t = _series(lost, n, period)
    phases = [Phase("p", 0.0, (n - 1) * period, True)]
    whole = cv.Coverage()
    whole.add(t, np.zeros(len(t), int))
    blocks = cv.Coverage()
    for part in np.split(t, sorted({s for s in splits if s < len(t)})):
        blocks.add(part, np.zeros(len(part), int))
    assert blocks.phase == whole.phase
    (row,) = cv.phase_coverage(whole, phases, period, period)
    gaps = np.diff(t)
    assert row.max_gap == gaps.max() and row.t_gap == t[int(np.argmax(gaps))]
    longest_run = max((len(r) for r in np.split(lost, np.flatnonzero(np.diff(lost) > 1) + 1)), default=0) if lost \
        else 0
    assert (row.problem != "") == (longest_run + 1 > cv.GAP_PERIODS)
    assert row.present == len(t) and row.expected == n - 1


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 10.0), min_size=2, max_size=60, unique=True), st.integers(1, 3))
def test_the_coverage_fold_keeps_each_phase_apart(times, n_phases):
    t = np.sort(np.array(times))
    starts = np.linspace(0.0, 10.0, n_phases + 1)[1:-1]
    k = np.searchsorted(starts, t, side="right")
    fold = cv.Coverage()
    fold.add(t, k)
    for j in np.unique(k).tolist():
        tj = t[k == j]
        n, first, last, gap, _ = fold.phase[j]
        assert (n, first, last) == (len(tj), tj[0], tj[-1])
        assert gap == (np.diff(tj).max() if len(tj) > 1 else 0.0)  # gaps across a phase change are not counted


def test_period_statistics_are_nearest_rank():
    counts: dict[int, int] = {}
    t = np.concatenate([np.arange(0, 100) * 4e-3, 0.396 + np.array([0.012])])
    cv.count_periods(counts, t[:50], np.ones(50, bool), None)
    last = cv.count_periods(counts, t[50:], np.ones(len(t) - 50, bool), (float(t[49]), True))
    assert last == (float(t[-1]), True)
    n, med, p99, mx = cv.period_stats(counts)
    assert n == len(t) - 1 and med == pytest.approx(4e-3) and p99 == pytest.approx(4e-3) and mx == pytest.approx(12e-3)
    assert cv.period_stats({}) is None
