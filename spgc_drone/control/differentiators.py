"""Differentiators that give x_f, x_dot and x_ddot from a sampled signal (paper Remark 3).

Three documented choices, all with ``update(x, dt) -> (x_f, xdot, xddot)`` on numpy arrays:

- BackwardDifference: raw first and second backward differences. No lag beyond half a sample, but it
  amplifies noise by 1/dt and 1/dt^2: at 1 kHz a 0.1 mm position noise becomes ~0.14 m/s and ~280 m/s^2.
- LevantDifferentiator: Levant's robust exact differentiator of second order (paper ref. [29]), with a
  Lipschitz constant L on the second derivative. Finite-time exact without noise; error ~ L^(1/3) noise^(2/3).
- StateVariableFilter: H(s) = w_c^3 / (s + w_c)^3, discretised exactly (zero-order hold); y, y', y'' are its
  states. Linear and predictable: a delay of about 3 / w_c and a clean noise roll-off.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


class BackwardDifference:
    """Raw backward differences: xdot_k = (x_k - x_{k-1}) / dt, xddot_k likewise on xdot."""

    def __init__(self) -> None:
        self._x: np.ndarray | None = None
        self._xd: np.ndarray | None = None

    def update(self, x, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float).copy()
        if self._x is None:
            self._x, self._xd = x, np.zeros_like(x)
            return x, np.zeros_like(x), np.zeros_like(x)
        xd = (x - self._x) / dt
        xdd = (xd - self._xd) / dt
        self._x, self._xd = x, xd
        return x, xd, xdd


class LevantDifferentiator:
    """Second-order robust exact differentiator (Levant 2003), explicit Euler per sample, per channel.

        z0' = -l2 L^(1/3) |z0 - x|^(2/3) sign(z0 - x) + z1
        z1' = -l1 L^(1/2) |z1 - z0'|^(1/2) sign(z1 - z0') + z2
        z2' = -l0 L sign(z2 - z1')
    with Levant's standard l2, l1, l0 = 2, 1.5, 1.1 (converges for any |x'''| <= L).
    """

    def __init__(self, lipschitz: float, l0: float = 1.1, l1: float = 1.5, l2: float = 2.0,
                 substeps: int = 1) -> None:
        if lipschitz <= 0:
            raise ValueError("the Lipschitz constant of the differentiator must be positive")
        self.L = float(lipschitz)
        self.l0, self.l1, self.l2 = l0, l1, l2
        self.substeps = max(1, int(substeps))
        self._z: np.ndarray | None = None

    def update(self, x, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        if self._z is None:
            self._z = np.stack([x.copy(), np.zeros_like(x), np.zeros_like(x)])
            return x.copy(), np.zeros_like(x), np.zeros_like(x)
        h = dt / self.substeps
        z0, z1, z2 = self._z
        L = self.L
        for _ in range(self.substeps):
            s0 = z0 - x
            v0 = -self.l2 * L ** (1 / 3) * np.abs(s0) ** (2 / 3) * np.sign(s0) + z1
            s1 = z1 - v0
            v1 = -self.l1 * L ** 0.5 * np.abs(s1) ** 0.5 * np.sign(s1) + z2
            v2 = -self.l0 * L * np.sign(z2 - v1)
            z0, z1, z2 = z0 + h * v0, z1 + h * v1, z2 + h * v2
        self._z = np.stack([z0, z1, z2])
        return z0.copy(), z1.copy(), z2.copy()


class StateVariableFilter:
    """Third-order critically damped filter w_c^3/(s + w_c)^3 read out as (y, y', y''), exact ZOH discretisation."""

    def __init__(self, cutoff_hz: float) -> None:
        if cutoff_hz <= 0:
            raise ValueError("cutoff must be positive")
        self.wc = 2.0 * np.pi * cutoff_hz
        w = self.wc
        # States (y, y', y''): y''' = w^3 (x - y) - 3 w^2 y' - 3 w y''.
        self._A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-(w**3), -3 * w**2, -3 * w]])
        self._B = np.array([0.0, 0.0, w**3])
        self._dt: float | None = None
        self._s: np.ndarray | None = None

    def _discretise(self, dt: float) -> None:
        M = np.zeros((4, 4))
        M[:3, :3] = self._A * dt
        M[:3, 3] = self._B * dt
        E = expm(M)
        self._Ad, self._Bd, self._dt = E[:3, :3], E[:3, 3], dt

    def update(self, x, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        if self._dt != dt:
            self._discretise(dt)
        if self._s is None:
            self._s = np.zeros((3, x.size))
            self._s[0] = x
            return x.copy(), np.zeros_like(x), np.zeros_like(x)
        self._s = self._Ad @ self._s + np.outer(self._Bd, x)
        return self._s[0].copy(), self._s[1].copy(), self._s[2].copy()
