"""Topics declared before the flight: their encoders are compiled before arming, and the log is the same."""

from __future__ import annotations

import hashlib
from pathlib import Path

from conftest import HOVER_MISSION
from foxglove_schemas_protobuf.Log_pb2 import Log
from mcap.reader import make_reader

import spgc_drone.companion.run as run
from spgc_drone.log import events as ev
from spgc_drone.log.recorder import Recorder
from spgc_drone.log.schemas import SignalLayout

NAMES = ("p_d", "e1", "violation", "margin")


def _sample(k: int) -> tuple:
    return ([0.0, 1.0, float(k)], (0.5 * k, -0.25, 1e-3), k % 2 == 0, 0.01 * k)


def _messages(path: Path) -> list[tuple]:
    with open(path, "rb") as fh:
        return [(ch.topic, m.log_time, hashlib.sha1(m.data).hexdigest())
                for _, ch, m in make_reader(fh).iter_messages(log_time_order=False)]


def test_a_declared_topic_is_written_as_an_undeclared_one_without_compiling_mid_run(tmp_path, monkeypatch):
    compiled: list[str] = []
    original = SignalLayout._compile_record

    def counting(self, *args, **kwargs):
        compiled.append(self.topic)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(SignalLayout, "_compile_record", counting)
    paths = []
    for declared in (False, True):
        rec = Recorder.create(tmp_path / str(declared), "declare", {"mission_name": "declare"}, unix_epoch_ns=10**18)
        if declared:
            rec.declare("/control/position", NAMES, _sample(0))
            rec.declare_pose()
            compiled.clear()
        for k in range(5):
            t = 0.3 * k  # crosses the once-a-second periodic writes
            rec.signals(t, ("/control/position", NAMES, _sample(k)))
            rec.pose(t, (0.0, 0.0, float(k)), (1.0, 0.0, 0.0, 0.0))
        rec.close()
        paths.append(rec.path)
        if declared:
            assert compiled == []  # every sample took the declared encoders
        else:
            assert compiled == ["/control/position", "/control/position"]  # compiled at the first sample
    plain, declared_log = (_messages(p) for p in paths)
    assert len(plain) > 10
    assert sorted(plain) == sorted(declared_log)


def test_a_declared_topic_that_is_never_written_reads_as_empty(tmp_path):
    rec = Recorder.create(tmp_path, "declare", {"mission_name": "declare"}, unix_epoch_ns=10**18)
    rec.declare("/tube", ("k_lo", "k_hi"), ([0.1] * 3, [0.1] * 3))
    rec.signal("/reference", 0.0, p_d=(0.0, 0.0, 1.0))
    rec.close()
    from spgc_drone.log.reader import open_log

    log = open_log(rec.path)
    assert not log.has("/tube") and log.has("/reference")
    assert len(log.series("/tube")["t"]) == 0


def test_no_encoder_is_compiled_once_the_vehicle_is_armed(tmp_path, monkeypatch):
    """A real (in-process, lockstep) flight: every signal encoder and channel exists before the ARMED event."""
    made: list[tuple[str, int]] = []  # (topic, the recorder's sequence number when it was made)

    class Watched(Recorder):
        def _new_channel(self, topic, *args, **kwargs):
            made.append((topic, self._seq))
            return super()._new_channel(topic, *args, **kwargs)

        def _register_values(self, topic, names):
            made.append((topic, self._seq))
            return super()._register_values(topic, names)

    monkeypatch.setattr(run, "Recorder", Watched)
    # Recorded in this process, where the test watches it (a writer process makes the same calls on a Recorder).
    out = run.fly_mission(run.FlyRequest(mission=str(HOVER_MISSION), log_dir=str(tmp_path), inprocess=True,
                                         quiet=True, log_writer="inline"))
    assert out.log_path is not None and out.exit_code == 0, out.error
    with open(out.log_path, "rb") as fh:
        armed = [m.sequence for _, ch, m in make_reader(fh).iter_messages(topics=["/events"])
                 if Log.FromString(m.data).message == ev.ARMED]
    assert len(armed) == 1
    topics = {topic for topic, _ in made}
    assert {"/reference", "/control/position", "/control/attitude", "/truth", "/vehicle/pose", "/tf"} <= topics
    late = [(topic, seq) for topic, seq in made if seq >= armed[0]]
    assert late == []
