"""Samples logged as columns, 200 at a time (the flight's ground truth): the same records, byte for byte, as the
same samples logged row by row, and the batch decode of the simulator's ODOMETRY gives each sample's numbers."""

from __future__ import annotations

import io
import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from spgc_drone.companion.fastmav import FastDecoder, hot_values
from spgc_drone.companion.link import mavlink
from spgc_drone.companion.telemetry import ODOMETRY_PAYLOAD, odometry_payload, truth_columns, truth_sample
from spgc_drone.log.recorder import Recorder
from spgc_drone.log.schemas import SignalLayout

floats = st.floats(width=64)  # NaN, infinities and -0.0 included: the bytes must still agree


@st.composite
def topic_columns(draw):
    """A topic of numbers, bools, ints and float arrays, and N samples of it as rows and as columns."""
    kinds = draw(st.lists(st.sampled_from(["float", "bool", "int", "array"]), min_size=0, max_size=5))
    lengths = [draw(st.integers(0, 4)) for _ in kinds]
    n = draw(st.integers(1, 12))

    def value(kind, length):
        if kind == "float":
            return draw(floats)
        if kind == "bool":
            return draw(st.booleans())
        if kind == "int":
            return draw(st.integers(-(2**63), 2**63 - 1))
        return draw(st.lists(floats, min_size=length, max_size=length))

    rows = [tuple(value(k, m) for k, m in zip(kinds, lengths, strict=True)) for _ in range(n)]
    columns = []
    for i, (kind, length) in enumerate(zip(kinds, lengths, strict=True)):
        dtype = {"float": float, "bool": bool, "int": np.int64, "array": float}[kind]
        col = np.array([r[i] for r in rows], dtype=dtype)
        columns.append(col.reshape(n, length) if kind == "array" else col)
    ts = [draw(st.floats(0.0, 1e6)) for _ in range(n)]
    return tuple(f"f{i}" for i in range(len(kinds))), rows, columns, ts


@settings(max_examples=150, deadline=None)
@given(topic_columns(), st.integers(0, 2**32 - 13), st.integers(0, 2**63), st.integers(1, 500))
def test_columns_pack_the_records_the_rows_pack(case, seq, ns, channel):
    names, rows, columns, ts = case
    first = dict(zip(names, rows[0], strict=True))
    layout = SignalLayout.infer("/c", first)
    record = layout.values_encoder(channel, first)
    log_times = [ns + k for k in range(len(ts))]
    expected = [record(seq + k, lt, t, *row) for k, (lt, t, row) in enumerate(zip(log_times, ts, rows, strict=True))]
    got = layout.columns_encoder(channel, first)(seq, np.array(log_times, dtype=np.uint64), np.array(ts), *columns)
    assert got == expected


def test_columns_of_another_shape_or_a_string_field_are_refused():
    first = {"p": [0.0, 1.0, 2.0], "ok": True}
    encode = SignalLayout.infer("/c", first).columns_encoder(3, first)
    with pytest.raises(ValueError):
        encode(1, np.zeros(2, dtype=np.uint64), np.zeros(2), np.zeros((2, 4)), np.zeros(2, dtype=bool))
    with pytest.raises(ValueError, match="1 columns for 2 fields"):
        encode(1, np.zeros(2, dtype=np.uint64), np.zeros(2), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="out of range"):
        encode(2**32 - 1, np.zeros(2, dtype=np.uint64), np.zeros(2), np.zeros((2, 3)), np.zeros(2, dtype=bool))
    text = {"name": "x"}
    assert SignalLayout.infer("/s", text).columns_encoder(3, text) is None


def _recorded(write) -> bytes:
    stream = io.BytesIO()
    stream.close = lambda: None  # keep the bytes after the recorder closes it
    rec = Recorder("mem.mcap", stream, {"seed": 1}, unix_epoch_ns=1_766_000_000_000_000_000, chunk_size=8192)
    rec.declare("/truth", ("p", "d", "hit"), ((0.0, 0.0, 0.0), math.inf, False))
    write(rec)
    rec.close()
    return stream.getvalue()


def test_a_recorders_columns_write_the_file_its_rows_write():
    """Across the once-a-second writes too (1.9-2.3 s: the column path gives way to the rows there)."""
    rng = np.random.default_rng(5)
    batches = []
    for start in (0.0, 0.3, 1.9, 3.0):
        ts = start + np.arange(200) * 1e-3
        p = rng.normal(size=(200, 3))
        d = rng.normal(size=200)
        batches.append((ts, p, d))

    def by_rows(rec):
        for ts, p, d in batches:
            rec.signal_series("/truth", ("p", "d", "hit"), ts.tolist(),
                              [(tuple(pk), dk, dk < 0.0) for pk, dk in zip(p.tolist(), d.tolist(), strict=True)])
            rec.event(float(ts[-1]), "info", "batch")

    def by_columns(rec):
        for ts, p, d in batches:
            rec.signal_columns("/truth", ("p", "d", "hit"), ts, (p, d, d < 0.0))
            rec.event(float(ts[-1]), "info", "batch")

    rows, columns = _recorded(by_rows), _recorded(by_columns)
    assert len(rows) > 4 * 8192 and columns == rows
    times = [m.log_time for _, _, m in make_reader(io.BytesIO(columns)).iter_messages(topics=["/truth"])]
    assert len(times) == 800 and times == sorted(times)


odometry = st.tuples(
    st.integers(0, 2**53), *[st.floats(-1e3, 1e3, width=32)] * 3, *[st.floats(-1.0, 1.0, width=32)] * 4,
    *[st.floats(-1e2, 1e2, width=32)] * 6, st.sampled_from([mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_FRAME_LOCAL_NED]))


@settings(max_examples=100, deadline=None)
@given(st.lists(odometry, min_size=1, max_size=30))
def test_the_batch_decode_of_the_ground_truth_gives_each_samples_numbers(odoms):
    """The payloads as the simulator sends them (MAVLink 2 trims their trailing zeros), decoded at once, against
    truth_sample of each frame's hot tuple as the decoder unpacks it."""
    coder = mavlink.MAVLink(None, srcSystem=1, srcComponent=197)
    frames = []
    for time_usec, x, y, z, *rest, child in odoms:
        q, vel, rates = rest[0:4], rest[4:7], rest[7:10]
        frames.append(coder.odometry_encode(time_usec, mavlink.MAV_FRAME_LOCAL_NED, child, x, y, z, q, *vel, *rates,
                                            [0.0] * 21, [0.0] * 21).pack(coder))
    t, p, v, q, w = truth_columns([odometry_payload(f) for f in frames])
    decoder = FastDecoder(mavlink.MAVLink(None))
    for k, frame in enumerate(frames):
        one = truth_sample(hot_values(decoder.decode(frame)[0]))
        got = (float(t[k]), *p[k].tolist(), *v[k].tolist(), *q[k].tolist(), *w[k].tolist())
        want = (one.t, *one.p, *one.v, *one.q, *one.w)
        assert struct.pack(f"{len(want)}d", *got) == struct.pack(f"{len(want)}d", *want)
    assert all(len(odometry_payload(f)) < ODOMETRY_PAYLOAD for f in frames)  # trimmed (quality 0): padded back
