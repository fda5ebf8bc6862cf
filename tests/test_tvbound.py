"""The corridor bound eps(t) (planning/tvbound.py): under k(t), smooth, certified; the mission key; a flight."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from spgc_drone.companion.run import EXIT_OK, FlyRequest, fly_mission
from spgc_drone.log.reader import open_log
from spgc_drone.mission import MissionError, load_mission
from spgc_drone.mission.loader import mission_from_text
from spgc_drone.planning import plan_mission_flight
from spgc_drone.planning.tvbound import CorridorBound, corridor_bound, lipschitz_envelope, prove, smooth_under

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


@pytest.fixture(scope="module")
def narrow():
    mission = load_mission(MISSIONS / "narrow_gap_corridor.yaml")
    fp = plan_mission_flight(mission)
    return mission, fp, corridor_bound(fp, mission.bound, mission.sim.rate_hz)


def test_the_corridor_bound_stays_under_k_above_eps_and_within_its_rates(narrow):
    mission, fp, b = narrow
    spec = mission.bound
    t = b.t
    on = (t >= fp.tracking_start) & (t <= fp.tracking_end)
    k_lo, k_hi = fp.track.tube(t[on] - fp.tracking_start)
    assert np.all(b.lo[on] <= k_lo) and np.all(b.hi[on] <= k_hi)  # never more than the corridor allows
    assert np.all(b.lo >= mission.eps_lo) and np.all(b.hi >= mission.eps_hi)  # never under the floor
    assert np.all(b.lo[~on] == mission.eps_lo) and np.all(b.hi[~on] == mission.eps_hi)  # climb, hold, descent
    assert max(b.lo.max(), b.hi.max()) > 0.5  # the wide parts are wide
    assert min(b.lo[on].min(), b.hi[on].min()) < 0.1  # the gap is narrow
    assert np.abs(np.concatenate([b.lo_dot, b.hi_dot])).max() <= spec.rate * (1 + 1e-6)
    assert np.abs(np.concatenate([b.lo_ddot, b.hi_ddot])).max() <= 2 * spec.rate / spec.window * 1.05
    # eps_dot is the derivative of eps on the grid (what the barrier cancels)
    dt = 1.0 / b.rate_hz
    np.testing.assert_allclose(np.diff(b.lo, axis=0) / dt, 0.5 * (b.lo_dot[1:] + b.lo_dot[:-1]), atol=2e-3)
    assert b.min_margin >= 0.0 and b.message.startswith("certified")


def test_the_bound_at_a_warped_plan_time_follows_the_chain_rule(narrow):
    _, fp, b = narrow
    sigma = 0.5 * (fp.tracking_start + fp.tracking_end)
    lo, hi, lo1, hi1, lo2, hi2 = b.at(sigma)
    w = b.at(sigma, 0.5, -0.2)
    assert w[0] == lo and w[1] == hi
    np.testing.assert_allclose(w[2], np.array(lo1) * 0.5)
    np.testing.assert_allclose(w[5], np.array(hi2) * 0.25 + np.array(hi1) * -0.2)


def test_eps_max_caps_the_bound_and_a_bound_too_wide_is_not_certified(narrow):
    mission, fp, _ = narrow
    capped = corridor_bound(fp, CorridorBound(eps_max=0.3), mission.sim.rate_hz)
    assert max(capped.lo.max(), capped.hi.max()) <= 0.3 + 1e-12
    wide = np.full_like(capped.lo, 0.6)  # 0.6 m everywhere cannot pass a 1.1 m window with d_q = 0.27
    margin, message = prove(fp, capped.t, wide, wide, 1.0)
    assert margin < 0 and "< 0" in message


@settings(max_examples=100, deadline=None)
@given(k=arrays(float, st.integers(2, 300), elements=st.floats(0.05, 3.0)), r=st.floats(0.01, 5.0),
       half=st.integers(0, 20))
def test_the_lipschitz_envelope_and_its_smoothing_stay_under_k(k, r, half):
    dt = 0.01
    g = lipschitz_envelope(k[:, None], r, dt)[:, 0]
    assert np.all(g <= k + 1e-12)
    assert np.all(np.abs(np.diff(g)) <= r * dt * (1 + 1e-9) + 1e-12)
    assert g[np.argmin(k)] == pytest.approx(k.min())  # the largest such function: it touches k at its minimum
    s = smooth_under(g[:, None], half)[:, 0]
    assert np.all(s <= g + 1e-12)
    assert np.all(s >= g.min() - 1e-12)


BASE = """version: 1
name: t
kind: quadrotor
frame: ned
world:
  bounds: {lo: [0, -5, -4], hi: [16, 5, 0]}
