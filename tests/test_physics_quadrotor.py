"""Quadrotor plant: hover, free fall, torque response, drag and wind, payload, motor lag, ground contact."""

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.params import Disturbances, Gust, Payload, Push, QuadParams, SimConfig
from sim.physics import CollisionKind, Mixer, Quadrotor

G = 9.81


def air(cfg=None, start=(0.0, 0.0, -10.0), **kw) -> Quadrotor:
    return Quadrotor(cfg or SimConfig(), start=start, on_ground=False, **kw)


def test_hover_trim_holds_position():
    q = air()
    q.run([q.hover_thrust()] * 4, 2.0)
    s = q.state
    assert np.linalg.norm(s.p - [0.0, 0.0, -10.0]) < 1e-3
    assert np.linalg.norm(s.v) < 1e-6
    assert abs(s.t - 2.0) < 1e-12


def test_free_fall_matches_g():
    cfg = replace(SimConfig().vehicle, drag_coeff=0.0)
    q = air(SimConfig(vehicle=cfg), start=(0.0, 0.0, -100.0))
    q.set_state(p=[0.0, 0.0, -100.0], rotor_thrust=[0.0] * 4)
    q.run([0.0] * 4, 1.0)
    s = q.state
    assert abs(s.v[2] - G) < 1e-9
    assert abs(s.p[2] - (-100.0 + 0.5 * G)) < 1e-9
    # the accelerometer of a falling body reads zero specific force
    np.testing.assert_allclose(q.measure().accel, [0.0, 0.0, 0.0], atol=1e-9)


def test_hovering_accelerometer_reads_minus_g_in_body_z():
    q = air()
    np.testing.assert_allclose(q.measure().accel, [0.0, 0.0, -G], atol=1e-9)


def test_pure_roll_torque_gives_J_inverse_tau():
    q = air()
    mix = Mixer(q.params)
    h = q.mass * G
    tau = 0.2
    # rotors already at the new thrusts (no lag in the way): one step gives alpha = tau / Jx
    cmd = mix.from_wrench([tau, 0.0, 0.0], h)
    q.set_state(p=[0, 0, -10], rotor_thrust=cmd)
    q.step(cmd)
    alpha = q.state.w / q.dt
    np.testing.assert_allclose(alpha, [tau / q.params.inertia[0], 0.0, 0.0], rtol=1e-9, atol=1e-9)
    # and the attitude rolls about +x (right wing down): q = (cos, sin, 0, 0) with phi = alpha t^2 / 2
    q.run(cmd, 0.099)
    t = q.t
    phi = 0.5 * tau / q.params.inertia[0] * t * t
    np.testing.assert_allclose(q.state.q, [math.cos(phi / 2), math.sin(phi / 2), 0, 0], atol=1e-9)


def test_yaw_torque_spins_positive_for_ccw_rotors():
    q = air()
    cmd = [4.0, 4.0, 3.0, 3.0]  # CCW pair stronger
    q.set_state(p=[0, 0, -10], rotor_thrust=cmd)
    q.step(cmd)
    k = q.params.yaw_torque_per_thrust
    assert q.state.w[2] / q.dt == pytest.approx(k * 2.0 / q.params.inertia[2], rel=1e-9)


def test_drag_opposes_air_relative_velocity_and_wind_pushes_downwind():
    q = air()
    q.set_state(p=[0, 0, -10], v=[2.0, 0.0, 0.0], rotor_thrust=[q.hover_thrust()] * 4)
    a = q.acceleration()
    assert a[0] == pytest.approx(-q.params.drag_coeff * 2.0 / q.mass)
    cfg = SimConfig(disturbances=Disturbances(wind=(0.0, 3.0, 0.0)))
    q = air(cfg)
    q.run([q.hover_thrust()] * 4, 1.0)
    s = q.state
    assert s.v[1] > 0.0 and s.p[1] > 0.0  # blown east
    assert abs(s.v[0]) < 1e-12
    # velocity relaxes to the wind speed with time constant m / c
    k = q.params.drag_coeff / q.mass
    assert s.v[1] == pytest.approx(3.0 * (1.0 - math.exp(-k * 1.0)), rel=1e-6)


