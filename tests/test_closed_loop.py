"""Acceptance: the default SP-PGC keeps |e_i| < eps_i = 0.05 m in every case, in-process at 1 kHz.

Hover, then a 2 m circle at 2 m/s, under each hidden plant change of spgc_drone.cases. Errors are true errors
(ground truth minus reference), over the whole 15 s run.
"""

import numpy as np
import pytest

from spgc_drone.cases import acceptance_cases
from spgc_drone.control.config import controller_preset
from spgc_drone.control.quad import SPGCQuadController
from spgc_drone.harness import run_closed_loop

EPS = np.full(3, 0.05)


@pytest.mark.parametrize("case", acceptance_cases(), ids=lambda c: c.name)
def test_default_controller_stays_strictly_inside_the_bound(case):
    ctrl = SPGCQuadController(controller_preset("default"), EPS, EPS, case.sim.rate_hz)
    run = run_closed_loop(case.sim, ctrl, case.reference, case.duration, EPS, EPS)
    print(f"{case.name}: max|e| = {np.round(run.max_abs_e * 1000, 2)} mm, margin = "
          f"{np.round(run.margin * 1000, 2)} mm")
    assert not run.diverged
    assert np.all(run.max_abs_e < EPS), run.max_abs_e
    assert run.violations == 0


def test_paper_gains_taken_literally_lose_control():
    """gbar = 6.5 with u in newtons (the paper's printed value in our units): the documented failure."""
    from dataclasses import replace

    cfg = controller_preset("paper")
    cfg = replace(cfg, position=replace(cfg.position, gbar=(6.5,) * 3))
    case = acceptance_cases()[0]
    ctrl = SPGCQuadController(cfg, EPS, EPS, case.sim.rate_hz)
    run = run_closed_loop(case.sim, ctrl, case.reference, 6.0, EPS, EPS)
    assert run.diverged or np.any(run.max_abs_e >= EPS)
