"""The run's recorder in a writer process (RecorderProcess): the same file as a Recorder in the recording process,
a whole file when the recording process is killed, and clear errors when the writer process fails."""

from __future__ import annotations

import os
import pickle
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

from spgc_drone.log.reader import open_log
from spgc_drone.log.recorder import Recorder
from spgc_drone.log.recorder_process import CALLS, RecorderProcess, WriterProcessError, apply_units, serve
from spgc_drone.planning.world import Box, World

ROOT = Path(__file__).resolve().parents[1]
EPOCH = 1_766_000_000_000_000_000
META = {"seed": 3, "mission_text": "name: piped\n", "recorder": {"fixed": "for byte equality"}}


def _session(path: Path, recorder) -> None:
    """Every kind of write a flight makes: step batches, frames, poses, events, a scene, ground truth in batches as
    rows and as columns, and keyword signals."""
    world = World(np.zeros(3), np.array([10.0, 10.0, 5.0]), [Box(np.array([4.0, 4.0, 0.0]), np.array([5.0, 5.0, 3.0]))])
    with open(path, "xb") as stream:
        rec = recorder(path, stream, META, unix_epoch_ns=EPOCH, chunk_size=64 * 1024)
        rec.scene(0.0, world, np.array([[0.0, 0.0, -1.0], [9.0, 9.0, -1.0]]))
        rec.declare("/reference", ("p_d", "v_d"), ([0.0, 0.0, 0.0], (0.0, 0.0, 0.0)))
        rec.declare("/truth", ("p", "min_distance", "collision"), ([0.0, 0.0, 0.0], 0.0, False))
        rec.declare_pose()
        truth_t, truth_rows = [], []
        for k in range(3200):
            t = k * 1e-3
            rec.mavlink(t, "in", b"\xfd\x09" + k.to_bytes(4, "little") + bytes(20))
            rec.signals(t, ("/reference", ("p_d", "v_d"), ([t, 2.0 * t, -1.0], (0.0, 1.0, float(k)))),
                        ("/control/position", ("e1", "violation"), (np.array([t, -t, 0.5]), k % 97 == 0)))
            rec.write_frame(t, "out", b"\xfd\x01" + bytes(10))
            if k % 20 == 0:
                rec.pose(t, [t, 0.0, -1.0], [1.0, 0.0, 0.0, 0.0])
            if k % 50 == 0:
                rec.signal("/status", t, battery=1.0 - t / 10.0, armed=True)
            if k % 900 == 0:
                rec.event(t, "info", f"step {k}")
            truth_t.append(t)
            truth_rows.append(([t, 0.0, -1.0], float(k), False))
            if len(truth_t) == 200:  # a buffered batch of past samples, as the flight's ground truth
                if k // 200 % 2:
                    rec.signal_series("/truth", ("p", "min_distance", "collision"), truth_t, truth_rows)
                else:
                    rec.signal_columns("/truth", ("p", "min_distance", "collision"), np.array(truth_t),
                                       (np.array([r[0] for r in truth_rows]), np.array([r[1] for r in truth_rows]),
                                        np.zeros(len(truth_t), dtype=bool)))
                truth_t, truth_rows = [], []
        rec.close()


def test_a_recorder_process_writes_the_file_the_recording_process_would(tmp_path):
    _session(tmp_path / "inline.mcap", Recorder)
    _session(tmp_path / "piped.mcap", RecorderProcess)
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
    from spgc_drone.log.recorder_process import RecorderProcess
    rec = RecorderProcess.create(sys.argv[1], "killed", {"seed": 7})
    print(rec.path, rec.pid, flush=True)
    for k in range(2500):  # 2.5 s at 1 kHz: four batches of 512 calls go down the pipe
        rec.signal("/control/position", k / 1000.0, e1=[k, 2.0 * k, 3.0 * k], violation=False)
    rec.event(2.5, "info", "an event goes at once, with what came before it")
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
    assert len(times) == 2500  # the event sent everything before it
    assert times == sorted(times)
    assert [e.text for e in open_log(path_text).events][-1].startswith("an event goes at once")


