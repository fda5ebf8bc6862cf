"""What the vehicle's sensors report: IMU (specific force, gyro), position, velocity, attitude, rotor speeds.

Noise is white Gaussian with the 1-sigma values of sim.params.SensorNoise plus constant biases (accel, gyro).
One draw of 16 standard normals per sample from a numpy Generator seeded with SimConfig.seed, always drawn
(even when every sigma is zero) so that the stream, and hence a run, depends only on the seed and the number of
samples. The draws are made in blocks of _BLOCK samples for speed; numpy's Generator yields the same numbers
in blocks as one sample at a time, so this is invisible (tests/test_physics_sensors.py checks it). Attitude is reported without noise (it stands for a converged estimator's output); rotor speeds stand
for ESC rpm feedback, omega_i = sqrt(T_i / thrust_coeff), with their own noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.params import SensorNoise

_BLOCK = 1024
# Channel layout of one sample: p (3), v (3), q (4, never noisy), gyro (3), accel (3), rotor speeds (4).
_NOISY = [0, 1, 2, 3, 4, 5, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]


@dataclass
class Measurement:
    """Sensor readings at time t (seconds of sim time); frames as in the contracts (NED world, FRD body)."""

    t: float
    p: np.ndarray  # (3,) NED m
    v: np.ndarray  # (3,) NED m/s
    q: np.ndarray  # (4,) w x y z body->world
    gyro: np.ndarray  # (3,) body FRD rad/s
    accel: np.ndarray  # (3,) specific force R^T (a - g_ned), body FRD m/s^2
    rotor_speed: np.ndarray  # (4,) rad/s, PX4 order


class Sensors:
    """Turns true kinematics into a Measurement, adding the configured noise and biases."""

    def __init__(self, noise: SensorNoise, seed: int, thrust_coeff: float) -> None:
        for name in ("accel", "gyro", "position", "velocity", "rotor_speed"):
            if getattr(noise, name) < 0.0:
                raise ValueError(f"SensorNoise.{name} is a standard deviation and must be >= 0, "
                                 f"got {getattr(noise, name)}")
        if thrust_coeff <= 0.0:
            raise ValueError(f"QuadParams.thrust_coeff must be > 0, got {thrust_coeff}")
        self.noise = noise
        self.rng = np.random.default_rng(seed)
        self._inv_kt = 1.0 / thrust_coeff
        # sigma and bias per noisy channel, in the order of the 16 draws: p, v, gyro, accel, rotor speeds.
        n = noise
        self._sigma = np.array([n.position] * 3 + [n.velocity] * 3 + [n.gyro] * 3 + [n.accel] * 3
                               + [n.rotor_speed] * 4)
        self._bias = np.array([0.0] * 6 + list(n.gyro_bias) + list(n.accel_bias) + [0.0] * 4)
        self._errors = np.zeros((0, 20))
        self._row = 0

    def _next_error(self) -> np.ndarray:
        """Bias plus noise (20,) for the next sample; q's channels are zero."""
        if self._row >= len(self._errors):
            self._errors = np.zeros((_BLOCK, 20))
            self._errors[:, _NOISY] = self._bias + self._sigma * self.rng.standard_normal((_BLOCK, 16))
            self._row = 0
        e = self._errors[self._row]
        self._row += 1
        return e

    def measure(self, t: float, p: tuple[float, float, float], v: tuple[float, float, float],
                q: tuple[float, float, float, float], w: tuple[float, float, float],
                a: tuple[float, float, float], gravity: float,
                rotor_thrust: tuple[float, float, float, float]) -> Measurement:
        """Readings for true position p, velocity v, attitude q, body rate w, world acceleration a, thrusts."""
        qw, qx, qy, qz = q
        # Specific force in world, then rotated to body with R^T.
        sx, sy, sz = a[0], a[1], a[2] - gravity
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        inv_kt = self._inv_kt
        y = np.array([
            p[0], p[1], p[2], v[0], v[1], v[2], q[0], q[1], q[2], q[3], w[0], w[1], w[2],
            r00 * sx + r10 * sy + r20 * sz, r01 * sx + r11 * sy + r21 * sz, r02 * sx + r12 * sy + r22 * sz,
            math.sqrt(max(0.0, rotor_thrust[0]) * inv_kt), math.sqrt(max(0.0, rotor_thrust[1]) * inv_kt),
            math.sqrt(max(0.0, rotor_thrust[2]) * inv_kt), math.sqrt(max(0.0, rotor_thrust[3]) * inv_kt),
        ])
        y += self._next_error()
        return Measurement(t=t, p=y[0:3], v=y[3:6], q=y[6:10], gyro=y[10:13], accel=y[13:16],
                           rotor_speed=y[16:20])
