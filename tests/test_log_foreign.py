"""The reader also reads MCAP files it did not write: mcap's own Writer, unchunked, lz4, no indexes."""

from __future__ import annotations

import numpy as np
import pytest
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.writer import CompressionType, IndexType, Writer
from mcap_protobuf.writer import Writer as ProtobufWriter

from spgc_drone.log.reader import open_log
from spgc_drone.log.schemas import SignalLayout


@pytest.mark.parametrize(
    "options",
    [
        {"compression": CompressionType.ZSTD},
        {"compression": CompressionType.LZ4, "chunk_size": 4096},
        {"compression": CompressionType.NONE, "index_types": IndexType.NONE},
        {"use_chunking": False},
    ],
    ids=["zstd", "lz4-small-chunks", "no-index", "unchunked"],
)
def test_signal_topics_from_the_reference_writer(tmp_path, options):
    path = tmp_path / "foreign.mcap"
    e1 = np.random.default_rng(0).normal(size=(500, 3))
    layout_a = SignalLayout.infer("/a", {"e1": e1[0], "flag": True})
    layout_b = SignalLayout.infer("/b", {"x": 1.0})
    with open(path, "wb") as f:
        w = Writer(f, **options)
        w.start()
        sa = w.register_schema(layout_a.full_name, "protobuf", layout_a.file_descriptor_set())
        sb = w.register_schema(layout_b.full_name, "protobuf", layout_b.file_descriptor_set())
        ca = w.register_channel("/a", "protobuf", sa)
        cb = w.register_channel("/b", "protobuf", sb)
        for k in range(500):  # interleaved channels, as most writers do
            t = k * 1e-3
            w.add_message(ca, k * 1_000_000, layout_a.encode(t, {"e1": e1[k], "flag": k % 2 == 0}), k * 1_000_000)
            if k % 3 == 0:
                w.add_message(cb, k * 1_000_000, layout_b.encode(t, {"x": float(k)}), k * 1_000_000)
        w.finish()
    run = open_log(path)
    a, b = run.series("/a"), run.series("/b")
    np.testing.assert_array_equal(a["e1"], e1)
    np.testing.assert_array_equal(a["flag"], np.arange(500) % 2 == 0)
    np.testing.assert_array_equal(b["x"], np.arange(0, 500, 3, dtype=float))
    assert run.complete and run.topics["/b"].count == 167


def test_foxglove_messages_decode_through_the_schema_in_the_file(tmp_path):
    path = tmp_path / "pose.mcap"
    with open(path, "wb") as f:
        w = ProtobufWriter(f)
        for k in range(20):
            msg = PoseInFrame(frame_id="world")
            msg.pose.position.x = float(k)
            msg.timestamp.seconds, msg.timestamp.nanos = k, 5
            w.write_message("/pose", msg, log_time=k * 10**9, publish_time=k * 10**9)
        w.finish()
    s = open_log(path).series("/pose")
    np.testing.assert_array_equal(s["pose.position.x"], np.arange(20.0))
    np.testing.assert_allclose(s["timestamp"], np.arange(20) + 5e-9)
    np.testing.assert_array_equal(s["t"], np.arange(20.0))
