"""One physics step of the quadrotor as a pure function on plain floats.

State S is a 17-tuple: p (3, NED m), v (3, NED m/s), q (4, w x y z body->world), w (3, body FRD rad/s) and the
four actual rotor thrusts T (N, PX4 order). Scalars on purpose: at 1 kHz the step must cost a few
microseconds, and numpy's per-call overhead on 3-vectors is larger than the arithmetic.

Integrator (why this one): rotor commands are held constant over the step (ZOH), so the first-order motor lag
dT/dt = (T_cmd - T) / tau is integrated exactly (exponential decay), and the forces use the exact mean thrust
over the step. The body rates use Heun's method (second order; only the small gyroscopic term w x Jw is not
exact). The attitude is advanced by the exact quaternion exponential of the mean body rate, so it stays a unit
quaternion and is second order. Translation uses the trapezoidal rule (Crank-Nicolson) with the thrust
direction averaged over the step and the linear drag taken implicitly: exact for constant acceleration,
second order otherwise, and unconditionally stable in the drag. The whole step is therefore second order
(checked against an RK4 reference in tests/test_physics_integrator.py) at about one RK4 stage of cost. With
the fastest time constant of the plant being the 30 ms motor lag (done exactly) and attitude dynamics around
50-100 ms, a 1 ms step leaves global errors of micrometres over a flight.

Forces: gravity +z (NED); thrust -sum(T) along body z; linear drag -drag_coeff (v - v_wind) (world frame, the
isotropic lumped form of rotor drag); external push force (world) and torque (body); rotor torques from the
quad-X geometry of spgc_drone.geometry (shared with the controller), yaw torque k_yaw T_i per rotor.

Every equation here is plain arithmetic plus the primitives of ``ops``: on floats (SCALAR, the default) for
the single plant, on (N,) arrays (ARRAY) for sim.physics.batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from spgc_drone.geometry import (
    SCALAR,
    Elementwise,
    lever,
    quadx_wrench,
    quat_from_yaw,
    quat_mul,
    quat_normalise,
    yaw_of,
)

State = tuple[float, ...]  # 17 floats, see module docstring


@dataclass(frozen=True)
class BodyConstants:
    """Everything the step needs that does not change during a run (except the mass, passed per step)."""

    dt: float
    gravity: float
    Jx: float
    Jy: float
    Jz: float
    lever: float  # arm_length / sqrt(2)
    k_yaw: float  # yaw torque per N of thrust
    drag: float  # N per m/s of air-relative speed
    decay: float  # exp(-dt / tau): the motor lag over one step
    mean_weight: float  # (tau / dt) (1 - decay): weight of the old thrust in the step's mean thrust

    @staticmethod
    def make(dt: float, gravity: float, inertia: tuple[float, float, float], arm_length: float,
             k_yaw: float, drag: float, motor_tau: float) -> BodyConstants:
        if dt <= 0.0:
            raise ValueError(f"physics step dt must be > 0, got {dt}")
        if min(inertia) <= 0.0:
            raise ValueError(f"inertia must be > 0 on every axis, got {inertia}")
        if motor_tau < 0.0:
            raise ValueError(f"motor_tau must be >= 0, got {motor_tau}")
        if motor_tau == 0.0:
            decay, mean_weight = 0.0, 0.0
        else:
            decay = math.exp(-dt / motor_tau)
            mean_weight = motor_tau / dt * (1.0 - decay)
        return BodyConstants(dt, gravity, *inertia, lever(arm_length), k_yaw, drag, decay, mean_weight)


def step(s: State, c1: float, c2: float, c3: float, c4: float, mass: float, c: BodyConstants,
         wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
         push: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
         ops: Elementwise = SCALAR) -> State:
    """Advance S by c.dt with actual-thrust targets c1..c4 (N, already saturated) held over the step.

    ``wind`` is the wind velocity (NED) over the step, ``push`` the external (force world, torque body).
    Free flight only; ground contact is resolved by the caller. With ``ops`` = ARRAY every argument but c.dt
    may be an (N,) array (sim.physics.batch steps N vehicles with these same lines).
    """
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, t1, t2, t3, t4 = s
    dt = c.dt
    dec = c.decay
    mw = c.mean_weight
    # Exact first-order lag under ZOH: end-of-step thrust and mean thrust over the step.
    m1 = c1 + (t1 - c1) * mw
    m2 = c2 + (t2 - c2) * mw
    m3 = c3 + (t3 - c3) * mw
    m4 = c4 + (t4 - c4) * mw
    t1 = c1 + (t1 - c1) * dec
    t2 = c2 + (t2 - c2) * dec
    t3 = c3 + (t3 - c3) * dec
    t4 = c4 + (t4 - c4) * dec
    fx, fy, fz, mx, my, mz = push
    tr, tp, ty, thrust = quadx_wrench(c.lever, c.k_yaw, m1, m2, m3, m4)
    tr, tp, ty = tr + mx, tp + my, ty + mz
    nwx, nwy, nwz = _body_rates(wx, wy, wz, tr, tp, ty, c)
    h = 0.5 * dt

    # Attitude: q <- q (x) exp(mean rate * dt / 2).
    ox, oy, oz = 0.5 * (wx + nwx), 0.5 * (wy + nwy), 0.5 * (wz + nwz)
    rate = ops.sqrt(ox * ox + oy * oy + oz * oz)
    half = 0.5 * rate * dt
    big = half > 1e-6  # else the series of sin(half)/rate: avoids 0/0; error below 1e-20
    if ops.all(big):
        dw, sk = ops.cos(half), ops.sin(half) / rate
    else:
        dw = ops.where(big, ops.cos(half), 1.0 - 0.5 * half * half)
        sk = ops.where(big, ops.sin(half) / ops.where(big, rate, 1.0), h * (1.0 - half * half / 6.0))
    # The normalisation removes rounding drift only.
    nqw, nqx, nqy, nqz = quat_normalise(quat_mul((qw, qx, qy, qz), (dw, sk * ox, sk * oy, sk * oz)), ops)

    # Translation: trapezoid, thrust direction (third column of R) averaged over the step, drag implicit.
    b3x = (qx * qz + qw * qy) + (nqx * nqz + nqw * nqy)
    b3y = (qy * qz - qw * qx) + (nqy * nqz - nqw * nqx)
    b3z = 1.0 - (qx * qx + qy * qy) - (nqx * nqx + nqy * nqy)
    inv_m = 1.0 / mass
    kd = c.drag * inv_m
    ft = thrust * inv_m
    wvx, wvy, wvz = wind
    ex = fx * inv_m - ft * b3x + kd * wvx
    ey = fy * inv_m - ft * b3y + kd * wvy
    ez = fz * inv_m - ft * b3z + kd * wvz + c.gravity
    den = 1.0 / (1.0 + kd * h)
    nvx = (vx + dt * (ex - kd * 0.5 * vx)) * den
    nvy = (vy + dt * (ey - kd * 0.5 * vy)) * den
    nvz = (vz + dt * (ez - kd * 0.5 * vz)) * den
    return (
        px + h * (vx + nvx), py + h * (vy + nvy), pz + h * (vz + nvz),
        nvx, nvy, nvz, nqw, nqx, nqy, nqz, nwx, nwy, nwz, t1, t2, t3, t4,
    )


def _body_rates(wx, wy, wz, tr, tp, ty, c: BodyConstants) -> tuple:
    """Body rates after one step, Heun: J w_dot = tau - w x J w."""
    dt = c.dt
    jx, jy, jz = c.Jx, c.Jy, c.Jz
    kx, ky, kz = (jz - jy) / jx, (jx - jz) / jy, (jy - jx) / jz
    ax1 = tr / jx - kx * wy * wz
    ay1 = tp / jy - ky * wz * wx
    az1 = ty / jz - kz * wx * wy
    px_, py_, pz_ = wx + dt * ax1, wy + dt * ay1, wz + dt * az1
    ax2 = tr / jx - kx * py_ * pz_
    ay2 = tp / jy - ky * pz_ * px_
    az2 = ty / jz - kz * px_ * py_
    h = 0.5 * dt
    return wx + h * (ax1 + ax2), wy + h * (ay1 + ay2), wz + h * (az1 + az2)


def acceleration(s: State, mass: float, c: BodyConstants,
                 wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 push: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                 ) -> tuple[float, float, float]:
    """World acceleration (NED m/s^2) of a free-flying vehicle in state S: what an ideal IMU integrates."""
    _, _, _, vx, vy, vz, qw, qx, qy, qz, _, _, _, t1, t2, t3, t4 = s
    inv_m = 1.0 / mass
    ft = (t1 + t2 + t3 + t4) * inv_m
    kd = c.drag * inv_m
    wvx, wvy, wvz = wind
    return (
        push[0] * inv_m - ft * 2.0 * (qx * qz + qw * qy) - kd * (vx - wvx),
        push[1] * inv_m - ft * 2.0 * (qy * qz - qw * qx) - kd * (vy - wvy),
        push[2] * inv_m - ft * (1.0 - 2.0 * (qx * qx + qy * qy)) - kd * (vz - wvz) + c.gravity,
    )


def level(qw: float, qx: float, qy: float, qz: float, ops: Elementwise = SCALAR) -> tuple[float, float, float, float]:
    """The level attitude (roll = pitch = 0) with the same yaw (ZYX) as q."""
    return quat_from_yaw(yaw_of((qw, qx, qy, qz), ops), ops)
