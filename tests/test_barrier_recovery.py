"""The default barrier after large excursions and under heavy noise: back inside eps within 3 s of the
disturbance ending and staying there (no limit cycle), and the bound held at 8x the paper's case-6 noise."""

import numpy as np
import pytest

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
