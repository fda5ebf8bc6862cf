"""The integrator against an independent RK4 reference of the same ODE: accuracy and second order."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.params import QuadParams
from sim.physics import reference, rigid_body

P = QuadParams()
WIND = (1.0, -0.5, 0.2)
HOLD = 0.01  # commands change every 10 ms, so every step size sees the same input


def commands(t: float) -> np.ndarray:
    """A busy manoeuvre: rolling, pitching, yawing and climbing, within [0, 8] N."""
    k = math.floor(t / HOLD + 1e-9) * HOLD
    base = 3.8 + 1.5 * math.sin(2.0 * k)
    return np.clip(base + np.array([1.2 * math.sin(5 * k), -1.0 * math.sin(4 * k + 1),
                                    0.8 * math.cos(6 * k), -0.9 * math.cos(3 * k)]), 0.0, 8.0)


def rk4(x0: np.ndarray, duration: float, dt: float) -> np.ndarray:
    x = x0.copy()
    for k in range(int(round(duration / dt))):
        x = reference.rk4_step(x, commands(k * dt), dt, P, np.array(WIND))
    return x


def ours(x0: np.ndarray, duration: float, dt: float) -> np.ndarray:
    consts = rigid_body.BodyConstants.make(dt, P.gravity, P.inertia, P.arm_length, P.yaw_torque_per_thrust,
                                           P.drag_coeff, P.motor_tau)
    s = tuple(x0.tolist())
    for k in range(int(round(duration / dt))):
        s = rigid_body.step(s, *commands(k * dt).tolist(), P.mass, consts, WIND)
    return np.array(s)


X0 = np.array([0, 0, -10, 0.5, 0, 0, 1, 0, 0, 0, 0, 0, 0, 3.7, 3.7, 3.7, 3.7], float)
DURATION = 1.5


def test_second_order_and_close_to_rk4_at_1khz():
    ref = rk4(X0, DURATION, 2.5e-4)
    # the manoeuvre is really busy: it rotates and translates by a lot
    assert np.abs(ref[10:13]).max() > 1.0 and np.linalg.norm(ref[0:3] - X0[0:3]) > 0.5
    err = {dt: ours(X0, DURATION, dt) - ref for dt in (1e-3, 2e-3)}
    e1 = np.abs(err[1e-3])
    assert e1[0:3].max() < 1e-4  # position within 0.1 mm after 1.5 s of manoeuvring
    assert e1[3:6].max() < 1e-4 and e1[6:13].max() < 1e-4 and e1[13:17].max() < 1e-9
    ratio = np.linalg.norm(err[2e-3][0:13]) / np.linalg.norm(err[1e-3][0:13])
    assert 3.0 < ratio < 5.0  # halving dt divides the error by ~4: second order


def test_torque_free_spin_conserves_angular_momentum_and_unit_quaternion():
    dt = 1e-3
    consts = rigid_body.BodyConstants.make(dt, 0.0, P.inertia, P.arm_length, 0.016, 0.0, 0.03)
    J = np.array(P.inertia)
    s = (0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 2.0, 0.1, 3.0, 0, 0, 0, 0)

    def world_momentum(s):
        return reference.rotation(np.array(s[6:10])) @ (J * np.array(s[10:13]))

    L0 = world_momentum(s)
    for _ in range(5000):
        s = rigid_body.step(s, 0.0, 0.0, 0.0, 0.0, 1.5, consts)
    assert np.linalg.norm(world_momentum(s) - L0) / np.linalg.norm(L0) < 1e-3
    assert abs(np.linalg.norm(s[6:10]) - 1.0) < 1e-12


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-20.0, 20.0), min_size=3, max_size=3), st.floats(0.0, 8.0))
def test_any_rate_keeps_a_unit_quaternion_and_finite_state(w, c):
    consts = rigid_body.BodyConstants.make(1e-3, 9.81, P.inertia, P.arm_length, 0.016, 0.3, 0.03)
    s = (0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, *w, c, 0, c, 0)
    for _ in range(20):
        s = rigid_body.step(s, c, 0.0, 0.0, c, 1.5, consts)
    assert all(math.isfinite(x) for x in s)
    assert abs(math.sqrt(sum(x * x for x in s[6:10])) - 1.0) < 1e-12


def test_instant_motors_when_tau_is_zero():
    consts = rigid_body.BodyConstants.make(1e-3, 9.81, P.inertia, P.arm_length, 0.016, 0.3, 0.0)
    s = rigid_body.step((0,) * 6 + (1.0, 0, 0, 0) + (0,) * 7, 5.0, 5.0, 5.0, 5.0, 1.5, consts)
    assert s[13:17] == (5.0, 5.0, 5.0, 5.0)
