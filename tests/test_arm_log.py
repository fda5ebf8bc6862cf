"""Arm runs log to MCAP like a flight: the flight's topics, per-link /tf frames, the report's verdict, figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spgc_drone.arm.case import load_arm_case
from spgc_drone.arm.figures import plot_arm
from spgc_drone.arm.log import joint_quaternion, plane_to_ned, write_run_log
from spgc_drone.arm.metrics import compute_metrics
from spgc_drone.arm.runner import run_case
from spgc_drone.cli import main
from spgc_drone.log.reader import open_log
from spgc_drone.log.report import safety_report

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def test_arm_run_writes_the_flight_topics_and_link_frames(tmp_path):
    mf = load_arm_case(MISSIONS / "arm_task4.yaml")
    run = run_case(mf.case, duration=0.5)
    path = write_run_log(run, mf, tmp_path, compute_metrics(run))
    log = open_log(path)
    pos = log.series("/control/position")
    assert len(pos["t"]) == len(run.t) == 501
    assert np.allclose(pos["e1"], run.e1) and np.allclose(pos["u"], run.u)
    truth, ref = log.series("/truth"), log.series("/reference")
    assert np.allclose(truth["p"] - ref["p_d"], run.e1)
    assert np.all(truth["min_distance"] > 0) and not truth["collision"].any()
    assert log.series("/arm/joints")["q"].shape == (501, 2)
    frames = {tf.child_frame_id for _, msg in log.messages("/tf") for tf in msg.transforms}
    assert {"arm_link1", "arm_link2", "arm_tool", "arm_tip"} <= frames
    assert log.metadata["kind"] == "arm" and "arm_task4" in log.metadata["mission_text"]
    assert safety_report(log).ok  # the log engineer's report reads an arm run like a flight
    assert main(["log", "plot", str(path), "-o", str(tmp_path / "plots")]) == 0
    assert len(list((tmp_path / "plots").glob("*.png"))) >= 2


def test_link_frames_compose_to_the_tool_tip():
    # world -> link1 -> link2 -> tool -> tip, composed by hand, lands on the simulated tip (vertical arm).
    mf = load_arm_case(MISSIONS / "arm_task2.yaml")
    run = run_case(mf.case, duration=0.3)
    k = len(run.t) - 1
    q, t = run.q[k], run.t[k]
    lengths, tool = (1.15, 1.15), mf.case.tool
    pos, ang = np.zeros(2), 0.0
    for offset, turn in ((0.0, q[0]), (lengths[0], q[1]), (lengths[1], tool.angle(t)), (tool.length(t), 0.0)):
        pos = pos + offset * np.array([np.cos(ang), np.sin(ang)])
        ang += turn
    assert np.allclose(pos, run.p[k], atol=1e-12)
    # the quaternion convention maps plane x (rotated by angle) onto plane_to_ned of the rotated vector
    w, x, y, z = joint_quaternion(0.7, vertical=True)
    R_x = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
    assert np.allclose(R_x, plane_to_ned(np.array([[np.cos(0.7), np.sin(0.7)]]), True)[0])


def test_cli_runs_a_mission_logs_and_plots(tmp_path, capsys):
    code = main(["arm", str(MISSIONS / "arm_weld_0g.yaml"), "--duration", "0.5", "--log-dir", str(tmp_path),
                 "--plot", str(tmp_path / "fig")])
    out = capsys.readouterr().out
    assert code == 0
    assert "certified" in out and "used rho" in out and "held" in out
    assert len(list(tmp_path.glob("*.mcap"))) == 1
    names = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert names == ["arm_weld_0g_error.png", "arm_weld_0g_path.png"]


def test_figures_from_arrays(tmp_path):
    t = np.linspace(0, 1, 50)
    p_d = np.column_stack([np.cos(t), np.sin(t)])
    files = plot_arm(tmp_path, "x", t, p_d + 0.01, p_d, np.full((50, 2), 0.01), (0.3, 0.3), (0.3, 0.3))
    assert all(f.stat().st_size > 1000 for f in files)
