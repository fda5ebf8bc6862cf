"""Recorder -> MCAP -> reader: every topic comes back exactly; files are valid for the reference reader."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from spgc_drone.log.decode import message_class
from spgc_drone.log.reader import open_log
from spgc_drone.log.recorder import Recorder
from spgc_drone.log.schemas import SignalError, SignalLayout
from spgc_drone.log.synthetic import WORLD, write_synthetic_run

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=60, deadline=None)
@given(
    x=finite,
    flag=st.booleans(),
    k=st.integers(-(2**62), 2**62),
    vec=st.lists(finite, min_size=0, max_size=6),
    bools=st.lists(st.booleans(), max_size=5),
    text=st.text(max_size=20),
    t=finite,
)
def test_signal_encoding_matches_protobuf_library(x, flag, k, vec, bools, text, t):
    # vec goes in once as a numpy array and once as a plain list (two encoder paths)
    fields = {"x": x, "flag": flag, "k": k, "vec": np.array(vec, dtype=float), "lst": vec, "bools": bools, "text": text}
    layout = SignalLayout.infer("/any/topic", {**fields, "vec": np.zeros(1), "lst": [0.0], "bools": [True]})
    cls = message_class(layout.full_name, layout.file_descriptor_set())
    data = layout.encode(t, fields)
    assert data == layout.encode_reference(t, fields)  # the unrolled hot path matches the definition
    msg = cls.FromString(data)
    assert msg.t == t
    assert (msg.x, msg.flag, msg.k, msg.text) == (x, flag, k, text)
    assert list(msg.vec) == vec and list(msg.lst) == vec
    assert list(msg.bools) == bools


def test_signal_with_other_fields_than_its_first_message_is_refused(tmp_path):
    with Recorder.create(tmp_path, "m") as rec:
        rec.signal("/s", 0.0, a=np.zeros(3), b=1.0)
        with pytest.raises(SignalError, match=r"missing \['b'\], unexpected \['c'\]"):
            rec.signal("/s", 0.001, a=np.zeros(3), c=1.0)


def test_every_topic_reads_back_exactly(tmp_path):
    run_in = write_synthetic_run(tmp_path, duration=1.5, seed=4)
    run = open_log(run_in.path)
    assert run.complete
    ref, truth, pos = run.series("/reference"), run.series("/truth"), run.series("/control/position")
    np.testing.assert_array_equal(ref["t"], run_in.t)
    np.testing.assert_array_equal(ref["p_d"], run_in.p_d)
    np.testing.assert_array_equal(truth["p"], run_in.p)
    np.testing.assert_array_equal(pos["e1"], run_in.e1)
    assert pos["violation"].dtype == bool and not pos["violation"].any()
    assert truth["collision"].dtype == bool and truth["min_distance"].shape == (len(run_in.t),)
    assert [e.text for e in run.events][:3] == ["armed", "took off", "tracking start"]
    frames_in, frames_out = run.mavlink("in"), run.mavlink("out")
    assert frames_in.frames == [f for _, f in run_in.mavlink_in]
    assert frames_out.frames == [f for _, f in run_in.mavlink_out]
    np.testing.assert_array_equal(frames_in.t, run_in.t)
    # recorded order alternates in (telemetry of step k) and out (command of step k)
    directions = [d for _, d, _ in run.mavlink_sequence()][:6]
    assert directions == ["in", "out"] * 3
    assert run.metadata["seed"] == 4 and run.metadata["world"] == WORLD
    assert run.mission_text.startswith("# synthetic mission")
    pose = run.series("/vehicle/pose")
    assert np.allclose(np.diff(pose["t"]), 0.01)  # rate-limited to 100 Hz
    assert pose["frame_id"][0] == "world"


def test_reference_mcap_reader_agrees(tmp_path):
    run_in = write_synthetic_run(tmp_path, duration=1.0, mavlink=False)
    with open(run_in.path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        e1 = [list(d.e1) for _, ch, _, d in reader.iter_decoded_messages(topics=["/control/position"])]
        scenes = [d for _, _, _, d in reader.iter_decoded_messages(topics=["/scene"])]
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
    assert times == sorted(times) and len(times) == summary.statistics.message_count
    assert metadata["spgc.run"]["name"] == "synthetic" and attachments == ["mission.yaml"]
    run = open_log(run_in.path)
    assert counts == {name: info.count for name, info in run.topics.items()}
    assert summary.statistics.message_count == run.message_count
    np.testing.assert_array_equal(np.array(e1), run_in.e1)
    assert len(scenes) >= 1
    obstacles = next(e for e in scenes[0].entities if e.id == "obstacles")
    assert (len(obstacles.cylinders), len(obstacles.cubes), len(obstacles.spheres)) == (1, 1, 1)


def test_two_recorders_never_overwrite(tmp_path):
    a = Recorder.create(tmp_path, "same")
    b = Recorder.create(tmp_path, "same")
    a.close()
    b.close()
    assert a.path != b.path and a.path.exists() and b.path.exists()


def test_non_mcap_file_gives_a_clear_error(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"hello, not a log")
    with pytest.raises(ValueError, match=r"x.mcap: not an MCAP file"):
        open_log(bad)


def test_negative_time_is_refused_with_the_reason(tmp_path):
    with Recorder.create(tmp_path, "neg") as rec, pytest.raises(ValueError, match="sim time must be >= 0"):
        rec.signal("/s", -1.0, a=1.0)


def test_variable_length_fields_fall_back_to_per_message_decoding(tmp_path):
    with Recorder.create(tmp_path, "ragged") as rec:
        rec.signal("/s", 0.0, a=[1.0], name="x")
        rec.signal("/s", 0.5, a=[1.0, 2.0, 3.0], name="longer")
    s = open_log(rec.path).series("/s")
    assert list(s["name"]) == ["x", "longer"] and list(s["a"][1]) == [1.0, 2.0, 3.0]
    np.testing.assert_array_equal(s["t"], [0.0, 0.5])


def test_extra_transforms_go_to_tf_with_the_map_frame(tmp_path):
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

    with Recorder.create(tmp_path, "tf", pose_rate_hz=None) as rec:
        link = FrameTransform(parent_frame_id="world", child_frame_id="link1")
        link.translation.x = 0.5
        rec.transforms(0.25, [link])
    msgs = open_log(rec.path).messages("/tf")
    last = msgs[-1][1]
    assert msgs[-1][0] == 0.25
    assert [(f.parent_frame_id, f.child_frame_id) for f in last.transforms] == [("map", "world"), ("world", "link1")]
    assert last.transforms[1].translation.x == 0.5
