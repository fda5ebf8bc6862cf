"""A plain numpy RK4 of the same quadrotor ODE: the slow, obvious reference for tests and benchmarks.

Independent of sim.physics.rigid_body (matrices and np.cross instead of scalars, classical RK4 instead of the
exact-lag/Heun/trapezoid scheme), so agreement between the two checks both the equations and the integrator.
State x (17,): p, v, q (w x y z), w, rotor thrusts T; commands c (4,) are actual-thrust targets.
"""

from __future__ import annotations

import math

import numpy as np

from sim.params import QuadParams


def rotation(q: np.ndarray) -> np.ndarray:
    """Body-to-world rotation matrix of a unit quaternion (w, x, y, z)."""
    qw, qx, qy, qz = q
    return np.array([[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
                     [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
                     [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)]])


def rhs(x: np.ndarray, c: np.ndarray, params: QuadParams, wind: np.ndarray | None = None,
        mass: float | None = None) -> np.ndarray:
    """Time derivative of the state (17,) under rotor targets c (4,)."""
    m = params.mass if mass is None else mass
    wind = np.zeros(3) if wind is None else wind
    v, q, w, T = x[3:6], x[6:10], x[10:13], x[13:17]
    a = params.arm_length / math.sqrt(2)
    J = np.array(params.inertia)
    tau = np.array([a * (-T[0] + T[1] + T[2] - T[3]), a * (T[0] - T[1] + T[2] - T[3]),
                    params.yaw_torque_per_thrust * (T[0] + T[1] - T[2] - T[3])])
    vdot = (np.array([0, 0, params.gravity]) - T.sum() / m * rotation(q)[:, 2]
            - params.drag_coeff / m * (v - wind))
    qw, qx, qy, qz = q
    wx, wy, wz = w
    qdot = 0.5 * np.array([-qx * wx - qy * wy - qz * wz, qw * wx + qy * wz - qz * wy,
                           qw * wy - qx * wz + qz * wx, qw * wz + qx * wy - qy * wx])
    wdot = (tau - np.cross(w, J * w)) / J
    return np.concatenate([v, vdot, qdot, wdot, (c - T) / params.motor_tau])


def rk4_step(x: np.ndarray, c: np.ndarray, dt: float, params: QuadParams,
             wind: np.ndarray | None = None) -> np.ndarray:
    """One classical RK4 step of dt with c held; the quaternion is renormalised."""
    k1 = rhs(x, c, params, wind)
    k2 = rhs(x + 0.5 * dt * k1, c, params, wind)
    k3 = rhs(x + 0.5 * dt * k2, c, params, wind)
    k4 = rhs(x + dt * k3, c, params, wind)
    x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    x[6:10] /= np.linalg.norm(x[6:10])
    return x
