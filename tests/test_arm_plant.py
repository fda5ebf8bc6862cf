"""The planar arm plant: eq. (14) against an independent Lagrangian check, tip kinematics by finite diffs."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.arm.dynamics import (
    ArmModel,
    bias_torque,
    input_matrix,
    joint_acceleration,
    mass_matrix,
    tip_jacobian,
    tool_tip,
)
from sim.arm.params import HORIZONTAL_3DOF_Q0, ArmParams, ArmPlantConfig, ToolParams, TorquePush, preset
from sim.arm.plant import ArmPlant, ArmState, rk4_step

angles = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)


def _bodies(params: ArmParams, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre-of-mass positions, link angles and masses, written out link by link (independent of A, W)."""
    theta = np.cumsum(q)
    pts, joint = [], np.zeros(2)
    for i in range(params.n):
        d = np.array([np.cos(theta[i]), np.sin(theta[i])])
        pts.append(joint + params.com[i] * d)
        joint = joint + params.lengths[i] * d
    pts.append(joint)
    masses = np.array([*params.masses, params.payload_mass])
    return np.array(pts), np.append(theta, theta[-1]), masses


def _energy(params: ArmParams, q: np.ndarray, qd: np.ndarray, h: float = 1e-6) -> float:
    p1, th1, m = _bodies(params, q + h * qd)
    p0, th0, _ = _bodies(params, q - h * qd)
    v = (p1 - p0) / (2 * h)
    w = (th1 - th0) / (2 * h)
    inertia = np.array([*params.inertia, 0.0])
    pc, _, _ = _bodies(params, q)
    return float(0.5 * np.sum(m * np.sum(v * v, axis=1)) + 0.5 * np.sum(inertia * w * w)
                 + params.gravity * np.sum(m * pc[:, 1]))


ROD3 = ArmParams((0.35, 0.35, 0.30), (1.0, 0.8, 0.5), (0.15, 0.2, 0.1), (0.01, 0.008, 0.004),
                 (0.0, 0.0, 0.0), gravity=9.81, payload_mass=0.48)


