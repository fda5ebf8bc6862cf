"""Quad-X mixer: geometry signs, round trip, normalisation and saturation priority."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.params import QuadParams
from sim.physics.mixer import Mixer

P = QuadParams()
MIX = Mixer(P)
A = P.arm_length / math.sqrt(2.0)
K = P.yaw_torque_per_thrust


def test_single_rotor_torques_follow_the_px4_layout():
    # motor 1 front-right CCW: rolls left (-), pitches nose up (+), yaws + (FRD)
    tau, f = MIX.wrench([1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(tau, [-A, A, K])
    assert f == 1.0
    # motor 3 front-left CW: rolls right (+), nose up (+), yaws -
    tau, _ = MIX.wrench([0.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(tau, [A, A, -K])
    # torque = r x F with F = (0, 0, -T) at the rotor position, for all four rotors
    pos = [(A, A), (-A, -A), (A, -A), (-A, A)]
    for i, (x, y) in enumerate(pos):
        t = [0.0] * 4
        t[i] = 2.0
        tau, _ = MIX.wrench(t)
        np.testing.assert_allclose(tau[:2], np.cross([x, y, 0.0], [0.0, 0.0, -2.0])[:2])


wrench_inside = st.tuples(
    st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.05, 0.05), st.floats(8.0, 24.0))


@settings(max_examples=200, deadline=None)
@given(wrench_inside)
def test_round_trip_when_unsaturated(w):
    r, p, y, f = w
    cmd = MIX.from_wrench([r, p, y], f)
    if cmd.min() <= 1e-9 or cmd.max() >= P.rotor_thrust_max - 1e-9:
        return  # touched a bound: not the unsaturated case
    tau, thrust = MIX.wrench(cmd)
    np.testing.assert_allclose(tau, [r, p, y], atol=1e-12)
    assert abs(thrust - f) < 1e-12


def test_normalised_full_scale_values():
    cmd = MIX.from_normalized([0.0, 0.0, 0.0], 1.0)
    np.testing.assert_allclose(cmd, [P.rotor_thrust_max] * 4)
    cmd = MIX.from_normalized([0.5, 0.0, 0.0], 0.5)  # roll 0.5 = a * T_max
    tau, f = MIX.wrench(cmd)
    np.testing.assert_allclose(tau, [A * P.rotor_thrust_max, 0.0, 0.0], atol=1e-12)
    assert abs(f - 2.0 * P.rotor_thrust_max) < 1e-12
    tn, fn = MIX.to_normalized(tau, f)
    np.testing.assert_allclose(tn, [0.5, 0.0, 0.0], atol=1e-12)
    assert abs(fn - 0.5) < 1e-12


def test_normalised_inputs_are_clipped():
    np.testing.assert_allclose(MIX.from_normalized([0, 0, 0], 3.0), [P.rotor_thrust_max] * 4)
    np.testing.assert_allclose(MIX.from_normalized([0, 0, 0], -1.0), [0.0] * 4)


def test_yaw_is_dropped_first_and_roll_pitch_thrust_are_kept():
    # roll/pitch/thrust feasible, but a large yaw demand would saturate: yaw is scaled, the rest exact
    r, p, f = 0.3, -0.2, 16.0
    cmd = MIX.from_wrench([r, p, 1.0], f)
    assert cmd.min() >= 0.0 and cmd.max() <= P.rotor_thrust_max
    tau, thrust = MIX.wrench(cmd)
    assert abs(tau[0] - r) < 1e-12 and abs(tau[1] - p) < 1e-12 and abs(thrust - f) < 1e-12
    assert 0.0 < tau[2] < 1.0
    # and the yaw kept is the largest feasible: one rotor sits on a bound
    assert math.isclose(cmd.max(), P.rotor_thrust_max) or math.isclose(cmd.min(), 0.0, abs_tol=1e-12)


def test_infeasible_roll_pitch_drops_yaw_and_clips():
    cmd = MIX.from_wrench([3.0, 0.0, 0.1], 20.0)
    t = 0.25 * 20.0
    c = 0.25 * 3.0 / A
    expect = np.clip([t - c, t + c, t + c, t - c], 0.0, P.rotor_thrust_max)
    np.testing.assert_allclose(cmd, expect)


@settings(max_examples=300, deadline=None)
@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-1.0, 1.0), st.floats(0.0, 34.0))
def test_saturation_priority_for_any_demand(r, p, y, f):
    cmd = MIX.from_wrench([r, p, y], f)
    assert cmd.min() >= 0.0 and cmd.max() <= P.rotor_thrust_max
    rp = 0.25 * f + 0.25 / A * (r * np.array([-1, 1, 1, -1]) + p * np.array([1, -1, 1, -1]))
    tau, thrust = MIX.wrench(cmd)
    if rp.min() >= 0.0 and rp.max() <= P.rotor_thrust_max:
        # roll, pitch and thrust kept exactly; yaw same sign, no more than asked, and maximal
        assert abs(tau[0] - r) < 1e-9 and abs(tau[1] - p) < 1e-9 and abs(thrust - f) < 1e-9
        assert tau[2] * y >= -1e-15 and abs(tau[2]) <= abs(y) + 1e-12
        if abs(tau[2]) < abs(y) - 1e-12:
            assert cmd.max() > P.rotor_thrust_max - 1e-9 or cmd.min() < 1e-9
    else:
        # yaw dropped, each rotor clipped
        np.testing.assert_allclose(cmd, np.clip(rp, 0.0, P.rotor_thrust_max), atol=1e-12)
