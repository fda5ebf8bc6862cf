"""The log written by a writer process (PipedWriter): the same file as in the recording process, a whole file
when the recording process is killed, and clear errors when the writer process fails."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from spgc_drone.log.container import FastMcapWriter, message_record
from spgc_drone.log.pipewriter import CALL, PipedWriter, WriterProcessError, apply_units, serve
from spgc_drone.log.recorder import Recorder
from spgc_drone.planning.world import Box, World

ROOT = Path(__file__).resolve().parents[1]
EPOCH = 1_766_000_000_000_000_000
META = {"seed": 3, "mission_text": "name: piped\n", "recorder": {"fixed": "for byte equality"}}


def _session(path: Path, container) -> None:
    """Every kind of write a flight makes: step batches, frames, poses, events, a scene, a late truth series."""
    world = World(np.zeros(3), np.array([10.0, 10.0, 5.0]), [Box(np.array([4.0, 4.0, 0.0]), np.array([5.0, 5.0, 3.0]))])
    with open(path, "xb") as stream:
        rec = Recorder(path, stream, META, container=container, unix_epoch_ns=EPOCH, chunk_size=64 * 1024)
        rec.scene(0.0, world, np.array([[0.0, 0.0, -1.0], [9.0, 9.0, -1.0]]))
        rec.declare("/reference", ("p_d", "v_d"), ([0.0, 0.0, 0.0], (0.0, 0.0, 0.0)))
        truth_t, truth_rows = [], []
        for k in range(3200):
            t = k * 1e-3
            rec.mavlink(t, "in", b"\xfd\x09" + k.to_bytes(4, "little") + bytes(20))
            rec.signals(t, ("/reference", ("p_d", "v_d"), ([t, 2.0 * t, -1.0], (0.0, 1.0, float(k)))),
                        ("/control/position", ("e1", "violation"), (np.array([t, -t, 0.5]), k % 97 == 0)))
            rec.write_frame(t, "out", b"\xfd\x01" + bytes(10))
            if k % 20 == 0:
                rec.pose(t, [t, 0.0, -1.0], [1.0, 0.0, 0.0, 0.0])
            if k % 900 == 0:
                rec.event(t, "info", f"step {k}")
            truth_t.append(t)
            truth_rows.append(([t, 0.0, -1.0], float(k)))
            if len(truth_t) == 200:  # a buffered batch of past samples, as the flight's ground truth
                rec.signal_series("/truth", ("p", "min_distance"), truth_t, truth_rows)
                truth_t, truth_rows = [], []
        rec.close()


def test_a_writer_process_writes_the_file_the_recording_process_would(tmp_path):
    _session(tmp_path / "inline.mcap", FastMcapWriter)
    _session(tmp_path / "piped.mcap", PipedWriter)
    inline, piped = (tmp_path / "inline.mcap").read_bytes(), (tmp_path / "piped.mcap").read_bytes()
    assert len(inline) > 100_000  # several chunks: the comparison covers the chunking and the reorder window
    assert piped == inline
    with open(tmp_path / "piped.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 3200 * 4


def _gone(pid: int, timeout: float = 30.0) -> bool:
    """The process ended (gone, or a zombie nobody has reaped yet) within ``timeout``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (FileNotFoundError, ProcessLookupError, IndexError):
            return True
        if state in ("Z", "X"):
            return True
        time.sleep(0.05)
    return False