@settings(max_examples=40, deadline=None)
@given(angles, angles)
def test_mass_matrix_matches_kinetic_energy_and_is_positive_definite(q, qd):
    q, qd = np.array(q), np.array(qd)
    model = ArmModel.build(ROD3)
    M = mass_matrix(model, q)
    assert np.allclose(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    noG = ArmParams(ROD3.lengths, ROD3.masses, ROD3.com, ROD3.inertia, ROD3.friction, 0.0, ROD3.payload_mass)
    assert np.isclose(0.5 * qd @ M @ qd, _energy(noG, q, qd), rtol=1e-6, atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(angles)
def test_gravity_torque_is_gradient_of_potential(q):
    q = np.array(q)
    model = ArmModel.build(ROD3)
    G = bias_torque(model, q, np.zeros(3))
    h = 1e-6
    grad = [(_energy(ROD3, q + h * e, np.zeros(3)) - _energy(ROD3, q - h * e, np.zeros(3))) / (2 * h)
            for e in np.eye(3)]
    assert np.allclose(G, grad, atol=1e-5)


def test_rk4_conserves_energy_without_friction():
    model = ArmModel.build(ROD3)
    s = ArmState(0.0, np.array([0.3, -0.5, 1.0]), np.array([1.0, -2.0, 0.5]))
    e0 = _energy(ROD3, s.q, s.qd)
    for _ in range(2000):
        s = rk4_step(model, s, np.zeros(3), 1e-3, 2)
    assert abs(_energy(ROD3, s.q, s.qd) - e0) < 1e-6 * max(1.0, abs(e0))


def test_coriolis_from_lagrange_equations_by_finite_differences():
    # d/dt(dT/dqd) - dT/dq = M qdd + C qd: check C qd against the Lagrangian with qdd = 0.
    params = ArmParams(ROD3.lengths, ROD3.masses, ROD3.com, ROD3.inertia, ROD3.friction, 0.0, 0.3)
    model = ArmModel.build(params)
    q, qd = np.array([0.4, -0.7, 1.1]), np.array([0.9, -1.3, 0.6])
    h = 1e-5
    dM_dt = (mass_matrix(model, q + h * qd) - mass_matrix(model, q - h * qd)) / (2 * h)
    dM_dq = [(mass_matrix(model, q + h * e) - mass_matrix(model, q - h * e)) / (2 * h) for e in np.eye(3)]
    dT_dq = np.array([0.5 * qd @ dM @ qd for dM in dM_dq])
    assert np.allclose(bias_torque(model, q, qd), dM_dt @ qd - dT_dq, atol=1e-6)


def test_tool_tip_derivatives_match_finite_differences_with_drift():
    model = ArmModel.build(preset("vertical_2dof_115"))
    tool = ToolParams(0.4, np.pi / 4, -0.002, -0.002)
    q, qd, qdd = np.array([0.3, 0.8]), np.array([0.5, -0.4]), np.array([1.5, -2.0])
    t, h = 3.0, 1e-5

    def at(dt: float):
        return tool_tip(model, tool, t + dt, q + qd * dt + 0.5 * qdd * dt**2, qd + qdd * dt, qdd)

    k = at(0.0)
    assert np.allclose(k.v, (at(h).p - at(-h).p) / (2 * h), atol=1e-7)
    assert np.allclose(k.a, (at(h).v - at(-h).v) / (2 * h), atol=1e-6)
    J = tip_jacobian(model, tool, t, q)
    def tip(qq):
        return tool_tip(model, tool, t, qq, qd).p

    Jfd = np.column_stack([(tip(q + h * e) - tip(q - h * e)) / (2 * h) for e in np.eye(2)])
    assert np.allclose(J, Jfd, atol=1e-7)


def test_input_matrix_is_the_torque_to_tip_acceleration_map():
    model = ArmModel.build(preset("horizontal_3dof", 0.96))
    tool = ToolParams()
    q, qd = np.array(HORIZONTAL_3DOF_Q0), np.array([0.1, -0.2, 0.3])
    g = input_matrix(model, tool, 0.0, q)
    dtau = np.array([0.3, -0.1, 0.2])
    a0 = tool_tip(model, tool, 0.0, q, qd, joint_acceleration(model, q, qd, np.zeros(3))).a
    a1 = tool_tip(model, tool, 0.0, q, qd, joint_acceleration(model, q, qd, dtau)).a
    assert np.allclose(a1 - a0, g @ dtau, atol=1e-10)


def test_presets_reach_the_stated_start_points():
    plant = ArmPlant(ArmPlantConfig(preset("horizontal_3dof"), q0=HORIZONTAL_3DOF_Q0))
    assert np.allclose(plant.link_points()[-1], (0.88, 0.0), atol=1e-3)
    J = tip_jacobian(plant.model, ToolParams(), 0.0, plant.state.q)
    assert np.linalg.cond(J) < 10.0  # bent, not the stretched singular pose
    tool = ToolParams(0.2, np.pi / 6, -0.002, -0.002)
    plant2 = ArmPlant(ArmPlantConfig(preset("vertical_2dof_115"), tool=tool, q0=(0.0, 0.0)))
    assert np.allclose(plant2.link_points()[-1], (2.3 + 0.2 * np.cos(np.pi / 6), 0.1), atol=1e-9)


def test_push_acts_only_inside_its_window_and_arm_falls_under_gravity():
    cfg = ArmPlantConfig(preset("vertical_2dof_115"), q0=(0.0, 0.0),
                         pushes=(TorquePush(0.0, 0.005, (5.0, 0.0)),))
    plant = ArmPlant(cfg)
    free = ArmPlant(ArmPlantConfig(preset("vertical_2dof_115"), q0=(0.0, 0.0)))
    for _ in range(10):
        plant.step(np.zeros(2))
        free.step(np.zeros(2))
    assert free.state.q[0] < 0.0  # falls: gravity along -y
    assert plant.state.q[0] > free.state.q[0] + 1e-6
    for _ in range(30):
        plant.step(np.zeros(2))
        free.step(np.zeros(2))
    # after the window both accelerate alike: the gap in joint rate stays what the push left
    gap = plant.state.qd[0] - free.state.qd[0]
    for _ in range(5):
        plant.step(np.zeros(2))
        free.step(np.zeros(2))
    assert np.isclose(plant.state.qd[0] - free.state.qd[0], gap, rtol=0.05)
