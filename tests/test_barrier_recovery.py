"""The default barrier after large excursions and under heavy noise: back inside eps within 3 s of the
disturbance ending and staying there (no limit cycle), and the bound held at 8x the paper's case-6 noise."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.cases import family_cases
from spgc_drone.control.config import controller_preset
from spgc_drone.evaluation.ablation import run_case, settled

CASES = {c.name: c for c in family_cases()}


@pytest.mark.parametrize("name", ["shove 30 N for 0.4 s", "step gust 16", "tug 10 N over 0.5 s, 1 s, off"])
def test_default_comes_back_inside_and_stays(name):
    case = CASES[name]
    run = run_case(case, controller_preset("default"))
    assert not run.diverged
    assert case.settle_from is not None and case.settle_from <= case.duration - 2.0
    assert settled(run, case.settle_from), (
        f"{name}: max |e| after {case.settle_from} s is "
        f"{np.max(np.abs(run.e[run.t >= case.settle_from])) * 1e3:.1f} mm")


def test_the_shove_really_leaves_the_bound():
    # The 2 g shove is an excursion far past the bound and the cap, not a case the linear margin absorbs.
    run = run_case(CASES["shove 30 N for 0.4 s"], controller_preset("default"))
    assert float(np.max(np.abs(run.e))) > 0.2


def test_default_holds_the_bound_at_8x_noise_and_does_no_worse_than_P_equal_I():
    case = CASES["noise 8x"]
    default = run_case(case, controller_preset("default"))
    plain = run_case(case, controller_preset("no-barrier"))
    assert default.inside
    assert float(np.max(default.max_abs_e)) <= float(np.max(plain.max_abs_e)) + 1e-4


def test_every_family_cell_is_one_command(capsys):
    from spgc_drone.cli import main

    assert main(["ablation", "--families", "--case", "tug ramp 8 N", "--preset", "default",
                 "--preset", "no-barrier"]) == 0
    out = capsys.readouterr().out
    row = [line for line in out.splitlines() if line.startswith("tug ramp 8 N over 2 s")]
    assert len(row) == 1
    cells = row[0].split()[-2:]
    assert all(float(c) < 50.0 for c in cells)  # held by both, figures in mm
    assert main(["ablation", "--families", "--case", "no such case"]) == 2


def test_default_flies_the_P_equal_I_law_on_its_own_loop():
    # Its derived cap is 1, so with every filter and guard in place it flies the ablation's law exactly.
    from dataclasses import replace

    case = replace(CASES["noise 4x"], duration=3.0)
    a = run_case(case, controller_preset("default"))
    b = run_case(case, controller_preset("no-barrier"))
    assert np.array_equal(a.p, b.p)


def test_filtered_barrier_gain_ignores_measurement_noise():
    # fast-loop has a real cap (44.8); 40 mm of position noise (8x case 6) at zero true error must not drive P
    # to it when P is evaluated on the complementary-filtered error, and does when it is evaluated on e1.
    from dataclasses import replace

    from spgc_drone.control.quad import Reference, SPGCQuadController, VehicleMeasurement

    cfg = controller_preset("fast-loop")
    raw = replace(cfg, position=replace(cfg.position, barrier_filter_hz=None))
    eps = np.full(3, 0.05)
    rng = np.random.default_rng(3)
    peaks = {}
    for name, c in (("filtered", cfg), ("raw", raw)):
        ctrl = SPGCQuadController(c, eps, eps, 1000.0)
        ref = Reference((0.0, 0.0, -5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        peak = 0.0
        for k in range(2000):
            p = (0.04 * rng.standard_normal(3) + np.array([0.0, 0.0, -5.0])).tolist()
            v = (0.08 * rng.standard_normal(3)).tolist()
            meas = VehicleMeasurement(k * 1e-3, p, v, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, -9.81),
                                      (857.0,) * 4)
            P = float(np.max(ctrl.update(meas, ref).position.P))
            if k >= 500:  # the filter starts at the first (noisy) sample; 0.5 s is six time constants
                peak = max(peak, P)
        peaks[name] = peak
    cap = SPGCQuadController(cfg, eps, eps, 1000.0).position.gains.P_max
    assert peaks["raw"] == pytest.approx(cap)
    assert peaks["filtered"] < 2.0


# -- the paper's uncapped barrier outside the bound: the recovery law ---------------------------------------

def _paper_controller(eps: float = 0.05):
    from spgc_drone.control.position import SPGCController
    from spgc_drone.control.quad import position_gains

    gains = position_gains(controller_preset("paper"), [eps] * 3, [eps] * 3, 1000.0)
    return gains, SPGCController(gains)


def _step(ctrl, e: float):
    """One sample at error e on x (the other axes at 0), nothing moving: (P on x, du on x)."""
    zero = [0.0, 0.0, 0.0]
    out = ctrl.update([e, 0.0, 0.0], zero, zero, zero, zero, zero, zero)
    return float(out.P[0]), float(out.du[0])


def test_paper_law_recovers_at_the_loop_stiffness_and_hands_back_under_it():
    import copy

    from spgc_drone.control import blf
    from spgc_drone.control.quad import loop_derived_cap

    eps = 0.05
    gains, ctrl = _paper_controller(eps)
    P_rec = gains.P_recover
    assert gains.P_max is None and P_rec == loop_derived_cap(controller_preset("paper"), 1000.0) > 1.0
    assert _step(ctrl, 0.3 * eps)[0] == blf.barrier_terms(0.3 * eps, eps, eps)[0]  # inside: the paper's law exactly
    assert ctrl.recovering == [False, False, False]
    before = copy.deepcopy(ctrl)
    P_out, du = _step(ctrl, 1.5 * eps)
    assert P_out == P_rec and ctrl.recovering[0] and np.isfinite(du)  # the guard's P there is about 2.5e8
    # Outside, the law is linear in the true error at P_rec: d(du)/de = gbar^-1 (-(L2 L1 / P_rec + P_rec)).
    h = 1e-6
    lo, hi = copy.deepcopy(before), copy.deepcopy(before)
    slope = (_step(hi, 1.5 * eps + h)[1] - _step(lo, 1.5 * eps - h)[1]) / (2 * h)
    L1, L2, g = gains.L1[0], gains.L2[0], gains.gbar[0, 0]
    assert slope == pytest.approx(-(L2 * L1 / P_rec + P_rec) / g, rel=1e-6)
    c_lo, c_hi = blf.cap_error(eps, eps, P_rec)
    assert 0.5 * eps < c_hi < 0.9 * eps
    assert _step(ctrl, 0.9 * eps)[0] == P_rec and ctrl.recovering[0]  # back inside, P(e) still above P_rec
    assert _step(ctrl, 0.5 * eps)[0] == blf.barrier_terms(0.5 * eps, eps, eps)[0]  # under it: the paper's law again
    assert ctrl.recovering == [False, False, False]


@pytest.mark.parametrize("name", ["shove 30 N for 0.4 s", "step gust 16", "tug 10 N over 0.5 s, 1 s, off"])
def test_paper_law_comes_back_inside_after_leaving_the_bound(name):
    # The law as printed lost control in each of these (its guarded P of about 1e8 outside the bound).
    case = CASES[name]
    run = run_case(case, controller_preset("paper"))
    assert not run.inside and not run.diverged
    assert settled(run, case.settle_from)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=5, max_size=40))
def test_batched_recovery_matches_the_scalar_controller(errors_in_eps):
    """The batched runner's recovery state follows the scalar controller's, sample by sample."""
    from spgc_drone.control.batch import BatchSPGCQuadController

    eps = 0.05
    _, scalar = _paper_controller(eps)
    batch = BatchSPGCQuadController(controller_preset("paper"), np.full(3, eps), np.full(3, eps), 1000.0, n=1)
    zero = np.zeros((1, 3))
    for k in errors_in_eps:
        e = np.array([[k * eps, -0.5 * k * eps, 0.0]])
        out = scalar.update(e[0].tolist(), [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3)
        got = batch._position(e, zero, zero, zero, zero, zero, zero)
        assert batch.recovering[0].tolist() == scalar.recovering
        np.testing.assert_array_equal(got[6][0], out.P)
        np.testing.assert_allclose(got[1][0], out.du, rtol=1e-12, atol=1e-12)


def test_a_shoved_paper_flight_fails_its_verdict_but_comes_back_and_lands(tmp_path):
    """The whole product: the hover mission on the printed law, shoved sideways by 20 N for 0.2 s mid-track. The
    verdict says the bound broke; the vehicle comes back, hits nothing and lands (the printed law's guarded P
    sent it 5 m off and into 9 collisions)."""
    from conftest import HOVER_MISSION

    from spgc_drone.companion.run import FlyRequest, fly_mission

    text = HOVER_MISSION.read_text().replace("preset: default", "preset: paper")
    text += "sim:\n  disturbances:\n    pushes: [{t_start: 9.0, duration: 0.2, force: [0.0, 20.0, 0.0]}]\n"
    mission = tmp_path / "hover_shoved.yaml"
    mission.write_text(text)
    out = fly_mission(FlyRequest(mission=str(mission), log_dir=str(tmp_path), inprocess=True, quiet=True))
    rep = out.report
    assert rep is not None and rep.verdict == "FAIL" and rep.inside_pct < 100.0
    assert not rep.collisions and out.flight.phase.value == "done"
    assert max(a.max_abs_e for a in rep.axes) < 0.5
    assert rep.min_tube_margin is not None and rep.min_tube_margin > 0.0  # inside the planner's tube throughout