start: [2, 3, -2]
goal: [14, -3, -1.5]
eps: 0.05
"""


@pytest.mark.parametrize("line,key,expected", [
    ("bound: corridr", "bound", "'constant' or 'corridor'"),
    ("bound: 3", "bound", "'constant' or 'corridor'"),
    ("bound: {type: corridor, rate: 0}", "bound.rate", "a positive number"),
    ("bound: {type: corridor, speed: 1}", "bound.speed", "unknown key 'speed'"),
    ("bound: {type: tube}", "bound.type", "'corridor'"),
    ("bound: {type: corridor, eps_max: 0.01}", "bound.eps_max", "at least eps"),
])
def test_a_bad_bound_key_is_refused_with_file_line_and_key(line, key, expected):
    with pytest.raises(MissionError) as err:
        mission_from_text(BASE + line + "\n", "m.yaml")
    text = str(err.value)
    assert text.startswith(f"m.yaml:10: {key}:") and expected in text


def test_the_bound_key_reads_constant_and_corridor():
    assert mission_from_text(BASE, "m.yaml").bound is None
    assert mission_from_text(BASE + "bound: constant\n", "m.yaml").bound is None
    assert mission_from_text(BASE + "bound: corridor\n", "m.yaml").bound == CorridorBound()
    spec = mission_from_text(BASE + "bound: {type: corridor, rate: 0.1, window: 1.0, eps_max: 0.4}\n", "m").bound
    assert spec == CorridorBound(rate=0.1, window=1.0, eps_max=0.4)


def test_a_flight_under_the_corridor_bound_passes_and_is_judged_against_the_bound_in_force(tmp_path):
    """The hover hop with ``bound: corridor``: PASS, the log's bound moves, and the report's margin is the
    margin to the bound in force at each sample (not to the mission's eps)."""
    text = (MISSIONS / "hover.yaml").read_text().replace("eps: 0.05\n", "eps: 0.05\nbound: corridor\n")
    mission = mission_from_text(text, str(tmp_path / "hover_corridor.yaml"))
    out = fly_mission(FlyRequest(mission, quiet=True, inprocess=True, log_dir=str(tmp_path)))
    assert out.exit_code == EXIT_OK, out.error
    assert out.report.verdict == "PASS"
    log = open_log(out.log_path)
    pos, truth, ref = log.series("/control/position"), log.series("/truth"), log.series("/reference")
    assert pos["eps_lo"].min() == pytest.approx(0.05) and pos["eps_lo"].max() > 0.2  # it moved
    tp = pos["t"]
    sel = (truth["t"] >= ref["t"][0]) & (truth["t"] <= ref["t"][-1])
    t = truth["t"][sel]
    e = truth["p"][sel] - np.stack([np.interp(t, ref["t"], ref["p_d"][:, i]) for i in range(3)], axis=1)
    k = np.clip(np.searchsorted(tp, t, side="right") - 1, 0, len(tp) - 1)
    margin = np.minimum(e + pos["eps_lo"][k], pos["eps_hi"][k] - e)
    assert out.report.min_margin == pytest.approx(margin.min(), abs=1e-6)
    track = next(ph for ph in out.report.phases if ph.name == "track")
    on = (t >= track.t0) & (t <= track.t1)
    assert track.min_margin == pytest.approx(margin[on].min(), abs=2e-6)
    constant = np.minimum(e[on] + 0.05, 0.05 - e[on]).min()
    assert abs(track.min_margin - constant) > 1e-5  # not the margin to the mission's constant eps
