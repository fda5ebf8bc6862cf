"""Theorem 1's hypothesis from a log: the allowed sup|gbar xi| for the law flown, and the check on real flights.

The condition is derived in spgc_drone/log/theorem.py. Checked here: it reduces to the paper's 2 eps sqrt(L1 L2)
when K1 = 0 and there is no cap; W' = P_c e1 (finite differences, across the cap); the error system driven by
any disturbance under the allowed bound stays inside eps (integrated); and on in-process flights logged to MCAP
the report says "held" for a calm hover and "did not hold" in a strong gust, with the ratio on the right side.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.params import Disturbances, Gust, SimConfig
from spgc_drone.control import blf
from spgc_drone.control.config import controller_preset
from spgc_drone.control.quad import SPGCQuadController, position_gains
from spgc_drone.harness import flight_end_text, log_steps, run_closed_loop
from spgc_drone.log.metadata import collect_metadata
from spgc_drone.log.reader import open_log
from spgc_drone.log.recorder import Recorder
from spgc_drone.log.report import safety_report
from spgc_drone.log.theorem import AxisLaw, _P_c, allowed_disturbance, condition_holds, lyapunov_w

EPS = np.full(3, 0.05)
DEFAULT = AxisLaw(L1=0.25, L2=6.0, K1=5.75, eps_lo=0.05, eps_hi=0.05, P_max=50.0)
# the default preset as it flies at 1 kHz: its cap derived from the loop
DEFAULT_FLOWN = AxisLaw(L1=0.25, L2=6.0, K1=5.75, eps_lo=0.05, eps_hi=0.05,
                        P_max=position_gains(controller_preset("default"), [0.05] * 3, [0.05] * 3, 1000.0).P_max)


@settings(max_examples=25, deadline=None)
@given(L1=st.floats(0.05, 2.0), L2=st.floats(1.5, 20.0), lo=st.floats(0.01, 0.2), hi=st.floats(0.01, 0.2))
def test_paper_law_allows_exactly_2_eps_sqrt_L1_L2(L1, L2, lo, hi):
    law = AxisLaw(L1, L2, 0.0, lo, hi, None)
    assert allowed_disturbance(law) == pytest.approx(2.0 * min(lo, hi) * math.sqrt(L1 * L2), rel=1e-6)


def test_the_paper_gains_give_0141_and_K1_without_a_cap_allows_anything():
    assert allowed_disturbance(AxisLaw(0.25, 8.0, 0.0, 0.05, 0.05, None)) == pytest.approx(0.1414, abs=1e-4)
    assert math.isinf(allowed_disturbance(AxisLaw(0.25, 6.0, 5.75, 0.05, 0.05, None)))
    capped = allowed_disturbance(DEFAULT)
    assert 0.3 < capped < 10.0  # the cap makes W finite at the bound: a real condition
    assert condition_holds(DEFAULT, 0.99 * capped) and not condition_holds(DEFAULT, 1.01 * capped)


@pytest.mark.parametrize("law", [DEFAULT, AxisLaw(0.25, 8.0, 0.0, 0.04, 0.06, 50.0),
                                 AxisLaw(0.25, 6.0, 5.75, 0.05, 0.05, 50.0, barrier=False)])
def test_lyapunov_w_has_gradient_P_c_e_across_the_cap(law):
    e = np.linspace(-0.97 * law.eps_lo, 0.97 * law.eps_hi, 801)
    h = 1e-7
    fd = (lyapunov_w(law, e + h) - lyapunov_w(law, e - h)) / (2 * h)
    np.testing.assert_allclose(fd, _P_c(law, e) * e, rtol=1e-5, atol=1e-9)


def _fly_error_system(law: AxisLaw, d_of, seconds: float = 3.0, dt: float = 5e-4) -> float:
    """max |e1| of e1' = e2 - L1 e1 / P_c - K1 e1, e2' = -L2 e2 - P_c e1 + d (RK4), from rest."""
    cap = blf.cap_error(law.eps_lo, law.eps_hi, law.P_max)

    def f(e1, e2, t):
        P = law.P_max if not cap[0] < e1 < cap[1] else blf.barrier_gain(e1, law.eps_lo, law.eps_hi)
        return e2 - law.L1 * e1 / P - law.K1 * e1, -law.L2 * e2 - P * e1 + d_of(t, e1, e2)

    e1 = e2 = worst = 0.0
    for k in range(int(seconds / dt)):
        t = k * dt
        a1, b1 = f(e1, e2, t)
        a2, b2 = f(e1 + 0.5 * dt * a1, e2 + 0.5 * dt * b1, t + 0.5 * dt)
        a3, b3 = f(e1 + 0.5 * dt * a2, e2 + 0.5 * dt * b2, t + 0.5 * dt)
        a4, b4 = f(e1 + dt * a3, e2 + dt * b3, t + dt)
        e1 += dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        e2 += dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
        worst = max(worst, abs(e1))
    return worst


@pytest.mark.parametrize("policy", ["constant", "bang-bang on e2", "2 Hz sine"])
def test_any_disturbance_under_the_allowed_bound_keeps_e1_inside(policy):
    delta = 0.95 * allowed_disturbance(DEFAULT)
    d_of = {"constant": lambda t, e1, e2: delta,
            "bang-bang on e2": lambda t, e1, e2: delta * (1.0 if e2 >= 0 else -1.0),
            "2 Hz sine": lambda t, e1, e2: delta * math.sin(2 * math.pi * 2.0 * t)}[policy]
    assert _fly_error_system(DEFAULT, d_of) < DEFAULT.eps_hi


def test_the_integrated_error_system_can_leave_the_bound():
    """The check above is not vacuous: four times the allowed push takes e1 out (the condition is sufficient,
    and conservative by about two: 2 x allowed still stays inside, at 45 mm)."""
    assert _fly_error_system(DEFAULT, lambda *_: 4.0 * allowed_disturbance(DEFAULT)) > DEFAULT.eps_hi


class Hover:
    """A fixed point 2 m up (NED), as a reference: p_d, v_d, a_d, j_d."""

    def evaluate(self, t):
        t = np.atleast_1d(t)
        z = np.zeros((len(t), 3))
        return np.tile([0.0, 0.0, -2.0], (len(t), 1)), z, z.copy(), z.copy()


def _logged_flight(tmp_path, name: str, sim: SimConfig, seconds: float, preset: str = "default"):
    cfg = controller_preset(preset)
    meta = collect_metadata(None, name=name, eps_lo=EPS, eps_hi=EPS, parameters={"controller": cfg},
                            controller_preset=preset)
    with Recorder.create(tmp_path, name, meta) as rec:
        ctrl = SPGCQuadController(cfg, EPS, EPS, sim.rate_hz)
        run = run_closed_loop(sim, ctrl, Hover(), seconds, EPS, EPS, on_step=log_steps(rec, Hover(), EPS, EPS))
        rec.event(float(run.t[-1]), "info", flight_end_text(run))
    return safety_report(open_log(rec.path)), run


def test_a_calm_hover_holds_the_hypothesis_and_a_strong_gust_breaks_it(tmp_path):
    calm, _ = _logged_flight(tmp_path, "calm", SimConfig(), 2.0)  # no wind: even 1 m/s of it starts above 0.3
    gust, run = _logged_flight(tmp_path, "gust", SimConfig(
        disturbances=Disturbances(gusts=(Gust(1.0, (8.0, 0.0, 0.0), "step"),))), 2.0)
    allowed = allowed_disturbance(DEFAULT_FLOWN)
    th_calm, th_gust = calm.theorem1, gust.theorem1
    assert th_calm.held is True and 0.0 < th_calm.ratio < 1.0 and th_calm.samples == 1999
    assert "Theorem 1 hypothesis: held" in calm.text()
    assert th_gust.held is False and th_gust.ratio > 1.0 and th_gust.axis == "x"
    assert th_gust.allowed[0] == pytest.approx(allowed) and th_gust.sup[0] > allowed
    assert 1.0 <= th_gust.t_sup < 1.2  # the step reaches the vehicle at 1 s
    assert "Theorem 1 hypothesis: did not hold" in gust.text() and "ratio" in gust.text()
    # the hypothesis is about the proof: the flight itself kept its bound and is judged on that
    assert gust.verdict == "PASS" and np.all(run.max_abs_e < EPS) and gust.segment


def test_gains_that_do_not_reproduce_du_are_not_used(tmp_path):
    sim = SimConfig(disturbances=Disturbances(wind=(1.0, 0.0, 0.0)))
    cfg = controller_preset("default")
    wrong = controller_preset("paper")  # logged as if the paper's gains had flown
    meta = collect_metadata(None, name="wrong", eps_lo=EPS, eps_hi=EPS, parameters={"controller": wrong},
                            controller_preset="paper")
    with Recorder.create(tmp_path, "wrong", meta) as rec:
        run = run_closed_loop(sim, SPGCQuadController(cfg, EPS, EPS, sim.rate_hz), Hover(), 0.5, EPS, EPS,
                              on_step=log_steps(rec, Hover(), EPS, EPS))
        rec.event(float(run.t[-1]), "info", flight_end_text(run))
    rep = safety_report(open_log(rec.path))
    assert rep.theorem1.held is None and "do not reproduce the logged du" in rep.theorem1.note
    assert "Theorem 1 hypothesis: not evaluated" in rep.text()
