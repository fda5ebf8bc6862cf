"""The whole flight is judged: one row per phase, PASS only on a complete flight, INCOMPLETE says what is missing.

Every log here is a real MCAP file written by the Recorder with the companion's event texts: a take-off from
the floor, capture, track and hold against a reference, and a landing. Faults are injected one at a time.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from spgc_drone.cli import main
from spgc_drone.log import events as ev
from spgc_drone.log.reader import open_log
from spgc_drone.log.recorder import Recorder
from spgc_drone.log.recover import recover
from spgc_drone.log.report import compare_runs, safety_report

WORLD = {"bounds_lo": [-5.0, -5.0, -4.0], "bounds_hi": [5.0, 5.0, 0.0],
         "obstacles": [{"type": "sphere", "center": [3.0, 0.0, -1.5], "radius": 0.5}]}
PHASES = [  # name, start (s); the vehicle: on the floor to 1 s, climbs to 1.5 m by 3 s, hovers, lands 7-9 s
    ("connect", 0.0), ("preflight", 0.1), ("arming", 0.5), ("takeoff", 1.0), ("offboard switch", 3.0),
    ("capture", 3.5), ("track", 4.5), ("hold", 6.0), ("land", 7.0), ("done", 9.5)]
EPS = 0.05
RATE = 200.0


def _altitude(t: np.ndarray, land_speed: float) -> np.ndarray:
    """Height above the floor (m): climb 1-3 s, hover, descend at land_speed from 7 s."""
    h = np.clip((t - 1.0) * 0.75, 0.0, 1.5)
    return np.where(t >= 7.0, np.clip(1.5 - (t - 7.0) * land_speed, 0.0, 1.5), h)


def write_flight(tmp_path: Path, name: str = "flight", *, flight_end: str | None = "complete: mission complete",
                 disarm: bool = True, shove_in_hold: float = 0.0, dip_to: float | None = None,
                 land_speed: float = 0.75, duplicates: int = 0, truth_gap: tuple[float, float] | None = None,
                 failsafe_at: float | None = None, until: float = 10.0) -> Path:
    meta = {"name": name, "kind": "quadrotor", "seed": 3, "eps_lo": [EPS] * 3, "eps_hi": [EPS] * 3,
            "d_q": 0.27, "world": WORLD, "code_revision": "test"}
    t = np.arange(int(until * RATE)) / RATE
    h = _altitude(t, land_speed)
    if dip_to is not None:  # sink towards the floor during the track, reference and vehicle together
        h = np.where((t >= 5.0) & (t < 5.5), dip_to, h)
    p = np.column_stack([np.zeros_like(t), np.zeros_like(t), -h])
    v = np.diff(p, axis=0, prepend=p[:1]) * RATE  # backward: the velocity reached at each sample
    p_d = p.copy()
    e = 0.2 * EPS * np.sin(np.column_stack([t, 1.3 * t, 0.7 * t]))
    e[(t < 3.5) | (t >= 7.0)] = 0.0  # a tracking error only while the controller is in command
    e[(t >= 6.2) & (t < 6.6), 0] = shove_in_hold
    flown = p_d + e
    events = [(t0, f"{ev.PHASE}: {PHASES[k - 1][0]} -> {n}") for k, (n, t0) in enumerate(PHASES) if k]
    events += [(0.55, ev.ARMED), (3.0, ev.TOOK_OFF), (3.5, ev.OFFBOARD), (4.5, ev.TRACKING_START),
               (6.0, ev.TRACKING_END), (9.4, ev.LANDED)]
    if disarm:
        events.append((9.4, ev.DISARMED))
    if flight_end is not None:
        events.append((9.6, f"{ev.FLIGHT_END}: {flight_end}"))
    if failsafe_at is not None:
        events.append((failsafe_at, f"{ev.FAILSAFE}: telemetry lost"))
    events = [x for x in events if x[0] < until]
    with Recorder.create(tmp_path, name, meta) as rec:
        pending = sorted(events)
        for k, tk in enumerate(t.tolist()):
            while pending and pending[0][0] <= tk:
                rec.event(pending[0][0], "info", pending.pop(0)[1])
            if 3.5 <= tk < 7.0:
                rec.signal("/reference", tk, p_d=p_d[k], v_d=np.zeros(3), a_d=np.zeros(3), j_d=np.zeros(3))
                rec.signal("/control/position", tk, e1=e[k], eps_lo=np.full(3, EPS), eps_hi=np.full(3, EPS),
                           violation=bool(np.any(np.abs(e[k]) >= EPS)))
            if truth_gap is not None and truth_gap[0] <= tk < truth_gap[1]:
                continue
            for _ in range(1 + (duplicates if k % 50 == 0 else 0)):
                rec.signal("/truth", tk, p=flown[k], v=v[k], q=np.array([1.0, 0, 0, 0]), w=np.zeros(3),
                           min_distance=float(np.linalg.norm(flown[k] - [3.0, 0, -1.5]) - 0.5 - 0.27),
                           collision=False)
        for tk, text in pending:
            rec.event(tk, "info", text)
    return rec.path


def report(path):
    return safety_report(open_log(path))


def test_a_complete_flight_passes_with_one_row_per_phase(tmp_path):
    rep = report(write_flight(tmp_path))
    assert rep.verdict == "PASS" and rep.ok, rep.reasons
    assert [p.name for p in rep.phases] == [n for n, _ in PHASES]
    judged = {p.name for p in rep.phases if p.judged}
    assert judged == {"capture", "track", "hold"}  # the phases with a reference, not only the tracking window
    assert rep.window == pytest.approx((3.5, 7.0 - 1 / RATE))
    assert not rep.segment and "landed and disarmed" in rep.flight_end
    text = rep.text()
    assert "VERDICT: PASS - a complete flight" in text and "hold" in text
    assert main(["log", "report", str(rep.path)]) == 0


def test_a_shove_during_the_hold_fails_the_flight(tmp_path):
    rep = report(write_flight(tmp_path, shove_in_hold=1.43))
    assert rep.verdict == "FAIL" and not rep.ok
    hold = next(p for p in rep.phases if p.name == "hold")
    assert hold.max_abs_e == pytest.approx(1.43) and "left the bound" in hold.problems
    assert all("left the bound" not in p.problems for p in rep.phases if p.name != "hold")
    assert rep.t_min_margin == pytest.approx(6.2, abs=1 / RATE)
    assert main(["log", "report", str(rep.path)]) == 1


@pytest.mark.parametrize(("kwargs", "missing"), [
    ({"flight_end": None}, "no flight-end event"),
    ({"flight_end": "interrupted: stopped by the user"}, "ended interrupted: stopped by the user"),
    ({"flight_end": "time cap: mission exceeded 300 s"}, "ended time cap"),
    ({"flight_end": "aborted: telemetry lost"}, "ended aborted"),
    ({"disarm": False}, "not disarmed after the last arming"),
    ({"truth_gap": (4.5, 6.0)}, "phase track (4.50-6.00 s) has no ground-truth samples"),
])
def test_incomplete_flights_are_never_pass_and_say_what_is_missing(tmp_path, kwargs, missing):
    rep = report(write_flight(tmp_path, **kwargs))
    assert rep.verdict == "INCOMPLETE" and not rep.ok
    assert any(missing in r for r in rep.missing), rep.missing
    assert "VERDICT: INCOMPLETE" in rep.text() and missing in rep.text()
    assert main(["log", "report", str(rep.path)]) == 5


def test_a_log_cut_short_by_a_kill_is_incomplete_even_when_recovered(tmp_path):
    """The writer is SIGKILLed after the flight-end event: the recovered file is whole but marked."""
    writer = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_log_verdict import write_flight
        from spgc_drone.log import recorder
        close = recorder.Recorder.close
        recorder.Recorder.close = lambda self: (print("written", flush=True), time.sleep(60))
        write_flight(__import__("pathlib").Path(sys.argv[1]), "killed", until=11.5)
    """)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.Popen([sys.executable, "-c", writer, str(tmp_path)], stdout=subprocess.PIPE, text=True,
                            env=env)
    try:
        assert proc.stdout.readline().strip() == "written"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    (killed,) = tmp_path.glob("*_killed.mcap")
    truncated = report(killed)
    assert truncated.verdict == "INCOMPLETE" and any("truncated" in r for r in truncated.missing)
    res = recover(killed)
    rep = report(res.output)
    assert rep.complete and rep.recovered and rep.verdict == "INCOMPLETE"
    assert any("spgc log recover" in r for r in rep.missing)
    assert any(p.name == "done" for p in rep.phases)  # the flight-end event survived: still not a PASS
    again = report(recover(res.output).output)  # recovering the recovered file keeps the mark
    assert again.recovered and again.verdict == "INCOMPLETE"
    whole = write_flight(tmp_path, "whole")
    copy = report(recover(whole).output)  # a copy of a whole log is not a crash
    assert not copy.recovered and copy.verdict == "PASS", copy.reasons