def test_payload_changes_hover_thrust_and_makes_the_vehicle_sink():
    cfg = SimConfig(disturbances=Disturbances(payload=Payload(mass=0.3, t_attach=0.5)))
    q = air(cfg)
    h0 = q.hover_thrust()
    assert h0 == pytest.approx(1.5 * G / 4)
    q.run([h0] * 4, 1.0)
    assert q.hover_thrust() == pytest.approx(1.8 * G / 4)
    assert q.state.v[2] > 0.5  # sinking after the attach (NED: +z is down)


def test_mass_scale_and_efficiency_are_hidden_plant_changes():
    cfg = SimConfig(disturbances=Disturbances(mass_scale=1.2, motor_efficiency=0.8))
    q = air(cfg)
    assert q.hover_thrust() == pytest.approx(1.5 * 1.2 * G / (4 * 0.8))
    q.run([q.hover_thrust()] * 4, 1.0)
    assert np.linalg.norm(q.state.v) < 1e-9
    q.run([1.5 * G / 4] * 4, 0.5)  # the nominal hover thrust is now too little
    assert q.state.v[2] > 0.5


def test_motor_lag_reaches_63_percent_at_tau():
    q = air()
    q.set_state(p=[0, 0, -10], rotor_thrust=[0.0] * 4)
    tau = q.params.motor_tau
    q.run([8.0] * 4, tau)
    np.testing.assert_allclose(q.state.rotor_thrust, 8.0 * (1 - math.exp(-1.0)), rtol=1e-9)
    assert q.state.rotor_thrust[0] / 8.0 == pytest.approx(0.632, abs=1e-3)


def test_motor_tau_override_and_saturation():
    cfg = SimConfig(disturbances=Disturbances(motor_tau=0.06, motor_efficiency=0.9))
    q = air(cfg)
    q.set_state(p=[0, 0, -10], rotor_thrust=[0.0] * 4)
    q.run([100.0] * 4, 0.06)  # command clipped to T_max, achieved scaled by efficiency
    np.testing.assert_allclose(q.state.rotor_thrust, 0.9 * 8.0 * (1 - math.exp(-1.0)), rtol=1e-9)


def test_push_force_and_torque_over_their_window():
    push = Push(t_start=0.1, duration=0.2, force=(3.0, 0.0, 0.0), torque=(0.0, 0.0, 0.05))
    cfg = SimConfig(vehicle=replace(QuadParams(), drag_coeff=0.0), disturbances=Disturbances(pushes=(push,)))
    q = air(cfg)
    h = [q.hover_thrust()] * 4
    q.run(h, 0.1)
    assert np.linalg.norm(q.state.v) < 1e-12
    q.run(h, 0.2)
    assert q.state.v[0] == pytest.approx(3.0 / 1.5 * 0.2, rel=1e-9)
    assert q.state.w[2] == pytest.approx(0.05 / 0.055 * 0.2, rel=1e-9)
    v = q.state.v[0]
    q.run(h, 0.2)
    assert q.state.v[0] == pytest.approx(v, rel=1e-9)


def test_gust_reaches_the_vehicle_through_drag():
    cfg = SimConfig(disturbances=Disturbances(gusts=(Gust(t_start=0.2, velocity=(0.0, 0.0, -2.0)),)))
    q = air(cfg)
    q.run([q.hover_thrust()] * 4, 0.2)
    assert abs(q.state.v[2]) < 1e-12
    q.run([q.hover_thrust()] * 4, 0.3)
    assert q.state.v[2] < -0.05  # updraft: rises (NED -z)


