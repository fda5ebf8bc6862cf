"""A writer killed mid-run (SIGKILL: no cleanup at all) leaves a file that `recover` makes whole."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from spgc_drone.commands.log import cmd_recover
from spgc_drone.log.reader import open_log
from spgc_drone.log.recover import recover
from spgc_drone.log.report import safety_report

WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    from spgc_drone.log.recorder import Recorder
    rec = Recorder.create(sys.argv[1], "killed", {"seed": 7})
    print(rec.path, flush=True)
    for k in range(2500):  # 2.5 s of sim time at 1 kHz: chunks closed at 1 s and 2 s
        t = k / 1000.0
        rec.signal("/control/position", t, e1=np.array([k, 2.0 * k, 3.0 * k]), violation=False)
    print("written", flush=True)
    time.sleep(60)
""")


@pytest.fixture
def killed_log(tmp_path: Path) -> Path:
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        path = Path(proc.stdout.readline().strip())
        assert proc.stdout.readline().strip() == "written"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    return path


def test_killed_writer_file_is_unreadable_by_indexed_readers(killed_log):
    with open(killed_log, "rb") as f, pytest.raises(Exception):  # noqa: B017 - whatever mcap raises
        make_reader(f).get_summary()


def test_recover_rebuilds_a_complete_indexed_file(killed_log):
    res = recover(killed_log)
    assert not res.was_complete
    # everything up to the last per-second flush is saved (2000 messages), the open chunk is lost
    assert 2000 <= res.messages < 2500
    with open(res.output, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == res.messages
    run = open_log(res.output)
    assert run.complete and run.metadata["seed"] == 7
    pos = run.series("/control/position")
    assert 2000 <= pos["t"].size <= res.messages
    k = np.arange(pos["t"].size)
    np.testing.assert_array_equal(pos["t"], k / 1000.0)
    np.testing.assert_array_equal(pos["e1"], np.column_stack([k, 2.0 * k, 3.0 * k]))


def test_truncated_log_still_opens_and_the_report_says_so(killed_log):
    run = open_log(killed_log)
    assert not run.complete and run.series("/control/position")["t"].size >= 2000
    rep = safety_report(run)
    assert not rep.ok and any("truncated" in r for r in rep.reasons)


def test_recover_command_prints_the_count_and_never_overwrites(killed_log, capsys):
    class Args:
        log = str(killed_log)
        out = None

    assert cmd_recover(Args) == 0
    first = capsys.readouterr().out
    assert "recovered" in first and "messages" in first and "ChunkRef" not in first
    assert len(first.splitlines()) == 1
    assert cmd_recover(Args) == 0
    outputs = sorted(killed_log.parent.glob("*.recovered*.mcap"))
    assert len(outputs) == 2