INTERRUPTED = textwrap.dedent("""
    import os, signal, sys, time
    from spgc_drone.log.recorder_process import RecorderProcess
    rec = RecorderProcess.create(sys.argv[1], "interrupted", {"seed": 7})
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
        rec = RecorderProcess(path, stream, {"seed": 1})
    rec.signal("/s", 0.0, x=1.0)
    os.kill(rec.pid, signal.SIGKILL)
    assert _gone(rec.pid)
    for k in range(1, 5000):  # the batch fills and meets the broken pipe: the loop that records goes on
        rec.signal("/s", k / 1000.0, x=float(k))
    assert "killed by signal 9" in rec.failure
    assert capsys.readouterr().err.count("the log writer process ended (killed by signal 9)") == 1
    with pytest.raises(WriterProcessError, match="killed by signal 9"):
        rec.close()
    rec.close()  # idempotent
    with pytest.raises(RuntimeError, match="is closed"):
        rec.signal("/s", 9.0, x=0.0)


def test_a_call_the_recorder_refuses_ends_the_file_at_the_calls_before_it(tmp_path, capsys):
    path = tmp_path / "refused.mcap"
    with open(path, "xb") as stream:
        rec = RecorderProcess(path, stream, {"seed": 1})
    for k in range(100):
        rec.signal("/s", k / 1000.0, x=float(k))
    rec.event(-1.0, "info", "a negative time")  # sent at once: the writer process refuses it and ends the file
    assert _gone(rec.pid)
    for k in range(100, 5000):
        rec.signal("/s", k / 1000.0, x=float(k))
    assert "exit code 1" in rec.failure and "out of range" in rec.failure
    assert "the log ends here, the flight goes on" in capsys.readouterr().err
    with pytest.raises(WriterProcessError, match="sim time -1.0 s out of range"):
        rec.close()
    with open(path, "rb") as f:
        assert len([m for _, _, m in make_reader(f).iter_messages(topics=["/s"])]) == 100


def test_a_call_whose_arguments_cannot_be_sent_is_said_and_left_out(tmp_path, capsys):
    rec = RecorderProcess.create(tmp_path, "unpicklable", {"seed": 1})
    rec.signal("/s", 0.001, x=1.0)
    rec.event(0.002, "info", lambda: None)  # a lambda cannot cross to the writer process
    rec.signal("/s", 0.003, x=3.0)
    rec.close()
    err = capsys.readouterr().err
    assert "log: Recorder.event left out of the log: its arguments cannot be sent to the writer process" in err
    with open(rec.path, "rb") as f:
        assert [m.log_time for _, _, m in make_reader(f).iter_messages(topics=["/s"])] == [
            rec.unix_epoch_ns + 1_000_000, rec.unix_epoch_ns + 3_000_000]
    assert open_log(rec.path).events == []


def test_bad_options_are_refused_before_a_writer_process_starts(tmp_path):
    for options, error, said in (({"compression": "gzip"}, ValueError, "compression must be"),
                                 ({"container": None}, TypeError, "unknown options")):
        with open(tmp_path / "x.mcap", "wb") as stream, pytest.raises(error, match=said):
            RecorderProcess(tmp_path / "x.mcap", stream, {"seed": 1}, **options)


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs two CPUs and CPU affinity")
def test_the_writer_process_runs_on_the_cpus_it_is_given(tmp_path):
    cpu = max(os.sched_getaffinity(0))
    rec = RecorderProcess.create(tmp_path, "cpu", {"seed": 1}, cpus={cpu})
    assert os.sched_getaffinity(rec.pid) == {cpu}
    rec.close()
    assert rec.writer_cpu_s is not None and rec.writer_cpu_s > 0.0
    recorded = open_log(rec.path).metadata["recorder"]
    assert recorded["writer"] == "process" and recorded["writer_cpus"] == [cpu]


def _unit(*calls: tuple) -> bytes:
    content = pickle.dumps(list(calls))
    return struct.pack("<BQ", CALLS, len(content)) + content


def _open(path: Path) -> tuple:
    return ("open", (str(path), {"seed": 1}, {"unix_epoch_ns": 0}), None)


def _served(path: Path, data: bytes) -> None:
    read_fd, write_fd = os.pipe()
    os.write(write_fd, data)
    os.close(write_fd)
    try:
        serve(read_fd, open(path, "wb"))  # noqa: SIM115 - serve closes it
    finally:
        os.close(read_fd)


def test_a_pipe_closed_inside_a_batch_keeps_the_whole_ones(tmp_path, capsys):
    path = tmp_path / "cut.mcap"
    whole = _unit(_open(path), ("signal", ("/s", 0.001), {"x": 1.0})) + _unit(("signal", ("/s", 0.002), {"x": 2.0}))
    cut = _unit(("signal", ("/s", 0.003), {"x": 3.0}))
    holder: list = []
    with open(os.devnull, "wb") as sink:
        assert apply_units(whole + cut[:20], sink, holder) == len(whole)
        holder[0].close()
    _served(path, whole + cut[:20])
    assert "closed inside a batch (20 bytes dropped)" in capsys.readouterr().err
    with open(path, "rb") as f:
        assert [m.log_time for _, _, m in make_reader(f).iter_messages(topics=["/s"])] == [1_000_000, 2_000_000]


def test_a_bad_unit_ends_the_writer_with_the_file_finished(tmp_path):
    head = (("signal", ("/s", 0.007), {"x": 1.0}),)
    for k, (units, said) in enumerate((
            (struct.pack("<BQ", 0x05, 0), "unexpected unit"),
            (_unit(("close", (), None)), "unknown call 'close'"),
            (_unit(("signal", ("/s", -1.0), {"x": 0.0})), "out of range"))):
        path = tmp_path / f"bad{k}.mcap"
        with pytest.raises(ValueError, match=said):
            _served(path, _unit(_open(path), *head) + units)
        with open(path, "rb") as f:
            assert [m.log_time for _, _, m in make_reader(f).iter_messages(topics=["/s"])] == [7_000_000]
    path = tmp_path / "unopened.mcap"
    with pytest.raises(ValueError, match="the first call must open the recorder, got 'signal'"):
        _served(path, _unit(*head))
    assert path.read_bytes() == b""


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs two CPUs and CPU affinity")
def test_a_flight_records_its_log_in_a_process_of_its_own_where_it_has_a_cpu_to_spare(tmp_path):
    from spgc_drone.companion.cores import Placement
    from spgc_drone.companion.run import FlyRequest, _writer_cpus, fly_mission

    hover = ROOT / "missions" / "hover.yaml"
    assert _writer_cpus(FlyRequest(hover), Placement(True, 1, (0, 1, 2))) == {0, 2}  # off the lockstep pair's CPU
    assert _writer_cpus(FlyRequest(hover), Placement(True, 1, (1,))) is None
    assert _writer_cpus(FlyRequest(hover, log_writer="inline"), None) is None
    with pytest.raises(ValueError, match="log_writer must be"):
        _writer_cpus(FlyRequest(hover, log_writer="thread"), None)
    flights = {}
    allowed = os.sched_getaffinity(0)
    for label, cpus, writer in (("two", allowed, "process"), ("one", {min(allowed)}, "process"),
                                ("inline", allowed, "inline")):
        os.sched_setaffinity(0, cpus)
        try:
            out = fly_mission(FlyRequest(hover, inprocess=True, quiet=True, log_dir=str(tmp_path / label),
                                         log_writer=writer))
        finally:
            os.sched_setaffinity(0, allowed)
        assert out.exit_code == 0, out.error
        flights[label] = (open_log(out.log_path), out.report.text())
    (two, two_text), (one, one_text) = flights["two"], flights["one"]
    recorded = two.metadata["recorder"]
    assert recorded["writer"] == "process" and recorded["writer_cpus"] == sorted(allowed)
    assert f"log writer: a process of its own, on CPUs {', '.join(map(str, sorted(allowed)))}" in two_text
    recorded = one.metadata["recorder"]
    assert recorded["writer"] == "inline" and "writer_cpus" not in recorded and "log writer" not in one_text
    # The same flight's messages, recorded here and there: the same times and sequence numbers on every topic, and
    # the same payloads on the signal topics and /mavlink/out. The others carry the wall clock: Foxglove's
    # timestamps on each run's epoch, and the simulator's SYSTEM_TIME in /mavlink/in.
    inline, piped = _messages(flights["inline"][0]), _messages(two)
    assert inline.keys() == piped.keys() and len(inline["/truth"]) > 1000
    stamped = ("/mavlink/in", "/scene", "/events", "/vehicle/pose", "/tf")
    assert {"/reference", "/control/position", "/control/attitude", "/mavlink/out"} <= inline.keys()
    for topic in inline:
        if topic in stamped:
            assert [m[:2] for m in inline[topic]] == [m[:2] for m in piped[topic]], topic
        else:
            assert inline[topic] == piped[topic], topic


def _messages(run) -> dict[str, list[tuple[int, int, bytes]]]:
    """(log time from the epoch, sequence, payload) of each message, per topic."""
    out: dict[str, list[tuple[int, int, bytes]]] = {}
    with open(run.path, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append((m.log_time - run.unix_epoch_ns, m.sequence, m.data))
    return out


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
        rec = RecorderProcess.create(tmp_path, "rr", {"seed": 1})
        deadline = time.monotonic() + 30.0
        while os.sched_getscheduler(rec.pid) != os.SCHED_OTHER and time.monotonic() < deadline:
            time.sleep(0.02)  # until the writer process has started and left the inherited policy
        assert os.sched_getscheduler(rec.pid) == os.SCHED_OTHER
        rec.close()
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