KILLED = textwrap.dedent("""
    import sys, time
    from spgc_drone.log.pipewriter import PipedWriter
    from spgc_drone.log.recorder import Recorder
    rec = Recorder.create(sys.argv[1], "killed", {"seed": 7}, container=PipedWriter)
    print(rec.path, rec._writer.pid, flush=True)
    for k in range(2500):  # 2.5 s at 1 kHz: the once-a-second flushes send all up to 2 s down the pipe
        rec.signal("/control/position", k / 1000.0, e1=[k, 2.0 * k, 3.0 * k], violation=False)
    print("written", flush=True)
    time.sleep(60)
""")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process states from /proc")
def test_a_killed_recording_process_leaves_a_whole_indexed_file(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", KILLED, str(tmp_path)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        path_text, pid_text = proc.stdout.readline().split()
        assert proc.stdout.readline().strip() == "written"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        proc.stdout.close()
    assert _gone(int(pid_text)), "the writer process outlived the recording process"
    with open(path_text, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()  # the footer and the summary: no `spgc log recover` needed
        times = [m.log_time for _, _, m in reader.iter_messages(topics=["/control/position"])]
    assert summary is not None
    assert 2000 <= len(times) <= 2500  # all that was flushed; at most the last batch in the process lost
    assert times == sorted(times)


INTERRUPTED = textwrap.dedent("""
    import os, signal, sys, time
    from spgc_drone.log.pipewriter import PipedWriter
    from spgc_drone.log.recorder import Recorder
    rec = Recorder.create(sys.argv[1], "interrupted", {"seed": 7}, container=PipedWriter)
    for k in range(1000):
        rec.signal("/s", k / 1000.0, x=float(k))
    try:  # Ctrl-C at the terminal: SIGINT to the whole process group
        os.killpg(os.getpgrp(), signal.SIGINT)
        time.sleep(5)
    except KeyboardInterrupt:
        pass
    time.sleep(0.3)
    for k in range(1000, 2000):  # what a flight does on Ctrl-C: it lands, and logs the landing
        rec.signal("/s", k / 1000.0, x=float(k))
    rec.close()
    print(rec.path, flush=True)
""")


def test_ctrl_c_at_the_terminal_leaves_the_writer_process_writing(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", INTERRUPTED, str(tmp_path)], capture_output=True, text=True, env=env,
                         timeout=120, start_new_session=True)
    assert out.returncode == 0, out.stderr
    with open(out.stdout.strip(), "rb") as f:
        xs = [m.log_time for _, _, m in make_reader(f).iter_messages(topics=["/s"])]
    assert len(xs) == 2000


def test_a_dead_writer_process_is_said_at_once_and_raised_at_the_close(tmp_path, capsys):
    path = tmp_path / "dead.mcap"
    with open(path, "xb") as stream:
        rec = Recorder(path, stream, {"seed": 1}, container=PipedWriter)
        rec.signal("/s", 0.0, x=1.0)
        os.kill(rec._writer.pid, signal.SIGKILL)
        assert _gone(rec._writer.pid)
        for k in range(1, 5000):  # the batch fills and meets the broken pipe: the loop that records goes on
            rec.signal("/s", k / 1000.0, x=float(k))
        assert "killed by signal 9" in rec._writer.failure
        assert capsys.readouterr().err.count("the log writer process ended (killed by signal 9)") == 1
        with pytest.raises(WriterProcessError, match="killed by signal 9"):
            rec.close()
    assert rec._closed


def test_the_callers_mistakes_are_raised_at_the_call(tmp_path):
    with open(tmp_path / "bad.mcap", "xb") as stream:
        w = PipedWriter(stream, compression="")
        w.start()
        with pytest.raises(ValueError, match="unregistered channel 1"):
            w.add_record(1, 0, message_record(1, 0, b"x", 0, 1))
        with pytest.raises(TypeError, match="must map str to str"):
            w.add_metadata("m", {"k": 1})
        schema = w.register_schema("s", "protobuf", b"")
        assert (schema, w.register_schema("s", "protobuf", b"")) == (1, 1)
        channel = w.register_channel("/t", "protobuf", schema)
        with pytest.raises(ValueError, match="out of range"):
            w.add_message(channel, -1, b"x", 0, 1)
        w.add_message(channel, 5, b"x", 5, 1)
        w.finish()
        w.finish()  # idempotent
    with open(tmp_path / "bad.mcap", "rb") as f:
        assert [m.log_time for _, _, m in make_reader(f).iter_messages()] == [5]
    with open(tmp_path / "x.mcap", "xb") as stream, pytest.raises(ValueError, match="compression must be"):
        PipedWriter(stream, compression="gzip")


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs two CPUs and CPU affinity")
def test_the_writer_process_runs_on_the_cpus_it_is_given(tmp_path):
    cpu = max(os.sched_getaffinity(0))
    with open(tmp_path / "cpu.mcap", "xb") as stream:
        rec = Recorder(tmp_path / "cpu.mcap", stream, {"seed": 1},
                       container=lambda s, **kw: PipedWriter(s, cpus={cpu}, **kw))
        assert os.sched_getaffinity(rec._writer.pid) == {cpu}
        rec.close()
    from spgc_drone.log.reader import open_log

    assert open_log(tmp_path / "cpu.mcap").metadata["recorder"]["writer_cpus"] == [cpu]


def _units(*records: bytes) -> bytes:
    return b"".join(records)


def _call(name: str, *args) -> bytes:
    import pickle

    content = pickle.dumps((name, args))
    return struct.pack("<BQ", CALL, len(content)) + content


def test_a_pipe_closed_inside_a_record_keeps_the_whole_ones(tmp_path, capsys):
    head = _units(_call("start", "", "t"), _call("register_schema", "s", "protobuf", b"", 1),
                  _call("register_channel", "/t", "protobuf", 1, {}, 1))
    records = [message_record(1, k, b"payload", k, k) for k in range(1, 4)]
    data = head + b"".join(records) + records[0][:20]
    with open(os.devnull, "wb") as sink:
        assert apply_units(data, FastMcapWriter(sink)) == len(data) - 20
    read_fd, write_fd = os.pipe()
    os.write(write_fd, data)
    os.close(write_fd)
    with open(tmp_path / "cut.mcap", "wb") as stream:
        serve(read_fd, FastMcapWriter(stream))
    os.close(read_fd)
    assert "closed inside a record (20 bytes dropped)" in capsys.readouterr().err
    with open(tmp_path / "cut.mcap", "rb") as f:
        assert [m.log_time for _, _, m in make_reader(f).iter_messages()] == [1, 2, 3]


def test_a_bad_unit_ends_the_writer_with_the_file_finished(tmp_path):
    head = _units(_call("start", "", "t"), _call("register_schema", "s", "protobuf", b"", 1),
                  _call("register_channel", "/t", "protobuf", 1, {}, 1), message_record(1, 7, b"p", 7, 1))
    for bad, said in ((struct.pack("<BQ", 0x07, 0), "unexpected record"), (_call("close"), "unknown call"),
                      (_call("register_channel", "/u", "protobuf", 1, {}, 5), "gave id 2, the recorder counted 5")):
        read_fd, write_fd = os.pipe()
        os.write(write_fd, head + bad)
        os.close(write_fd)
        path = tmp_path / f"bad{bad[0]}{len(bad)}.mcap"
        with open(path, "wb") as stream, pytest.raises(ValueError, match=said):
            serve(read_fd, FastMcapWriter(stream))
        os.close(read_fd)
        with open(path, "rb") as f:
            assert [m.log_time for _, _, m in make_reader(f).iter_messages()] == [7]


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs two CPUs and CPU affinity")
def test_a_flight_writes_its_log_in_a_process_of_its_own_where_it_has_a_cpu_to_spare(tmp_path):
    from spgc_drone.companion.cores import Placement
    from spgc_drone.companion.run import FlyRequest, _log_container, fly_mission
    from spgc_drone.log.reader import open_log

    hover = ROOT / "missions" / "hover.yaml"
    shared = _log_container(FlyRequest(hover), Placement(True, 1, (0, 1, 2)))
    assert shared.func is PipedWriter and shared.keywords == {"cpus": {0, 2}}  # off the lockstep pair's CPU
    assert _log_container(FlyRequest(hover, log_writer="inline"), None) is FastMcapWriter
    with pytest.raises(ValueError, match="log_writer must be"):
        _log_container(FlyRequest(hover, log_writer="thread"), None)
    writers = {}
    allowed = os.sched_getaffinity(0)
    for label, cpus in (("two", allowed), ("one", {min(allowed)})):
        os.sched_setaffinity(0, cpus)
        try:
            out = fly_mission(FlyRequest(hover, inprocess=True, quiet=True, log_dir=str(tmp_path / label)))
        finally:
            os.sched_setaffinity(0, allowed)
        assert out.exit_code == 0, out.error
        writers[label] = (open_log(out.log_path).metadata["recorder"], out.report.text())
    (two, two_text), (one, one_text) = writers["two"], writers["one"]
    assert two["writer"] == "process" and two["writer_cpus"] == sorted(allowed)
    assert f"log writer: a process of its own, on CPUs {', '.join(map(str, sorted(allowed)))}" in two_text
    assert one["writer"] == "inline" and "writer_cpus" not in one and "log writer" not in one_text


def _may_run_real_time() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(1))
    except (AttributeError, OSError):
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


@pytest.mark.skipif(not hasattr(os, "sched_setscheduler") or not _may_run_real_time(),
                    reason="SCHED_RR is not permitted here")
def test_a_real_time_flights_writer_process_runs_under_the_normal_policy(tmp_path):
    os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(1))
    try:
        with open(tmp_path / "rr.mcap", "xb") as stream:
            w = PipedWriter(stream)
            w.start()
            w.flush()
            deadline = time.monotonic() + 30.0
            while os.sched_getscheduler(w.pid) != os.SCHED_OTHER and time.monotonic() < deadline:
                time.sleep(0.02)  # until the writer process has started and left the inherited policy
            assert os.sched_getscheduler(w.pid) == os.SCHED_OTHER
            w.finish()
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
