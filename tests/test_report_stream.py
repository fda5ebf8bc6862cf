"""The streamed report (two passes, running reductions) says exactly what the full-array report says."""

from __future__ import annotations

import math

import pytest

from spgc_drone.log import evidence as rp
from spgc_drone.log import reader as reader_mod
from spgc_drone.log import report_pass
from spgc_drone.log import report_stream as rs
from spgc_drone.log.reader import open_log
from spgc_drone.log.report import safety_report
from spgc_drone.log.report_stream import safety_report_streamed
from spgc_drone.log.synthetic import write_synthetic_run


def differences(a, b, where="report"):
    """Where two to_dict() trees differ (floats to 1e-9 relative: sums are folded in another order)."""
    if isinstance(a, float) and isinstance(b, float):
        same = (math.isnan(a) and math.isnan(b)) or a == b or abs(a - b) <= 1e-9 * max(1.0, abs(a))
        return [] if same else [f"{where}: {a!r} != {b!r}"]
    if isinstance(a, dict):
        return ([f"{where}: keys differ"] if set(a) != set(b) else
                [d for k in a for d in differences(a[k], b[k], f"{where}.{k}")])
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return [f"{where}: {len(a)} != {len(b)} items"]
        return [d for k, (x, y) in enumerate(zip(a, b, strict=True)) for d in differences(x, y, f"{where}[{k}]")]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def assert_same_report(path):
    run = open_log(path)
    full = rp.judge_flight(rp.load_flight(run), str(path), run.duration)
    streamed = safety_report_streamed(open_log(path))
    again = open_log(path)
    rs._second_pass(again, rs._first_pass(again))  # streamed, not the full-array fallback
    assert streamed.text() == full.text()
    assert differences(full.to_dict(), streamed.to_dict()) == []
    try:  # the one pass, where it applies (else the report reads the log twice, as above)
        one = report_pass.safety_report_one_pass(open_log(path))
    except report_pass.NotOnePass:
        one = None
    assert one is not None or full.source != "truth"  # a log with ground truth is read once
    if one is not None:
        assert one.text() == full.text()
        assert differences(full.to_dict(), one.to_dict()) == []
    assert safety_report(open_log(path)).text() == full.text()
    return streamed


@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    # 40 s at 1 kHz: many reading batches, with a bound violation, a collision and a failsafe inside them
    return write_synthetic_run(tmp_path_factory.mktemp("long"), 40.0, mavlink=False, violation_at=21.3,
                               collision_at=30.0, failsafe_at=35.0).path


def test_a_long_synthetic_log_reports_the_same_streamed_as_on_full_arrays(long_log):
    run = open_log(long_log)
    assert sum(1 for _ in run.stream(rp.REPORT_FIELDS)) > 3  # the reductions really span batches
    rep = assert_same_report(long_log)
    assert rep.verdict == "FAIL" and rep.samples == 40000
    plan = rs._first_pass(open_log(long_log))  # the per-sample memory: one time array for the topics
    assert plan.pos_t is plan.tt and plan.ref_t is plan.tt and plan.tube_t is plan.tt and len(plan.tt) == 40000
    assert any(f.startswith("left the bound") and "first at 21.300 s" in f for f in rep.failures)
    assert rep.min_margin < 0 and 21.3 <= rep.t_min_margin < 21.32


@pytest.mark.parametrize("kind", ["clean", "arm", "cut short", "no truth"])
def test_short_logs_of_every_shape_report_the_same(tmp_path, kind):
    if kind == "no truth":  # measured e1 only: the controller stream drives the judgement
        from spgc_drone.log.recorder import Recorder

        with Recorder.create(tmp_path, "measured", {"eps_lo": [0.05] * 3, "eps_hi": [0.05] * 3}) as rec:
            for k in range(3000):
                rec.signal("/control/position", k / 1000, e1=[0.01 * math.sin(k / 300), 0.0, 0.07 * (k == 2000)],
                           eps_lo=[0.05] * 3, eps_hi=[0.05] * 3)
        rep = assert_same_report(rec.path)
        assert rep.source == "measured" and rep.verdict == "FAIL"
        return
    args = {"clean": {}, "arm": {"m": 2, "eps": 0.3}, "cut short": {"flight_end": None}}[kind]
    rep = assert_same_report(write_synthetic_run(tmp_path, 2.5, mavlink=False, **args).path)
    assert rep.verdict == {"clean": "PASS", "arm": "PASS", "cut short": "INCOMPLETE"}[kind]


def _peak_bytes(report, path) -> int:
    """tracemalloc's peak while ``report`` judges the log (the file opened and its events read before)."""
    import tracemalloc

    run = open_log(path)
    _ = run.events, run.metadata
    tracemalloc.start()
    try:
        rep = report(run)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert rep.verdict == "PASS"
    return peak


def test_the_one_pass_report_holds_no_memory_that_grows_with_the_log(tmp_path_factory, monkeypatch):
    # 30 s and 90 s at 1 kHz: both span several full reading batches, so only the length differs. Read
    # without the read-ahead thread (the default): how many batches it holds ready depends on scheduling
    # (bounded, and tested in test_log_stream_ahead), which would blur a difference of a few bytes a sample
    monkeypatch.setattr(reader_mod, "STREAM_AHEAD", 0)
    short, long = (write_synthetic_run(tmp_path_factory.mktemp(f"len{s:.0f}"), s, mavlink=False).path
                   for s in (30.0, 90.0))
    extra = 60_000  # ground-truth samples the long log has more
    grown = _peak_bytes(safety_report, long) - _peak_bytes(safety_report, short)
    # the two-pass reader keeps 8 bytes of sample time a step (and a flag or two): the same measurement sees it
    grown_twice = _peak_bytes(safety_report_streamed, long) - _peak_bytes(safety_report_streamed, short)
    assert grown_twice > 8 * extra
    assert grown < 2 * extra, f"the one-pass report's peak grew {grown} bytes for {extra} more samples"
