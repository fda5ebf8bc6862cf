"""Quad-X control allocation (PX4 motor ordering) with the yaw-first saturation priority.

The rotor layout, its sign rows and the normalisation of SET_ACTUATOR_CONTROL_TARGET are spgc_drone.geometry's
(shared with the controller). ``allocate`` and ``normalised_wrench`` are written once for floats (the
simulator's every physics step: numpy on 4-vectors costs more than the math) and for (N,) arrays
(sim.physics.batch.BatchMixer).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sim.params import QuadParams
from spgc_drone.geometry import (
    PITCH_SIGN,
    ROLL_SIGN,
    SCALAR,
    YAW_SIGN,
    Elementwise,
    lever,
    normalisation_scales,
    quadx_wrench,
    rotor_share,
)

__all__ = ["PITCH_SIGN", "ROLL_SIGN", "YAW_SIGN", "Mixer", "allocate", "normalised_wrench", "wrench_scalar"]


def wrench_scalar(a: float, k_yaw: float, t1: float, t2: float, t3: float, t4: float) -> tuple[float, ...]:
    """(roll, pitch, yaw torque N m, collective thrust N) of four rotor thrusts; the hot-path form."""
    return quadx_wrench(a, k_yaw, t1, t2, t3, t4)


def allocate(a: Any, k_yaw: Any, t_max: Any, roll: Any, pitch: Any, yaw: Any, thrust: Any,
             ops: Elementwise = SCALAR) -> tuple:
    """Rotor thrusts (T1, T2, T3, T4) for a body torque and collective thrust, saturation as Mixer describes."""
    r1, r2, r3, r4, cy = rotor_share(a, k_yaw, roll, pitch, yaw, thrust)
    out = ((r1 < 0.0) | (r2 < 0.0) | (r3 < 0.0) | (r4 < 0.0)
           | (r1 > t_max) | (r2 > t_max) | (r3 > t_max) | (r4 > t_max))
    # Largest s in [0, 1] keeping every rotor in [0, t_max]: rotors 1, 2 get +s cy, rotors 3, 4 -s cy.
    y_pos = ops.minimum(cy, t_max - r1, t_max - r2, r3, r4)
    y_neg = ops.maximum(cy, -r1, -r2, r3 - t_max, r4 - t_max)
    y = ops.where(cy > 0.0, y_pos, ops.where(cy < 0.0, y_neg, cy))
    if ops.any(out):
        y = ops.where(out, 0.0, y)
    # The final clip only removes rounding at the bounds (and clips each rotor when yaw is dropped).
    clip = ops.clip
    return clip(r1 + y, 0.0, t_max), clip(r2 + y, 0.0, t_max), clip(r3 - y, 0.0, t_max), clip(r4 - y, 0.0, t_max)


def normalised_wrench(scales: tuple, r: Any, p: Any, y: Any, f: Any, ops: Elementwise = SCALAR) -> tuple:
    """Body torque (N m) and thrust (N) of normalised roll, pitch, yaw in [-1, 1] and thrust in [0, 1] (clipped
    to them); ``scales`` as spgc_drone.geometry.normalisation_scales."""
    rp, ys, ts = scales
    clip = ops.clip
    return clip(r, -1.0, 1.0) * rp, clip(p, -1.0, 1.0) * rp, clip(y, -1.0, 1.0) * ys, clip(f, 0.0, 1.0) * ts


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
        self.lever = lever(params.arm_length)
        self.k_yaw = params.yaw_torque_per_thrust
        self.thrust_max = params.rotor_thrust_max
        # Full-scale values of the normalised inputs.
        self.scales = normalisation_scales(self.lever, self.k_yaw, self.thrust_max)
        self.roll_pitch_scale, self.yaw_scale, self.thrust_scale = self.scales

    def from_normalized(self, torque_norm: ArrayLike, thrust_norm: float) -> np.ndarray:
        """Rotor thrusts (4,) N from normalised torque in [-1, 1]^3 and thrust in [0, 1] (clipped to them)."""
        return np.array(self.from_normalized_scalar(*_three(torque_norm), float(thrust_norm)))

    def from_normalized_scalar(self, roll: float, pitch: float, yaw: float, thrust: float) -> tuple[float, ...]:
        """``from_normalized`` on plain floats (returns a 4-tuple): the simulator's step, which hands the
        thrusts to the plant as floats."""
        return allocate(self.lever, self.k_yaw, self.thrust_max,
                        *normalised_wrench(self.scales, roll, pitch, yaw, thrust))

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
        return allocate(self.lever, self.k_yaw, self.thrust_max, roll, pitch, yaw, thrust)

    def wrench(self, rotor_thrust: ArrayLike) -> tuple[np.ndarray, float]:
        """(torque (3,) N m, collective thrust N) produced by rotor thrusts (4,) N."""
        t1, t2, t3, t4 = _four(rotor_thrust)
        r, p, y, f = wrench_scalar(self.lever, self.k_yaw, t1, t2, t3, t4)
        return np.array([r, p, y]), f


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
