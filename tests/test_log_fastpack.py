"""The recorder's fast packers give the general path's bytes: signal records packed with one struct call,
MAVLink frame records, and whole records handed to the writer (``add_record``) against ``add_message``."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.log.container import FastMcapWriter, message_record
from spgc_drone.log.schemas import SignalLayout, encode_mavlink_frame, mavlink_frame_record

floats = st.floats(width=64)  # NaN and infinities included: the bytes must still agree
NAMES = ("a", "b", "c", "d", "e")


def _array(draw, n: int):
    """A float array of n items as a list, a tuple or a float64 (or other dtype) ndarray."""
    items = draw(st.lists(floats, min_size=n, max_size=n))
    form = draw(st.sampled_from(["list", "tuple", "f8", "f4", "col", "i8"]))
    if form == "list":
        return items
    if form == "tuple":
        return tuple(items)
    if form == "f4":
        return np.array(items, dtype=np.float32) if all(map(math.isfinite, items)) else np.array(items)
    if form == "col":  # a column: encode flattens it
        return np.array(items, dtype=float).reshape(-1, 1)
    if form == "i8":
        return np.arange(n, dtype=np.int64)
    return np.array(items, dtype=float)


@st.composite
def layout_and_samples(draw):
    """A topic's first sample (fixing its layout) and later samples, some with other lengths or types."""
    kinds = draw(st.lists(st.sampled_from(["float", "bool", "int", "array", "str"]), min_size=0, max_size=5))
    lengths = [draw(st.integers(0, 5)) for _ in kinds]

    def sample(vary: bool):
        fields = {}
        for name, kind, n in zip(NAMES, kinds, lengths, strict=False):
            if kind == "float":
                fields[name] = draw(floats)
            elif kind == "bool":
                fields[name] = draw(st.booleans())
            elif kind == "int":
                fields[name] = draw(st.integers(-(2**63), 2**63 - 1))
            elif kind == "str":
                fields[name] = draw(st.text(max_size=8))
            else:
                fields[name] = _array(draw, draw(st.integers(0, 6)) if vary and draw(st.booleans()) else n)
        return fields

    return sample(False), [sample(True) for _ in range(draw(st.integers(1, 4)))]


def _same(fast, general):
    """Both give the same bytes, or both raise the same kind of error."""
    try:
        want = general()
    except Exception as exc:  # noqa: BLE001 - whatever the general path raises, the fast one must too
        with pytest.raises(type(exc)):
            fast()
        return
    assert fast() == want


@settings(max_examples=300, deadline=None)
@given(case=layout_and_samples(), t=floats.filter(math.isfinite), seq=st.integers(0, 2**32 - 1),
       ns=st.integers(0, 2**64 - 1), channel=st.integers(1, 2**16 - 1))
def test_signal_records_are_the_general_encoding(case, t, seq, ns, channel):
    first, later = case
    layout = SignalLayout.infer("/any/topic", first)
    by_name = layout.record_encoder(channel, first)
    by_value = layout.values_encoder(channel, first)
    for fields in [first, *later]:
        def general(fields=fields):
            return message_record(channel, ns, layout.encode_reference(t, fields), ns, seq)

        _same(lambda fields=fields: by_name(seq, ns, t, fields), general)
        _same(lambda fields=fields: by_value(seq, ns, t, *fields.values()), general)


def test_signal_records_refuse_what_the_general_path_refuses():
    first = {"e1": np.zeros(3), "k": 1.0}
    layout = SignalLayout.infer("/s", first)
    record = layout.record_encoder(1, first)
    with pytest.raises(ValueError, match="missing"):
        record(1, 0, 0.0, {"e1": np.zeros(3), "j": 1.0})
    with pytest.raises(ValueError, match="out of range"):
        record(2**32, 0, 0.0, first)  # the sequence is 32-bit
    assert record(1, 5, 0.5, {"e1": [1.0, 2.0], "k": 2.0}) == message_record(
        1, 5, layout.encode(0.5, {"e1": [1.0, 2.0], "k": 2.0}), 5, 1)  # another length: the general path


@settings(max_examples=200, deadline=None)
@given(raw=st.binary(max_size=600), t=floats, seq=st.integers(0, 2**32 - 1), ns=st.integers(0, 2**64 - 1),
       channel=st.integers(1, 2**16 - 1))
def test_mavlink_frame_records_are_the_general_encoding(raw, t, seq, ns, channel):
    want = message_record(channel, ns, encode_mavlink_frame(t, raw), ns, seq)
    assert mavlink_frame_record(channel, seq, ns, t, raw) == want


def _write(messages, use_records: bool, chunk_size: int) -> bytes:
    out = io.BytesIO()
    w = FastMcapWriter(out, chunk_size=chunk_size, compression="", max_lag_s=0.002)
    w.start()
    schema = w.register_schema("x", "jsonschema", b"{}")
    channels = [w.register_channel(f"/c{k}", "json", schema) for k in range(3)]
    for k, (c, log_time, data) in enumerate(messages):
        if k % 7 == 6:
            w.flush()
        if use_records:
            w.add_record(channels[c], log_time, message_record(channels[c], log_time, data, log_time, k))
        else:
            w.add_message(channels[c], log_time, data, log_time, k)
    w.finish()
    return out.getvalue()


