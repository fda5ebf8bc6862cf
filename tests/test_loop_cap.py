"""The loop model the barrier's cap is derived from, and the cap itself (spgc_drone.control.loop)."""

import math

import numpy as np
import pytest

from spgc_drone.control.config import controller_preset
from spgc_drone.control.loop import (
    closed_loop_stable,
    first_order_loop,
    loop_cap,
    phase_margin,
    quad_inner_loop,
    stiffness_damping,
)
from spgc_drone.control.quad import loop_derived_cap, position_gains


def test_stiffness_damping_at_the_centre_is_the_linear_law():
    # P(0) = 1: k = L2 (L1 + K1) + 1, c = L2 + K1 + L1 (the default's 37 s^-2 and 12 s^-1)
    k, c = stiffness_damping(1.0, 0.25, 6.0, 5.75)
    assert k == pytest.approx(37.0)
    assert c == pytest.approx(12.0)


def test_phase_margin_of_a_known_loop():
    # Pure delay-free double integrator with PD and an ideal inner loop: L = (c s + k)/s^2, margin = atan(c w / k)
    ideal = first_order_loop(1e-9, 1e9)
    k, c = 4.0, 4.0
    pm, f = phase_margin(k, c, ideal)
    w = 2 * math.pi * f
    assert abs(c * 1j * w + k) / w**2 == pytest.approx(1.0, rel=1e-2)
    assert pm == pytest.approx(math.degrees(math.atan2(c * w, k)), abs=0.5)


def test_routh_limit_of_the_first_order_loop():
    # s^2 (tau s + 1) + c s + k is stable iff k < c / tau (no delay)
    tau, c = 0.1, 20.0
    G = first_order_loop(tau, 1e9)
    assert closed_loop_stable(0.9 * c / tau, c, G)
    assert not closed_loop_stable(1.1 * c / tau, c, G)
    assert phase_margin(1.1 * c / tau, c, G)[0] == -math.inf


@pytest.mark.parametrize("L1, L2, K1", [(0.25, 6.0, 5.75), (0.25, 8.0, 0.0), (0.1, 20.0, 0.0)])
def test_cap_is_where_the_margin_reaches_the_target(L1, L2, K1):
    G = quad_inner_loop(0.03, 1200.0, 50.0, 1000.0, lead_tau=0.01)
    cap = loop_cap(L1, L2, K1, G, 30.0)
    assert cap > 1.0
    assert phase_margin(*stiffness_damping(cap, L1, L2, K1), G)[0] >= 30.0
    assert phase_margin(*stiffness_damping(cap * 1.03, L1, L2, K1), G)[0] < 30.0
    for P in np.geomspace(1.0, cap, 12):  # every gain up to the cap keeps the margin
        assert phase_margin(*stiffness_damping(P, L1, L2, K1), G)[0] >= 30.0 - 1e-6


def test_no_budget_gives_a_cap_of_one():
    # The paper preset's inner loop (INDI 220 / 26, no lead) under the stiff centre has 7-8 deg of margin.
    G = quad_inner_loop(0.03, 220.0, 26.0, 1000.0)
    assert phase_margin(37.0, 12.0, G)[0] < 10.0
    assert loop_cap(0.25, 6.0, 5.75, G, 30.0) == 1.0


def test_default_has_no_stiffness_budget():
    # The default's inner loop is the slow INDI: the derived cap is 1 and the law is P = I.
    cfg = controller_preset("default")
    assert loop_derived_cap(cfg, 1000.0) == 1.0
    assert position_gains(cfg, [0.05] * 3, [0.05] * 3, 1000.0).P_max == 1.0


def test_cap_follows_the_vehicle_and_the_rate():
    cfg = controller_preset("fast-loop")
    at_1k = loop_derived_cap(cfg, 1000.0)
    assert at_1k == pytest.approx(position_gains(cfg, [0.05] * 3, [0.05] * 3, 1000.0).P_max)
    assert loop_derived_cap(cfg, 100.0) < at_1k  # more sample delay, less margin, a lower cap
    from dataclasses import replace

    # Without the motor-inverse lead the nominal motor lag enters the loop, and the cap moves with it.
    plain = replace(cfg, attitude=replace(cfg.attitude, Kp=(800.0, 800.0, 40.0), Kd=(55.0, 55.0, 10.0),
                                          motor_lead_tau=None))
    slow = replace(plain, vehicle=replace(plain.vehicle, motor_tau=0.02))
    assert abs(loop_derived_cap(slow, 1000.0) - loop_derived_cap(plain, 1000.0)) > 0.5


def test_model_phase_matches_the_measured_inner_loop():
    """The loop model the cap uses against the in-process measurement (estimator, INDI, motors, rigid body)."""
    from spgc_drone.evaluation.inner_loop import phase_at

    for preset in ("default", "fast-loop"):
        cfg = controller_preset(preset)
        att = cfg.attitude
        G = quad_inner_loop(cfg.vehicle.motor_tau, att.Kp[0], att.Kd[0], 1000.0, att.motor_lead_tau)
        _, measured = phase_at(cfg, 2.0)
        model = math.degrees(np.angle(G(np.array([2 * math.pi * 2.0])))[0])
        assert measured == pytest.approx(model, abs=8.0)
