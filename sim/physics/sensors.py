"""What the vehicle's sensors report: IMU (specific force, gyro), position, velocity, attitude, rotor speeds.

Noise is white Gaussian with the 1-sigma values of sim.params.SensorNoise plus constant biases (accel, gyro).
One draw of 16 standard normals per sample from a numpy Generator seeded with SimConfig.seed, always
drawn (even when every sigma is zero) so that the stream, and hence a run, depends only on the seed and the
number of samples. The draws are made in blocks of BLOCK samples for speed; numpy's Generator yields the
same numbers in blocks as one sample at a time, so this is invisible (tests/test_physics_sensors.py checks
it). Attitude is reported without noise (it stands for a converged estimator's output); rotor speeds stand
for ESC rpm feedback, omega_i = sqrt(T_i / thrust_coeff), with their own noise.
"""

from __future__ import annotations

from operator import add

import numpy as np

from sim.params import SensorNoise
from spgc_drone.geometry import SCALAR, Elementwise, quat_rotate_inverse

BLOCK = 1024
"""Samples of noise drawn at once (Sensors.next_block)."""
# Channel layout of one sample: p (3), v (3), q (4, never noisy), gyro (3), accel (3), rotor speeds (4).
_NOISY = [0, 1, 2, 3, 4, 5, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]


_CHANNELS = ((0, 3), (3, 6), (6, 10), (10, 13), (13, 16), (16, 20))  # p, v, q, gyro, accel, rotor speeds


def _channel(i: int, doc: str) -> property:
    return property(lambda m: m._array(i), lambda m, value: m._replace(i, value), doc=doc)


class Measurement:
    """Sensor readings at time t (seconds of sim time); frames as everywhere here (NED world, FRD body).

    Made by the sensors from 20 plain floats (``floats``); each array is built from them on its first read, so a
    step that only encodes the floats (the simulator's telemetry) builds none. Replacing an array (as
    sim.autopilot.failure does) drops ``floats``: they would be stale.
    """

    __slots__ = ("_arrays", "floats", "t")

    def __init__(self, t: float, p: np.ndarray, v: np.ndarray, q: np.ndarray, gyro: np.ndarray,
                 accel: np.ndarray, rotor_speed: np.ndarray) -> None:
        self.t = t
        self._arrays: list[np.ndarray | None] = [p, v, q, gyro, accel, rotor_speed]
        # The 20 channels as plain floats (p, v, q, gyro, accel, rotor speeds) while no array has been replaced:
        # what a per-step encoder reads. Read-only: the arrays not yet built are made from them.
        self.floats: list[float] | None = None

    @classmethod
    def of_floats(cls, t: float, floats: list[float]) -> Measurement:
        """The readings of 20 floats in the channel order of ``sim.physics.sensors.readings``."""
        m = cls.__new__(cls)
        m.t = t
        m._arrays = [None] * 6
        m.floats = floats
        return m

    p = _channel(0, "(3,) NED m")
    v = _channel(1, "(3,) NED m/s")
    q = _channel(2, "(4,) w x y z body->world")
    gyro = _channel(3, "(3,) body FRD rad/s")
    accel = _channel(4, "(3,) specific force R^T (a - g_ned), body FRD m/s^2")
    rotor_speed = _channel(5, "(4,) rad/s, PX4 order")

    def _array(self, i: int) -> np.ndarray:
        a = self._arrays[i]
        if a is None:
            lo, hi = _CHANNELS[i]
            a = self._arrays[i] = np.array(self.floats[lo:hi])  # type: ignore[index]
        return a

    def _replace(self, i: int, value: np.ndarray) -> None:
        for k in range(6):  # every channel from the floats first: they go now
            self._array(k)
        self._arrays[i] = value
        self.floats = None

    def __repr__(self) -> str:
        return (f"Measurement(t={self.t!r}, p={self.p!r}, v={self.v!r}, q={self.q!r}, gyro={self.gyro!r}, "
                f"accel={self.accel!r}, rotor_speed={self.rotor_speed!r})")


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
        # position_bias / velocity_bias are honoured when SensorNoise has them (optional fields).
        p_bias = tuple(getattr(n, "position_bias", (0.0, 0.0, 0.0)))
        v_bias = tuple(getattr(n, "velocity_bias", (0.0, 0.0, 0.0)))
        self._bias = np.array([*p_bias, *v_bias, *n.gyro_bias, *n.accel_bias, 0.0, 0.0, 0.0, 0.0], float)
        self._rows: list[list[float]] = []  # this block's rows of bias plus noise, as floats
        self._row = BLOCK

    def next_block(self) -> np.ndarray:
        """Bias plus noise for the next BLOCK samples, (BLOCK, 20) in the channel order of ``readings`` (q's
        channels zero); what ``measure`` adds, one row per sample, and what a batch of plants draws per vehicle."""
        errors = np.zeros((BLOCK, 20))
        errors[:, _NOISY] = self._bias + self._sigma * self.rng.standard_normal((BLOCK, 16))
        return errors

    def measure(self, t: float, s: tuple[float, ...], a: tuple[float, float, float],
                gravity: float) -> Measurement:
        """Readings for the true state s (17-tuple of sim.physics.rigid_body) and world acceleration a."""
        return Measurement.of_floats(t, self.values(s, a, gravity))

    def values(self, s: tuple[float, ...], a: tuple[float, float, float], gravity: float) -> list[float]:
        """The 20 channels of ``measure`` as floats (p, v, q, gyro, accel, rotor speeds), one noise draw: the
        cheap form for a loop that wants floats (the same sums as the arrays of ``measure``)."""
        if self._row >= BLOCK:
            self._rows, self._row = self.next_block().tolist(), 0
        e = self._rows[self._row]
        self._row += 1
        return list(map(add, readings(s, a, gravity, self._inv_kt), e))


def readings(s, a, gravity, inv_kt, ops: Elementwise = SCALAR) -> tuple:
    """The 20 noise-free channels (p, v, q, gyro, specific force, rotor speeds) of the true state s (17-tuple
    of sim.physics.rigid_body) and world acceleration a; floats, or (N,) arrays with ops = ARRAY.

    Specific force: a - g in world, rotated to body by R^T (the rotation by q's conjugate, cheaper than building
    R); rotor speeds omega_i = sqrt(T_i / thrust_coeff).
    """
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, t1, t2, t3, t4 = s
    fbx, fby, fbz = quat_rotate_inverse((qw, qx, qy, qz), (a[0], a[1], a[2] - gravity))
    sqrt = ops.sqrt
    return (px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, fbx, fby, fbz,
            sqrt(t1 * inv_kt), sqrt(t2 * inv_kt), sqrt(t3 * inv_kt), sqrt(t4 * inv_kt))