def test_rests_on_the_ground_without_penetration_or_sliding():
    q = Quadrotor(SimConfig(), start=(1.0, 2.0, -3.0), on_ground=True)
    assert q.on_ground and q.state.p[2] == 0.0
    np.testing.assert_allclose(q.measure().accel, [0.0, 0.0, -G], atol=1e-12)
    q.run([2.0, 0.0, 2.0, 0.0], 1.0)  # uneven, below weight: stays put, level
    s = q.state
    np.testing.assert_allclose(s.p, [1.0, 2.0, 0.0])
    np.testing.assert_allclose(s.v, 0.0)
    np.testing.assert_allclose(s.q, [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    assert q.on_ground


def test_lifts_off_then_lands_and_records_the_touchdown():
    q = Quadrotor(SimConfig(), start=(0.0, 0.0, 0.0), yaw=0.7, on_ground=True)
    q.run([5.0] * 4, 1.0)
    assert not q.on_ground and q.state.p[2] < -0.5
    q.run([1.0] * 4, 3.0)  # well below hover: comes down
    assert q.on_ground and q.landed
    assert q.state.p[2] == 0.0 and np.linalg.norm(q.state.v) == 0.0
    assert len(q.touchdowns) == 1 and q.touchdowns[0].v[2] > 0.0
    # yaw kept through contact
    s = q.state
    assert 2 * math.atan2(s.q[3], s.q[0]) == pytest.approx(0.7, abs=1e-9)


def test_ground_height_comes_from_the_world_box_floor():
    class Room:
        bounds_hi = (10.0, 10.0, 2.0)

        def signed_distance(self, pts):
            return np.full(len(pts), 5.0)

    q = Quadrotor(SimConfig(), start=(0.0, 0.0, -1.0), world=Room(), on_ground=True)
    assert q.state.p[2] == 2.0
    q.run([0.0] * 4, 0.2)
    assert q.state.p[2] == 2.0


def test_bad_config_is_refused_with_the_field_named():
    with pytest.raises(ValueError, match="motor_efficiency"):
        Quadrotor(SimConfig(disturbances=Disturbances(motor_efficiency=0.0)))
    with pytest.raises(ValueError, match="shape"):
        Quadrotor(SimConfig(disturbances=Disturbances(gusts=(Gust(shape="square"),))))
    with pytest.raises(ValueError, match="rate_hz"):
        Quadrotor(SimConfig(rate_hz=0.0))


def test_state_snapshot_is_a_copy():
    q = air()
    s = q.state
    s.p[0] = 99.0
    assert q.state.p[0] == 99.0  # same snapshot until the next step ...
    q.step([q.hover_thrust()] * 4)
    assert q.state.p[0] == 0.0  # ... and the plant itself was never touched


def test_a_fall_from_height_is_a_ground_crash_not_a_landing():
    q = air(start=(0.0, 0.0, -3.0))
    q.set_state(p=[0.0, 0.0, -3.0], rotor_thrust=[0.0] * 4)
    q.run([0.0] * 4, 1.5)
    assert q.landed and len(q.touchdowns) == 1 and q.touchdowns[0].hard
    assert len(q.collisions) == 1 and q.collisions[0].kind is CollisionKind.GROUND
    assert q.collisions[0].t == pytest.approx(q.touchdowns[0].t)


def test_a_gentle_descent_is_a_landing_not_a_crash():
    q = air(start=(0.0, 0.0, -0.5))
    q.set_state(p=[0.0, 0.0, -0.5], v=[0.0, 0.0, 0.5], rotor_thrust=[q.hover_thrust()] * 4)
    q.run([q.hover_thrust()] * 4, 1.5)
    assert q.landed and not q.touchdowns[0].hard and q.collisions == []


def test_nan_command_is_refused():
    q = air()
    with pytest.raises(ValueError, match="NaN"):
        q.step([1.0, float("nan"), 1.0, 1.0])
    q.step(np.array([-1.0, 1e9, 4.0, 4.0]))  # out of range is clipped, not refused
    assert q.state.rotor_thrust.min() >= 0.0 and q.state.rotor_thrust.max() <= 8.0


def test_roll_right_accelerates_east_and_pitch_up_accelerates_south():
    q = air()
    h = [q.hover_thrust()] * 4
    phi = math.radians(10.0)
    q.set_state(p=[0, 0, -10], q=[math.cos(phi / 2), math.sin(phi / 2), 0, 0], rotor_thrust=h)
    a = q.acceleration()
    assert a[1] == pytest.approx(G * math.sin(phi), rel=1e-9) and abs(a[0]) < 1e-12
    q.set_state(p=[0, 0, -10], q=[math.cos(phi / 2), 0, math.sin(phi / 2), 0], rotor_thrust=h)
    a = q.acceleration()
    assert a[0] == pytest.approx(-G * math.sin(phi), rel=1e-9) and abs(a[1]) < 1e-12