def test_the_floor_counts_while_airborne_and_touchdown_is_judged_by_speed(tmp_path):
    clean = report(write_flight(tmp_path, "clean"))
    assert clean.touchdown_speed == pytest.approx(0.75, abs=0.01) and not clean.failures
    takeoff = next(p for p in clean.phases if p.name == "takeoff")
    assert not takeoff.floor and takeoff.min_clearance > 0  # leaving the floor is no collision
    assert all(p.floor for p in clean.phases if p.name in ("capture", "track", "hold"))
    dip = report(write_flight(tmp_path, "dip", dip_to=0.2))
    assert dip.verdict == "FAIL" and dip.min_distance_to == "the floor"
    t_dip = np.arange(5.0, 5.5, 1 / RATE)
    assert dip.min_distance == pytest.approx(np.min(0.2 - 0.27 - 0.2 * EPS * np.sin(0.7 * t_dip)), abs=1e-9)
    assert 5.0 <= dip.t_min_distance < 5.5
    track = next(p for p in dip.phases if p.name == "track")
    assert "body within d_q of the floor" in track.problems
    hard = report(write_flight(tmp_path, "hard", land_speed=3.0))
    assert hard.verdict == "FAIL" and any("hard touchdown" in f for f in hard.failures)


def test_duplicate_truth_samples_count_once(tmp_path):
    base = report(write_flight(tmp_path, "single"))
    dup = report(write_flight(tmp_path, "dup", duplicates=2))
    raw = open_log(dup.path).series("/truth")["t"]
    assert len(raw) > len(np.unique(raw))
    assert dup.samples == base.samples == int(3.5 * RATE)
    assert [p.samples for p in dup.phases] == [p.samples for p in base.phases]


