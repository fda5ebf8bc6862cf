"""MCAP times on the Unix epoch, sim seconds in payloads, one schema per type, the file in log-time order.

The flight test reads a real `spgc fly` log (in-process simulator: the MAVLink stream is still recorded)
with the plain `mcap` library, in file order, as a player streams it.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import DataEnd, Schema
from mcap.stream_reader import StreamReader

from spgc_drone.companion.run import EXIT_OK, FlyRequest, fly_mission
from spgc_drone.log.container import FastMcapWriter
from spgc_drone.log.reader import open_log
from spgc_drone.log.recorder import Recorder

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
DAY_NS = 86_400 * 10**9


def _file_order(path: Path) -> tuple[list[int], list[str], list[str]]:
    """log times in file order (plain mcap reader, no reordering), schema records in the data section, and
    the summary's schema names."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
        names = [s.name for s in reader.get_summary().schemas.values()]
    data_schemas = []
    with open(path, "rb") as f:
        for r in StreamReader(f).records:
            if isinstance(r, DataEnd):
                break  # the summary repeats them, as it should
            if isinstance(r, Schema):
                data_schemas.append(r.name)
    return times, data_schemas, names


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    t0 = time.time_ns()
    out = fly_mission(FlyRequest(mission=str(MISSIONS / "hover.yaml"), quiet=True, inprocess=True,
                                 log_dir=str(tmp_path_factory.mktemp("logs"))))
    assert out.exit_code == EXIT_OK, out.error
    return out, t0


def test_flight_log_is_on_the_epoch_in_order_with_one_schema_per_type(flight):
    out, t0 = flight
    times, data_schemas, names = _file_order(out.log_path)
    assert len(times) > 10_000
    out_of_order = int(np.count_nonzero(np.diff(np.asarray(times, dtype=np.int64)) < 0))
    assert out_of_order == 0
    assert abs(times[0] - t0) < DAY_NS and abs(times[-1] - time.time_ns()) < DAY_NS  # today, not 1970
    assert len(names) == len(set(names)) and "spgc.MavlinkFrame" in names
    assert sorted(data_schemas) == sorted(set(data_schemas))  # each type's schema record written once
    run = open_log(out.log_path)
    assert run.unix_epoch_ns == times[0] - round(run.start_time * 1e9)
    assert abs(run.unix_epoch_ns - t0) < DAY_NS
    assert 0.0 <= run.start_time < 1.0 and run.duration > 5.0  # readers work in sim seconds
    truth = run.series("/truth")
    assert truth["t"][0] < 60.0 and np.all(np.diff(truth["t"]) >= 0)
    assert run.events[0].t < 1.0 and run.events[-1].t <= run.end_time + 1e-9
    assert run.other_metadata.get("spgc.writer") is None  # no message needed its time moved
    # the simulator's SYSTEM_TIME is on the same epoch: sim time 0 is unix_epoch_ns
    from pymavlink.dialects.v20 import common as mav

    parser = mav.MAVLink(None)
    stamps = []
    for frame in run.mavlink("in").frames:
        msg = parser.parse_char(frame)
        if msg is not None and msg.get_type() == "SYSTEM_TIME":
            stamps.append((msg.time_unix_usec, msg.time_boot_ms))
    assert stamps
    for unix_us, boot_ms in stamps:
        assert abs(unix_us - run.unix_epoch_ns // 1000 - boot_ms * 1000) < 1000


def test_buffered_batches_of_past_samples_are_written_in_time_order(tmp_path):
    """A source that logs 200 past samples at once (as the companion logs ground truth) still gives a file in
    log-time order, with every sample at its own time."""
    with Recorder.create(tmp_path, "batch", unix_epoch_ns=1_700_000_000 * 10**9) as rec:
        pending = []
        for k in range(3000):
            t = k / 1000.0
            rec.signal("/control/position", t, e1=np.full(3, t), violation=False)
            pending.append(t)
            if len(pending) == 200:
                for tp in pending:
                    rec.signal("/truth", tp, p=np.full(3, tp))
                pending.clear()
            if k % 500 == 0:
                rec.event(t, "info", f"step {k}")
    times, _, _ = _file_order(rec.path)
    assert np.all(np.diff(np.asarray(times, dtype=np.int64)) >= 0)
    assert times[0] == 1_700_000_000 * 10**9
    run = open_log(rec.path)
    truth = run.series("/truth")
    np.testing.assert_array_equal(truth["t"], np.arange(3000) / 1000.0)
    np.testing.assert_array_equal(run.log_times("/truth"), truth["t"])  # log time = the sample's own time
    np.testing.assert_array_equal(truth["p"][:, 0], truth["t"])
    assert [e.t for e in run.events] == [k / 1000.0 for k in range(0, 3000, 500)]
    assert "spgc.writer" not in run.other_metadata


def test_a_message_later_than_the_window_is_moved_and_counted(tmp_path):
    path = tmp_path / "late.mcap"
    with open(path, "wb") as f:
        w = FastMcapWriter(f, chunk_size=1024, max_lag_s=0.001)
        w.start()
        cid = w.register_channel("/x", "json", w.register_schema("x", "jsonschema", b"{}"))
        for k in range(100):
            w.add_message(cid, k * 10**6, b"%d" % k, k * 10**6, k)
        w.flush()
        w.add_message(cid, 0, b"late", 0, 100)  # 99 ms late, after its chunk is on disk
        w.finish()
    times, _, _ = _file_order(path)
    assert np.all(np.diff(times) >= 0) and len(times) == 101
    with open(path, "rb") as f:
        reader = make_reader(f)
        last = list(reader.iter_messages(log_time_order=False))[-1][2]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert last.data == b"late" and last.log_time == 99 * 10**6
    assert meta["spgc.writer"] == {"clamped_log_times": "1"}


def test_identical_schemas_are_registered_once(tmp_path):
    path = tmp_path / "s.mcap"
    with open(path, "wb") as f:
        w = FastMcapWriter(f)
        w.start()
        a = w.register_schema("spgc.MavlinkFrame", "protobuf", b"fds")
        b = w.register_schema("spgc.MavlinkFrame", "protobuf", b"fds")
        c = w.register_schema("spgc.MavlinkFrame", "protobuf", b"other")
        w.register_channel("/a", "protobuf", a)
        w.add_message(1, 0, b"", 0, 0)
        w.finish()
    assert a == b != c
    with open(path, "rb") as f:
        assert len(make_reader(f).get_summary().schemas) == 2


def test_old_logs_with_sim_time_log_times_read_the_same(tmp_path):
    """A log written with log_time = sim time (epoch 0, as before) and one on today's epoch read alike."""
    series, events = [], []
    for epoch in (0, time.time_ns()):
        with Recorder.create(tmp_path / str(epoch), "old", unix_epoch_ns=epoch) as rec:
            for k in range(1500):
                rec.signal("/reference", k / 1000.0, p_d=np.full(3, float(k)))
                rec.pose(k / 1000.0, (0.0, 0.0, -1.0), (1.0, 0.0, 0.0, 0.0))
            rec.event(1.25, "info", "tracking start")
        run = open_log(rec.path)
        assert (run.start_time, run.end_time) == (0.0, 1.499)
        series.append((run.series("/reference")["t"], run.series("/vehicle/pose")["t"],
                       run.series("/vehicle/pose")["timestamp"]))
        events.append([(e.t, e.text) for e in run.events])
    for a, b in zip(*series, strict=True):
        np.testing.assert_array_equal(a, b)
    assert events[0] == events[1] == [(1.25, "tracking start")]
