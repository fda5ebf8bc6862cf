"""Campaigns: deterministic rows whatever runs them, resumable after a kill, readable errors, a report."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from spgc_drone.evaluation.backends import LocalBackend, SerialBackend
from spgc_drone.evaluation.campaign import ROWS, read_rows, run_campaign
from spgc_drone.evaluation.spec import MissionError, load_campaign, scenarios

ROOT = Path(__file__).resolve().parents[1]

TINY = """\
version: 1
name: tiny
seed: 3
sampling: random
cases: {cases}
controllers: [spgc, px4]
duration: {duration}
world:
  bounds_lo: [0.0, -3.0, -4.0]
  bounds_hi: [6.0, 3.0, 0.0]
  n_cylinders: 2
  n_boxes: 1
  n_spheres: 0
  start: [1.0, 0.0, -2.0]
  goal: [5.0, 1.0, -2.0]
eps: 0.05
uncertainty:
  mass_scale: {{lo: 0.9, hi: 1.1}}
  wind_speed: {{lo: 0.0, hi: 2.0}}
  noise_scale: [0.0, 1.0]
  control_rate_hz: [500, 1000]
"""


def write(tmp_path, cases=4, duration=0.6, name="tiny.yaml"):
    p = tmp_path / name
    p.write_text(TINY.format(cases=cases, duration=duration))
    return p


def test_pool_and_serial_give_identical_rows(tmp_path):
    spec = load_campaign(write(tmp_path))
    serial = run_campaign(spec, tmp_path / "serial", SerialBackend(), progress=None)
    pooled = run_campaign(spec, tmp_path / "pool", LocalBackend(2), progress=None)
    assert len(serial) == 8 and [r.status for r in serial].count("flown") >= 2
    assert serial == pooled
    assert (tmp_path / "serial" / ROWS).read_bytes() == (tmp_path / "pool" / ROWS).read_bytes()


def test_scenarios_do_not_depend_on_how_many_are_drawn(tmp_path):
    a = scenarios(load_campaign(write(tmp_path, cases=3)))
    b = scenarios(load_campaign(write(tmp_path, cases=6, name="b.yaml")))
    assert a == b[:3]
    assert len({s.sensor_seed for s in b}) == 6


def test_finished_cases_are_never_rerun(tmp_path):
    spec = load_campaign(write(tmp_path, cases=2))
    out = tmp_path / "out"
    first = run_campaign(spec, out, progress=None)
    calls = []

    class Spy(SerialBackend):
        def map(self, fn, tasks):
            tasks = list(tasks)
            calls.extend(tasks)
            return super().map(fn, tasks)

    again = run_campaign(spec, out, Spy(), progress=None)
    assert calls == [] and again == first


def test_torn_last_line_is_dropped_and_that_case_rerun(tmp_path):
    spec = load_campaign(write(tmp_path, cases=2))
    out = tmp_path / "out"
    full = (run_campaign(spec, out, progress=None), (out / ROWS).read_bytes())
    lines = full[1].split(b"\n")
    (out / ROWS).write_bytes(b"\n".join(lines[:3]) + b"\n" + lines[3][:20])  # header, 2 rows, torn row
    assert len(read_rows(out / ROWS)) == 2
    assert run_campaign(spec, out, progress=None) == full[0]
    assert (out / ROWS).read_bytes() == full[1]


def test_killed_half_way_resumes_to_the_same_table(tmp_path):
    path = write(tmp_path, cases=10, duration=1.0)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "spgc_drone", "campaign", str(path), "--jobs", "1", "--quiet", "--batch", "2"]
    subprocess.run(cmd + ["--out", str(tmp_path / "whole")], check=True, env=env, capture_output=True)
    whole = (tmp_path / "whole" / ROWS).read_bytes()
    part = tmp_path / "part" / ROWS
    proc = subprocess.Popen(cmd + ["--out", str(tmp_path / "part")], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        while proc.poll() is None and not (part.exists() and part.read_bytes().count(b"\n") >= 3):
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    done = read_rows(part)
    assert 0 < len(done) < 20, "the campaign was not interrupted half-way"
    subprocess.run(cmd + ["--out", str(tmp_path / "part")], check=True, env=env, capture_output=True)
    assert part.read_bytes() == whole


def test_a_crashed_case_fails_the_run_and_is_flown_again_on_resume(tmp_path):
    """A file where the MCAP folder must go makes every case crash for real: the run exits 1 and says so, and
    the same command, once the file is gone, flies those cases (their rows replace the crashed ones)."""
    path = write(tmp_path, cases=1)
    out = tmp_path / "out"
    out.mkdir()
    (out / "mcap").write_text("in the way")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "spgc_drone", "campaign", str(path), "--jobs", "1", "--quiet", "--mcap",
           "--out", str(out)]
    crashed = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert crashed.returncode == 1, crashed.stderr
    assert "2 of 2 cases crashed in code" in crashed.stderr
    assert "0 certified worlds flown" in crashed.stdout and "FileExistsError" in crashed.stdout
    assert [r.status for r in read_rows(out / ROWS)] == ["error", "error"]
    (out / "mcap").unlink()
    again = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    rows = read_rows(out / ROWS)
    assert [r.case for r in rows] == [0, 1] and {r.status for r in rows} == {"flown"}
    assert len(list((out / "mcap").glob("*.mcap"))) == 2


def test_a_folder_of_another_campaign_is_refused(tmp_path):
    out = tmp_path / "out"
    run_campaign(load_campaign(write(tmp_path, cases=1)), out, progress=None)
    with pytest.raises(ValueError, match="another campaign"):
        run_campaign(load_campaign(write(tmp_path, cases=2, name="other.yaml")), out, progress=None)


def test_unknown_controller_error_names_file_line_and_choices(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: bad\ncontrollers: [spgc, lqr]\n")
    with pytest.raises(MissionError) as err:
        load_campaign(p)
    msg = str(err.value)
    assert f"{p}:2" in msg and "controllers[1]" in msg and "se3" in msg and "'lqr'" in msg


def test_control_rate_that_does_not_divide_physics_rate_is_refused(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: bad\nuncertainty:\n  control_rate_hz: [300]\n")
    with pytest.raises(MissionError, match="divide"):
        load_campaign(p)


def test_sweep_varies_one_factor_at_a_time(tmp_path):
    p = tmp_path / "sweep.yaml"
    p.write_text("name: s\nsampling: sweep\ncases: 2\nuncertainty:\n  gust_speed: [0, 2, 4]\n"
                 "  control_rate_hz: [1000, 250]\n")
    sc = scenarios(load_campaign(p))
    assert len(sc) == 2 * (1 + 2 + 1)  # nominal, two gusts, one rate
    assert sorted({(s.gust_speed, s.control_rate_hz) for s in sc}) == [(0, 250), (0, 1000), (2, 1000), (4, 1000)]
    assert {s.world_seed for s in sc} == {0, 1}


def test_cli_report_prints_table_and_writes_plots(tmp_path):
    out = tmp_path / "out"
    run_campaign(load_campaign(write(tmp_path, cases=2)), out, progress=None)
    from spgc_drone.cli import main

    assert main(["campaign", "report", str(out)]) == 0
    assert (out / "report" / "error_distribution.png").stat().st_size > 1000
    assert (out / "report" / "violation_rates.png").stat().st_size > 1000
    assert main(["campaign", "report", str(tmp_path)]) == 2


def test_ray_backend_gives_the_same_rows(tmp_path):
    pytest.importorskip("ray")
    from spgc_drone.evaluation.backends import RayBackend

    spec = load_campaign(write(tmp_path, cases=2))
    serial = run_campaign(spec, tmp_path / "serial", SerialBackend(), progress=None)
    assert run_campaign(spec, tmp_path / "ray", RayBackend(None, 2), progress=None) == serial


def rows_close(a, b):
    """Two rows equal to the batched runner's rounding (tests/test_batch_evaluation.py uses it too)."""
    import math
    from dataclasses import fields

    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, float) and not (math.isnan(x) and math.isnan(y)):
            assert x == pytest.approx(y, rel=1e-9, abs=1e-12), (a.case_id, f.name)
        elif not isinstance(x, float):
            assert x == y, (a.case_id, f.name)