def test_compare_shows_each_verdict_and_exits_on_the_worst(tmp_path):
    good, cut = write_flight(tmp_path, "good"), write_flight(tmp_path, "cut", flight_end=None)
    cmp = compare_runs([open_log(good), open_log(cut)], ["good", "cut"])
    assert "PASS" in cmp.text() and "INCOMPLETE" in cmp.text()
    assert main(["log", "compare", str(good), str(cut)]) == 5
    assert main(["log", "compare", str(good), str(write_flight(tmp_path, "bad", shove_in_hold=0.2))]) == 1


def test_a_failsafe_in_flight_fails_and_one_before_arming_leaves_the_flight_unbegun(tmp_path):
    flying = report(write_flight(tmp_path, "flying", failsafe_at=5.0))
    assert flying.verdict == "FAIL" and any("failsafe" in f for f in flying.failures)
    track = next(p for p in flying.phases if p.name == "track")
    assert "1 failsafe(s)" in track.problems
    early = report(write_flight(tmp_path, "early", failsafe_at=0.2))
    assert early.verdict == "INCOMPLETE" and not early.failures
    assert any("the flight never began" in r for r in early.missing)


def test_resting_on_the_floor_in_a_phase_with_an_airborne_name_is_no_contact(tmp_path):
    """A companion may switch to offboard on the ground and climb under its own reference afterwards."""
    global PHASES
    saved = PHASES
    PHASES = [("connect", 0.0), ("arming", 0.5), ("offboard switch", 0.8), ("takeoff", 1.0), ("capture", 3.5),
              ("track", 4.5), ("hold", 6.0), ("land", 7.0), ("done", 9.5)]
    try:
        rep = report(write_flight(tmp_path, "ground_offboard"))
    finally:
        PHASES = saved
    switch = next(p for p in rep.phases if p.name == "offboard switch")
    assert switch.airborne and switch.min_clearance > 0 and not switch.problems
    assert rep.verdict == "PASS", rep.reasons
