"""The simulator's log list (LOG_ENTRY ids, PX4's MavlinkLogHandler order): oldest first, also for runs that
started in the same second, whose files LogRecorder tells apart by a -N suffix. Real files in a real folder."""

from __future__ import annotations

import time

from sim.autopilot.logs import LogRecorder, LogServer


def test_runs_started_in_the_same_second_are_listed_in_the_order_they_started(tmp_path):
    epoch_us = int(time.time()) * 1_000_000
    runs = [LogRecorder(tmp_path, 1, epoch_us + k) for k in range(3)]  # the same second: -1 and -2 follow
    earlier = LogRecorder(tmp_path, 1, epoch_us - 5_000_000)
    for rec in (*runs, earlier):
        rec.record(0.0, b"\xfd")
        rec.close()
    names = [p.name for p in LogServer(tmp_path, None).logs()]
    assert names == [earlier.path.name, *(r.path.name for r in runs)]
    assert runs[1].path.name.endswith("-sys1-1.tlog") and runs[2].path.name.endswith("-sys1-2.tlog")
