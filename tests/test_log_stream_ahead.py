"""stream() may read ahead in a thread of its own (STREAM_AHEAD): the same batches as one thread, errors
raised where they were, nothing left running when the consumer stops; lz4 chunks (the recorder's default)
and zstd chunks (older logs) read and report the same. Real MCAP files throughout."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from mcap.reader import make_reader

from spgc_drone.log import evidence as rp
from spgc_drone.log import reader as reader_mod
from spgc_drone.log import report_pass
from spgc_drone.log.reader import open_log
from spgc_drone.log.report import safety_report
from spgc_drone.log.report_stream import safety_report_streamed
from spgc_drone.log.scan import LogFormatError
from spgc_drone.log.synthetic import write_synthetic_run


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """The same 30 s run written with lz4 chunks and with zstd chunks (the format of older logs)."""
    return {c: write_synthetic_run(tmp_path_factory.mktemp(c), 30.0, violation_at=15.0, compression=c).path
            for c in ("lz4", "zstd")}


def _batches(path, monkeypatch, ahead: int) -> list[tuple[int, dict]]:
    monkeypatch.setattr(reader_mod, "STREAM_AHEAD", ahead)
    run = open_log(path)
    return [(run.stream_chunk, {t: {k: np.array(v) for k, v in c.items()} for t, c in b.items()})
            for b in run.stream(rp.REPORT_FIELDS)]


def _reader_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "spgc-log-read" and t.is_alive()]


def test_reading_ahead_gives_the_batches_of_one_thread(logs, monkeypatch):
    one = _batches(logs["lz4"], monkeypatch, 0)
    ahead = _batches(logs["lz4"], monkeypatch, 2)
    assert len(one) > 2  # several batches, so the thread really runs ahead
    assert [c for c, _ in one] == [c for c, _ in ahead]
    for (_, a), (_, b) in zip(one, ahead, strict=True):
        assert set(a) == set(b)
        for topic in a:
            assert set(a[topic]) == set(b[topic])
            for name in a[topic]:
                np.testing.assert_array_equal(a[topic][name], b[topic][name])
    assert not _reader_threads()


def test_a_consumer_that_stops_early_stops_the_reader_thread(logs, monkeypatch):
    monkeypatch.setattr(reader_mod, "STREAM_AHEAD", 2)
    run = open_log(logs["lz4"])
    stream = run.stream(rp.REPORT_FIELDS)
    first = next(stream)
    assert rp.TOPIC_TRUTH in first and _reader_threads()
    stream.close()
    assert not _reader_threads()


@pytest.mark.parametrize("ahead", [0, 2])
def test_a_damaged_chunk_is_raised_to_the_consumer_naming_the_chunk(logs, tmp_path, monkeypatch, ahead):
    monkeypatch.setattr(reader_mod, "STREAM_AHEAD", ahead)
    src = logs["lz4"]
    with open(src, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    k = len(chunks) // 2
    data = bytearray(src.read_bytes())
    ci = chunks[k]
    start = ci.chunk_start_offset + ci.chunk_length - ci.compressed_size  # the compressed bytes
    data[start : start + 400] = bytes(400)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    run = open_log(bad)
    seen = 0
    with pytest.raises(LogFormatError, match=rf"bad\.mcap: chunk {k} at byte \d+ .*the file is damaged there"):
        for _ in run.stream(rp.REPORT_FIELDS):
            seen += 1
    assert seen >= 1  # the batches before the damaged chunk came through first
    assert not _reader_threads()


def test_lz4_and_zstd_logs_of_the_same_run_read_and_report_the_same(logs):
    compression = {}
    for c, path in logs.items():
        with open(path, "rb") as f:
            compression[c] = {ci.compression for ci in make_reader(f).get_summary().chunk_indexes}
    assert compression == {"lz4": {"lz4"}, "zstd": {"zstd"}}  # the recorder wrote what it was asked
    new, old = (open_log(logs[c]) for c in ("lz4", "zstd"))
    for topic in (rp.TOPIC_TRUTH, rp.TOPIC_POSITION, "/mavlink/in"):
        assert new.topics[topic].count == old.topics[topic].count > 0
    for name, col in new.series(rp.TOPIC_POSITION).items():
        np.testing.assert_array_equal(col, old.series(rp.TOPIC_POSITION)[name])
    assert new.mavlink("in").frames == old.mavlink("in").frames
    reports = {c: safety_report(open_log(p)) for c, p in logs.items()}
    assert reports["lz4"].verdict == "FAIL"  # the violation at 15 s, in both
    text = {c: r.text().replace(str(logs[c]), "LOG") for c, r in reports.items()}
    assert text["lz4"] == text["zstd"]
    # the one pass and the two passes agree on the old format too
    for path in logs.values():
        one = report_pass.safety_report_one_pass(open_log(path))
        assert one.text() == safety_report_streamed(open_log(path)).text()
