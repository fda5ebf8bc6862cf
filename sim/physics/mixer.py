"""Quad-X control allocation (PX4 motor ordering).

Rotor positions in body FRD at 45 degrees with lever a = arm_length / sqrt(2):
motor 1 front-right (+a, +a) CCW, motor 2 rear-left (-a, -a) CCW, motor 3 front-left (+a, -a) CW,
motor 4 rear-right (-a, +a) CW. Each thrust T_i acts along -z_body, so

    roll  = sum(-y_i T_i) = a (-T1 + T2 + T3 - T4)
    pitch = sum( x_i T_i) = a ( T1 - T2 + T3 - T4)
    yaw   = k_yaw (T1 + T2 - T3 - T4)        (CCW props push the body clockwise seen from above: +yaw in FRD)
    thrust = T1 + T2 + T3 + T4

The four sign rows are mutually orthogonal with norm^2 = 4, so the inverse is the transpose over 4; the mixer
is written out in scalars because it runs every physics step (numpy on 4-vectors costs more than the math).
Normalisation (MAVLink SET_ACTUATOR_CONTROL_TARGET): roll/pitch 1.0 = 2 a T_max, yaw 1.0 = 2 k_yaw T_max,
thrust 1.0 = 4 T_max.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from sim.params import QuadParams

# Sign of each rotor's contribution, PX4 order (motor 1..4).
ROLL_SIGN = (-1.0, 1.0, 1.0, -1.0)
PITCH_SIGN = (1.0, -1.0, 1.0, -1.0)
YAW_SIGN = (1.0, 1.0, -1.0, -1.0)


def wrench_scalar(a: float, k_yaw: float, t1: float, t2: float, t3: float, t4: float) -> tuple[float, ...]:
    """(roll, pitch, yaw torque N m, collective thrust N) of four rotor thrusts; the hot-path form."""
    return (
        a * (-t1 + t2 + t3 - t4),
        a * (t1 - t2 + t3 - t4),
        k_yaw * (t1 + t2 - t3 - t4),
        t1 + t2 + t3 + t4,
    )


class Mixer:
    """Allocation between body torque plus collective thrust and the four rotor thrusts of a quad X.

    Saturation priority: collective thrust and roll/pitch are kept; yaw is scaled down
    (dropped first, as far as needed) so that every rotor stays in [0, T_max]; if roll/pitch and thrust alone
    already leave [0, T_max], yaw is dropped entirely and each rotor is clipped.
    """

    def __init__(self, params: QuadParams) -> None:
        if params.arm_length <= 0.0 or params.rotor_thrust_max <= 0.0 or params.yaw_torque_per_thrust <= 0.0:
            raise ValueError(
                "Mixer: arm_length, rotor_thrust_max and yaw_torque_per_thrust must be > 0, got "
                f"{params.arm_length}, {params.rotor_thrust_max}, {params.yaw_torque_per_thrust}"
            )
        self.lever = params.arm_length / math.sqrt(2.0)
        self.k_yaw = params.yaw_torque_per_thrust
        self.thrust_max = params.rotor_thrust_max
        # Full-scale values of the normalised inputs.
        self.roll_pitch_scale = 2.0 * self.lever * self.thrust_max
        self.yaw_scale = 2.0 * self.k_yaw * self.thrust_max
        self.thrust_scale = 4.0 * self.thrust_max

    def from_normalized(self, torque_norm: ArrayLike, thrust_norm: float) -> np.ndarray:
        """Rotor thrusts (4,) N from normalised torque in [-1, 1]^3 and thrust in [0, 1] (clipped to them)."""
        r, p, y = _three(torque_norm)
        r = min(1.0, max(-1.0, r)) * self.roll_pitch_scale
        p = min(1.0, max(-1.0, p)) * self.roll_pitch_scale
        y = min(1.0, max(-1.0, y)) * self.yaw_scale
        f = min(1.0, max(0.0, float(thrust_norm))) * self.thrust_scale
        return np.array(self.from_wrench_scalar(r, p, y, f))

    def to_normalized(self, torque: ArrayLike, thrust: float) -> tuple[np.ndarray, float]:
        """Inverse of the normalisation (no clipping): (torque_norm (3,), thrust_norm)."""
        r, p, y = _three(torque)
        return (
            np.array([r / self.roll_pitch_scale, p / self.roll_pitch_scale, y / self.yaw_scale]),
            float(thrust) / self.thrust_scale,
        )

    def from_wrench(self, torque: ArrayLike, thrust: float) -> np.ndarray:
        """Rotor thrusts (4,) N for body torque (3,) N m and collective thrust N (saturation: see class)."""
        return np.array(self.from_wrench_scalar(*_three(torque), float(thrust)))

    def from_wrench_scalar(self, roll: float, pitch: float, yaw: float, thrust: float) -> tuple[float, ...]:
        """The allocation on plain floats (returns a 4-tuple); what from_wrench and the simulator use."""
        t_max = self.thrust_max
        base = 0.25 * thrust
        cr = 0.25 * roll / self.lever
        cp = 0.25 * pitch / self.lever
        cy = 0.25 * yaw / self.k_yaw
        # Roll/pitch/thrust part per rotor (signs: ROLL_SIGN, PITCH_SIGN), then yaw with YAW_SIGN (+ + - -).
        r1 = base - cr + cp
        r2 = base + cr - cp
        r3 = base + cr + cp
        r4 = base - cr - cp
        if (r1 < 0.0 or r2 < 0.0 or r3 < 0.0 or r4 < 0.0
                or r1 > t_max or r2 > t_max or r3 > t_max or r4 > t_max):
            return _clip(r1, t_max), _clip(r2, t_max), _clip(r3, t_max), _clip(r4, t_max)
        # Largest s in [0, 1] keeping every rotor in [0, t_max]: rotors 1, 2 get +s cy, rotors 3, 4 -s cy.
        y = cy
        if cy > 0.0:
            y = min(cy, t_max - r1, t_max - r2, r3, r4)
        elif cy < 0.0:
            y = max(cy, -r1, -r2, r3 - t_max, r4 - t_max)
        # The final clip only removes rounding at the bounds.
        return _clip(r1 + y, t_max), _clip(r2 + y, t_max), _clip(r3 - y, t_max), _clip(r4 - y, t_max)

    def wrench(self, rotor_thrust: ArrayLike) -> tuple[np.ndarray, float]:
        """(torque (3,) N m, collective thrust N) produced by rotor thrusts (4,) N."""
        t1, t2, t3, t4 = _four(rotor_thrust)
        r, p, y, f = wrench_scalar(self.lever, self.k_yaw, t1, t2, t3, t4)
        return np.array([r, p, y]), f


def _clip(x: float, hi: float) -> float:
    return 0.0 if x < 0.0 else (hi if x > hi else x)


def _three(x: ArrayLike) -> tuple[float, float, float]:
    v = x.tolist() if isinstance(x, np.ndarray) else x  # type: ignore[union-attr]
    if len(v) != 3:  # type: ignore[arg-type]
        raise ValueError(f"expected a 3-vector (roll, pitch, yaw), got {len(v)} values: {v!r}")
    return float(v[0]), float(v[1]), float(v[2])  # type: ignore[index]


def _four(x: ArrayLike | Sequence[float]) -> tuple[float, float, float, float]:
    v = x.tolist() if isinstance(x, np.ndarray) else list(x)  # type: ignore[union-attr]
    if len(v) != 4:
        raise ValueError(f"expected 4 rotor values (PX4 order), got {len(v)}: {v!r}")
    return float(v[0]), float(v[1]), float(v[2]), float(v[3])
