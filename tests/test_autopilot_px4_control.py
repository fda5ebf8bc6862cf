"""The PX4 cascade as a pure class: its math (hypothesis) and closed-loop behaviour on the real physics."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.autopilot.px4_control import (
    ActuatorSetpoint,
    AttitudeSetpoint,
    PX4Cascade,
    PX4Gains,
    RatesSetpoint,
    TrajectorySetpoint,
    bodyz_to_attitude,
    constrain_xy,
    dcm_to_quat,
    limit_tilt,
    quat_to_dcm,
    yaw_of,
)
from sim.params import SimConfig
from sim.physics.mixer import Mixer
from sim.physics.quadrotor import Quadrotor

unit = st.floats(-1.0, 1.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


def _unit_vec(x: float, y: float, z: float) -> np.ndarray | None:
    v = np.array([x, y, z])
    n = np.linalg.norm(v)
    return None if n < 1e-3 else v / n


@given(unit, unit, unit, unit)
def test_dcm_to_quat_inverts_quat_to_dcm(w, x, y, z):
    q = np.array([w, x, y, z])
    if np.linalg.norm(q) < 1e-3:
        return
    q = q / np.linalg.norm(q)
    q2 = dcm_to_quat(quat_to_dcm(q))
    assert min(np.linalg.norm(q2 - q), np.linalg.norm(q2 + q)) < 1e-9


@given(unit, unit, st.floats(0.05, 1.0), st.floats(0.05, 1.5))
def test_limit_tilt_never_exceeds_the_limit_and_keeps_unit_length(x, y, z, tilt_max):
    v = _unit_vec(x, y, z)
    if v is None:
        return
    out = limit_tilt(v, np.array([0.0, 0.0, 1.0]), tilt_max)
    assert abs(np.linalg.norm(out) - 1.0) < 1e-9
    assert math.acos(min(1.0, out[2])) <= tilt_max + 1e-9
    if math.acos(min(1.0, v[2])) <= tilt_max:
        assert np.allclose(out, v)


@given(unit, unit, st.floats(0.2, 1.0), angle)
def test_bodyz_to_attitude_points_body_z_and_keeps_heading(x, y, z, yaw):
    body_z = _unit_vec(x, y, z)
    if body_z is None or body_z[2] < 0.2:
        return
    q = bodyz_to_attitude(body_z, yaw)
    R = quat_to_dcm(q)
    assert np.allclose(R[:, 2], body_z, atol=1e-9)
    # The body x axis lies in the vertical plane of the requested heading.
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    side = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    assert abs(R[:, 0] @ side) < 1e-9 and R[:, 0] @ heading > 0


@given(st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20), st.floats(0.5, 15))
def test_constrain_xy_respects_the_limit_and_prefers_the_position_part(a, b, c, d, vmax):
    v0, v1 = np.array([a, b]), np.array([c, d])
    out = constrain_xy(v0, v1, vmax)
    assert np.linalg.norm(out) <= vmax + 1e-6 or np.linalg.norm(v0 + v1) <= vmax
    if np.linalg.norm(v0 + v1) <= vmax:
        assert np.allclose(out, v0 + v1)


def _fly(setpoint, seconds: float, start_in_air: bool = True, mass_scale: float = 1.0):
    from dataclasses import replace

    cfg = SimConfig()
    # 500 Hz physics keeps these closed-loop checks quick; the cascade runs every step as in the sim.
    cfg = replace(cfg, rate_hz=500.0, disturbances=replace(cfg.disturbances, mass_scale=mass_scale))
    quad = Quadrotor(cfg, start=(0.0, 0.0, -5.0), on_ground=not start_in_air)
    veh = cfg.vehicle
    cascade = PX4Cascade(PX4Gains(), Mixer(veh), veh.mass * veh.gravity / (4 * veh.rotor_thrust_max))
    cascade.landed = False
    trace = []
    for _ in range(int(seconds / quad.dt)):
        cmd = cascade.update(quad.state, setpoint, quad.dt)
        quad.step(cmd)
        trace.append(quad.state.p.copy())
    return quad, np.array(trace), cascade


def test_position_hold_is_stable_from_a_hover_start():
    quad, trace, _ = _fly(TrajectorySetpoint(position=(0.0, 0.0, -5.0), yaw=0.0), 3.0)
    assert np.abs(trace - [0.0, 0.0, -5.0]).max() < 0.05


def test_position_step_of_2_m_settles_with_px4_like_overshoot():
    quad, trace, _ = _fly(TrajectorySetpoint(position=(2.0, 0.0, -5.0), yaw=0.0), 8.0)
    assert abs(trace[-1, 0] - 2.0) < 0.05
    assert trace[:, 0].max() < 2.0 + 0.3  # PX4 defaults overshoot a little, not wildly
    assert np.abs(trace[:, 2] + 5.0).max() < 0.3


def test_velocity_limit_caps_horizontal_speed():
    gains = PX4Gains()
    quad, trace, cascade = _fly(TrajectorySetpoint(position=(40.0, 0.0, -5.0), yaw=0.0), 6.0)
    speeds = np.linalg.norm(np.diff(trace[:, :2], axis=0), axis=1) / quad.dt
    assert speeds.max() <= gains.MPC_XY_VEL_MAX + 0.5
    cascade.set_velocity_limits(2.0, 1.0, 1.0)
    state = quad.state
    for _ in range(3000):
        quad.step(cascade.update(quad.state, TrajectorySetpoint(position=(40.0, 30.0, -5.0)), quad.dt))
    state = quad.state
    assert np.linalg.norm(state.v[:2]) < 2.0 + 0.3


def test_velocity_integrator_removes_a_30_percent_mass_error():
    _, trace, _ = _fly(TrajectorySetpoint(position=(0.0, 0.0, -5.0), yaw=0.0), 10.0, mass_scale=1.3)
    assert abs(trace[-1, 2] + 5.0) < 0.05  # the vertical I term (MPC_Z_VEL_I_ACC) trims the hover thrust


def test_acceleration_feed_forward_is_used():
    sp_ff = TrajectorySetpoint(velocity=(0.0, 0.0, 0.0), acceleration=(2.0, 0.0, 0.0), yaw=0.0)
    sp_no = TrajectorySetpoint(velocity=(0.0, 0.0, 0.0), yaw=0.0)
    q_ff, _, _ = _fly(sp_ff, 0.5)
    q_no, _, _ = _fly(sp_no, 0.5)
    assert q_ff.state.v[0] > q_no.state.v[0] + 0.2


def test_tilt_limit_holds_for_a_huge_acceleration_request():
    sp = TrajectorySetpoint(velocity=(0.0, 0.0, 0.0), acceleration=(50.0, 0.0, 0.0), yaw=0.0)
    quad, _, cascade = _fly(sp, 1.0)
    q_sp = np.array(cascade.last_attitude_sp.q)
    tilt = math.acos(quat_to_dcm(q_sp)[2, 2])
    assert tilt <= PX4Gains().MPC_TILTMAX_AIR + 1e-6


def test_attitude_setpoint_tilt_is_tracked_fast_and_yaw_slowly():
    # PX4 tracks tilt first (reduced attitude); with PX4's default yaw gains on this vehicle (yaw authority
    # 2 k_yaw T_max = 0.26 N m, about a third of an Iris) the yaw loop has zeta ~ 0.3: it oscillates about
    # the target and settles over ~10 s. That is the faithful baseline, not a bug to tune away here.
    yaw = math.radians(30)
    q_des = bodyz_to_attitude(np.array([math.sin(0.1), 0.0, math.cos(0.1)]), yaw)
    quad, _, _ = _fly(AttitudeSetpoint(q=tuple(q_des), thrust=0.46), 1.0)
    tilt = math.acos(quat_to_dcm(quad.state.q)[2, 2])
    assert abs(tilt - 0.1) < 0.005
    quad, _, _ = _fly(AttitudeSetpoint(q=tuple(q_des), thrust=0.46), 12.0)
    assert abs(yaw_of(quad.state.q) - yaw) < math.radians(6)


def test_rate_setpoint_is_tracked():
    quad, _, _ = _fly(RatesSetpoint(rates=(0.0, 0.0, 0.5), thrust=0.46), 1.5)
    assert abs(quad.state.w[2] - 0.5) < 0.05


def test_actuator_setpoint_bypasses_the_loops():
    mixer = Mixer(SimConfig().vehicle)
    cascade = PX4Cascade(PX4Gains(), mixer, 0.46)
    quad = Quadrotor(SimConfig(), start=(0.0, 0.0, -5.0), on_ground=False)
    cmd = cascade.update(quad.state, ActuatorSetpoint(torque=(0.1, 0.0, 0.0), thrust=0.5), quad.dt)
    assert np.allclose(cmd, mixer.from_normalized((0.1, 0.0, 0.0), 0.5))


def test_nan_position_axis_is_not_controlled():
    # z free (NaN position, no velocity): only thrust from the velocity loop on z with a NaN setpoint -> none;
    # the vehicle keeps its x/y and the command stays finite.
    quad, trace, _ = _fly(TrajectorySetpoint(position=(1.0, 0.0, math.nan), velocity=(math.nan, math.nan, 0.0)), 3.0)
    assert np.all(np.isfinite(trace))
    assert abs(trace[-1, 0] - 1.0) < 0.2


@settings(max_examples=30, deadline=None)
@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.floats(-1e6, 1e6))
def test_any_finite_position_setpoint_gives_rotor_commands_in_range(x, y, z):
    veh = SimConfig().vehicle
    cascade = PX4Cascade(PX4Gains(), Mixer(veh), 0.46)
    cascade.landed = False
    quad = Quadrotor(SimConfig(), start=(0.0, 0.0, -5.0), on_ground=False)
    for _ in range(20):
        cmd = cascade.update(quad.state, TrajectorySetpoint(position=(x, y, z)), quad.dt)
        assert np.all(np.isfinite(cmd)) and np.all(cmd >= 0) and np.all(cmd <= veh.rotor_thrust_max + 1e-9)
        quad.step(cmd)
