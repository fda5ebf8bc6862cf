"""CSV and .tlog exports read back with the standard tools (csv/numpy, pymavlink's mavutil)."""

from __future__ import annotations

import csv

import numpy as np
from pymavlink import mavutil

from spgc_drone.log.export import export_csv, export_tlog
from spgc_drone.log.mavstream import iter_mavlink
from spgc_drone.log.reader import open_log
from spgc_drone.log.synthetic import write_synthetic_run


def test_csv_round_trips_exactly(tmp_path):
    src = write_synthetic_run(tmp_path, 0.5, mavlink=False)
    files = {p.name: p for p in export_csv(open_log(src.path), tmp_path / "csv")}
    assert {"control_position.csv", "reference.csv", "truth.csv", "events.csv"} <= set(files)
    with open(files["reference.csv"]) as f:
        header = next(csv.reader(f))
    assert header[:4] == ["t", "p_d[0]", "p_d[1]", "p_d[2]"]
    data = np.loadtxt(files["reference.csv"], delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, 0], src.t)
    np.testing.assert_array_equal(data[:, 1:4], src.p_d)
    truth = np.loadtxt(files["truth.csv"], delimiter=",", skiprows=1)
    with open(files["truth.csv"]) as f:
        names = next(csv.reader(f))
    np.testing.assert_array_equal(truth[:, names.index("p[1]")], src.p[:, 1])
    assert set(truth[:, names.index("collision")]) == {0.0}
    with open(files["events.csv"]) as f:
        rows = list(csv.DictReader(f))
    assert rows[0]["text"] == "armed" and rows[0]["level"] == "INFO"


def test_tlog_reads_back_with_mavutil(tmp_path):
    src = write_synthetic_run(tmp_path, 0.2)
    run = open_log(src.path)
    out = tmp_path / "run.tlog"
    n = export_tlog(run, out, time_base="sim")
    assert n == len(src.mavlink_in) + len(src.mavlink_out)
    conn = mavutil.mavlink_connection(str(out), dialect="common")
    msgs = []
    while (m := conn.recv_match()) is not None:
        msgs.append(m)
    assert len(msgs) == n
    assert [m.get_type() for m in msgs[:4]] == ["HIGHRES_IMU", "SET_ACTUATOR_CONTROL_TARGET"] * 2
    assert [bytes(m.get_msgbuf()) for m in msgs[::2]] == [f for _, f in src.mavlink_in]
    np.testing.assert_allclose([m._timestamp for m in msgs[::2]], src.t, atol=1e-6)


def test_replay_hook_yields_decoded_frames_in_recorded_order(tmp_path):
    src = write_synthetic_run(tmp_path, 0.05)
    recs = list(iter_mavlink(open_log(src.path)))
    assert len(recs) == 2 * len(src.t)
    assert all(r.msg is not None for r in recs)
    assert [r.direction for r in recs[:4]] == ["in", "out", "in", "out"]
    assert recs[1].msg.get_srcComponent() == 191 and recs[0].msg.time_usec == 0
    only = list(iter_mavlink(open_log(src.path), directions=("out",), types={"SET_ACTUATOR_CONTROL_TARGET"}))
    assert len(only) == len(src.t)