@settings(max_examples=100, deadline=None)
@given(messages=st.lists(st.tuples(st.integers(0, 2), st.integers(0, 5_000_000), st.binary(max_size=40)),
                         max_size=60),
       chunk_size=st.sampled_from([64, 512, 1 << 20]))
def test_whole_records_make_the_same_file_as_messages(messages, chunk_size):
    """Late messages (inside the reorder window and past it: clamped), chunk cuts and flushes included."""
    assert _write(messages, True, chunk_size) == _write(messages, False, chunk_size)


class _Kept(io.BytesIO):
    def close(self) -> None:  # the recorder closes its stream; keep the bytes readable
        pass


def _recorder():
    from spgc_drone.log.recorder import Recorder

    stream = _Kept()
    return Recorder("/dev/null", stream, {"mission_name": "fastpack"}, chunk_size=2048,
                    unix_epoch_ns=1_700_000_000 * 10**9), stream


TOPICS = {"/a": ("x", "v"), "/b": ("q", "flag", "n"), "/c": ("w",)}


@st.composite
def steps(draw):
    """A run: per step, frames received, some topics' samples (other lengths now and then), sometimes a
    series of past samples of /c (as the truth is logged) and an event."""
    out = []
    for k in range(draw(st.integers(1, 40))):
        frames = draw(st.lists(st.binary(min_size=1, max_size=30), max_size=2))
        topics = draw(st.lists(st.sampled_from(sorted(TOPICS)), unique=True, max_size=3))
        samples = []
        for topic in topics:
            n = draw(st.sampled_from([3, 3, 3, 2]))
            if topic == "/a":
                values = (draw(floats), draw(st.sampled_from([np.arange(n, dtype=float), [0.5] * n])))
            elif topic == "/b":
                values = ((1.0, 0.0, 0.0, 0.0), draw(st.booleans()), draw(st.integers(-5, 5)))
            else:
                values = ([float(k)] * n,)
            samples.append((topic, TOPICS[topic], values))
        series = draw(st.integers(0, 3)) if k % 5 == 4 else 0
        out.append((k * 0.25, frames, samples, series, draw(st.booleans())))
    return out


def _replay(run, batched: bool) -> bytes:
    rec, stream = _recorder()
    for t, frames, samples, series, event in run:
        for raw in frames:  # written at once (the held recorder's release) or held until the next write
            (rec.write_frame if batched else rec.mavlink)(t, "in", raw)
        if batched:
            rec.signals(t, *samples)
        else:
            for topic, names, values in samples:
                rec.signal(topic, t, **dict(zip(names, values, strict=True)))
        ts = [t - 0.1 * (j + 1) for j in range(series)][::-1]
        ts = [x for x in ts if x >= 0.0]
        rows = [([x, x, x],) for x in ts]
        if batched:
            rec.signal_series("/c", TOPICS["/c"], ts, rows)
        else:
            for x, row in zip(ts, rows, strict=True):
                rec.signal("/c", x, w=row[0])
        rec.mavlink(t, "out", b"sp")
        if event:
            rec.event(t, "info", "step")
    rec.close()
    return stream.getvalue()


@settings(max_examples=60, deadline=None)
@given(run=steps())
def test_batched_signals_write_the_same_file_as_one_call_each(run):
    """Recorder.signals, signal_series and write_frame against signal and mavlink: the same file, byte for
    byte (first samples, other lengths, periodic re-publication and chunk cuts included)."""
    assert _replay(run, True) == _replay(run, False)


def test_batched_signals_refuse_other_fields_as_signal_does():
    from spgc_drone.log.schemas import SignalError

    rec, _ = _recorder()
    rec.signals(0.0, ("/a", ("x", "v"), (1.0, [1.0, 2.0])))
    with pytest.raises(SignalError, match=r"missing \['v'\], unexpected \['y'\]"):
        rec.signals(0.001, ("/a", ("x", "y"), (1.0, [1.0, 2.0])))
    with pytest.raises(SignalError, match="2 field names"):
        rec.signals(0.002, ("/a", ("x", "v"), (1.0,)))
    rec.close()


@settings(max_examples=300, deadline=None)
@given(ns=st.integers(0, 2**63 - 1), position=st.tuples(floats, floats, floats),
       orientation=st.tuples(floats, floats, floats, floats),
       frames=st.sampled_from([("world", "base_link", "map"), ("", "b", "m"), ("wörld", "", "")]))
def test_pose_wire_bytes_are_the_protobuf_librarys(ns, position, orientation, frames):
    from spgc_drone.log.posewire import pose_messages
    from spgc_drone.log.recorder import _pose_wire_agrees, pose_messages_library

    assert _pose_wire_agrees()  # else the recorder writes through the library (slower, the same bytes)
    assert pose_messages(ns, *frames, position, orientation) == pose_messages_library(ns, *frames, position,
                                                                                      orientation)