def test_batched_campaign_gives_the_rows_of_the_case_by_case_one(tmp_path):
    from spgc_drone.evaluation.campaign import format_rows, make_tasks
    from spgc_drone.evaluation.report import controller_table

    p = tmp_path / "both.yaml"
    every = "[spgc, spgc-no-barrier, indi, px4, se3, indi-tuned, px4-tuned, se3-tuned]"
    p.write_text(TINY.format(cases=4, duration=0.6).replace("[spgc, px4]", every))
    spec = load_campaign(p)
    todo = [(sc, tuple(spec.controllers)) for sc in scenarios(spec)]
    assert [len(t.items) for t in make_tasks(spec, todo, 2)] == [2, 2]  # no worker left idle
    assert make_tasks(spec, [], 2) == [] and [len(t.items) for t in make_tasks(spec, todo, 2, batch=3)] == [3, 1]
    assert [len(t.items) for t in make_tasks(spec, todo * 50, 2)] == [64, 64, 64, 8]  # batches worth flying
    assert [len(t.items) for t in make_tasks(spec, todo * 1000, 2)] == [256] * 15 + [160]
    assert {len(t.items) for t in make_tasks(spec, todo * 1000, 2, batched=False)} == {1}
    batched = run_campaign(spec, tmp_path / "batched", SerialBackend(), progress=None)
    each = run_campaign(spec, tmp_path / "each", SerialBackend(), progress=None, batched=False)
    assert [r.case for r in batched] == [r.case for r in each] == list(range(32))
    assert {r.controller for r in batched if r.status == "flown"} == set(spec.controllers)
    for a, b in zip(batched, each, strict=True):
        rows_close(a, b)
    assert controller_table(batched) == controller_table(each)  # the violation rates, as the report prints them
    # A case's row does not depend on which cases share its batch (so any backend or resume gives the same file).
    from spgc_drone.evaluation.batch import scenario_rows

    one_by_one = [r for item in todo for r in scenario_rows(spec, [item])]
    assert format_rows(one_by_one) == format_rows(batched)
