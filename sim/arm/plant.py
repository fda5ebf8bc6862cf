"""The arm simulator: RK4 integration of eq. (14) under a zero-order-hold torque, and the tip sensor.

A step is a pure function of the state; ``ArmPlant`` only holds the current state, the noise generator and
the configuration. The tip measurement is what a camera/encoder-plus-calibration rig would give: position
(optionally with white noise); the exact tip velocity and acceleration are exposed separately so a runner
can pick exact derivatives (noise-free studies) or differentiate the noisy position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.arm.dynamics import (
    ArmModel,
    TipKinematics,
    joint_acceleration,
    joint_acceleration_list,
    joint_positions,
    tool_tip,
)
from sim.arm.params import ArmPlantConfig


@dataclass(frozen=True)
class ArmState:
    """Joint angles and rates at sim time t."""

    t: float
    q: np.ndarray
    qd: np.ndarray


def external_torque(config: ArmPlantConfig, t: float) -> np.ndarray:
    """tau_d(t): the sum of the pushes active at t."""
    tau_d = np.zeros(config.arm.n)
    for push in config.pushes:
        if push.t_start <= t < push.t_start + push.duration:
            tau_d += np.asarray(push.torque, float)
    return tau_d


def rk4_step(model: ArmModel, state: ArmState, tau: np.ndarray, dt: float, substeps: int) -> ArmState:
    """Advance eq. (14) by dt with tau held constant (ZOH), in ``substeps`` RK4 sub-steps."""
    n = model.n
    q = [float(v) for v in state.q]
    v = [float(x) for x in state.qd]
    u = [float(x) for x in tau]
    h = dt / substeps
    hh = 0.5 * h
    r = range(n)

    def f(qq: list[float], vv: list[float]) -> list[float]:
        return joint_acceleration_list(model, qq, vv, u)

    for _ in range(substeps):
        a1 = f(q, v)
        v2 = [v[i] + hh * a1[i] for i in r]
        a2 = f([q[i] + hh * v[i] for i in r], v2)
        v3 = [v[i] + hh * a2[i] for i in r]
        a3 = f([q[i] + hh * v2[i] for i in r], v3)
        v4 = [v[i] + h * a3[i] for i in r]
        a4 = f([q[i] + h * v3[i] for i in r], v4)
        q = [q[i] + h / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]) for i in r]
        v = [v[i] + h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]) for i in r]
    return ArmState(state.t + dt, np.array(q), np.array(v))


class ArmPlant:
    """One simulated arm. ``step(tau)`` applies tau over the next sample; ``tip(tau)`` reads the tip now."""

    def __init__(self, config: ArmPlantConfig) -> None:
        self.config = config
        self.model = ArmModel.build(config.arm)
        q0 = np.zeros(config.arm.n) if not config.q0 else np.asarray(config.q0, float)
        if q0.shape != (config.arm.n,):
            raise ValueError(f"q0 has {q0.size} entries, the arm has {config.arm.n} joints")
        self.state = ArmState(0.0, q0.copy(), np.zeros(config.arm.n))
        self.dt = 1.0 / config.rate_hz
        self._rng = np.random.default_rng(config.seed)

    def step(self, tau: np.ndarray) -> ArmState:
        # The push is sampled at the start of the sample: pushes are aligned with the 1 kHz grid.
        total = np.asarray(tau, float) + external_torque(self.config, self.state.t)
        self.state = rk4_step(self.model, self.state, total, self.dt, self.config.substeps)
        return self.state

    def tip(self, tau: np.ndarray) -> TipKinematics:
        """Exact tip position, velocity and acceleration now, with tau (the held input) acting."""
        s = self.state
        total = np.asarray(tau, float) + external_torque(self.config, s.t)
        qdd = joint_acceleration(self.model, s.q, s.qd, total)
        return tool_tip(self.model, self.config.tool, s.t, s.q, s.qd, qdd)

    def measure_position(self, p_true: np.ndarray) -> np.ndarray:
        """The tip position sensor: truth plus white noise of the configured sigma."""
        if self.config.position_noise <= 0.0:
            return p_true.copy()
        return p_true + self._rng.normal(0.0, self.config.position_noise, size=p_true.shape)

    def link_points(self) -> np.ndarray:
        """Base, joints, flange and tool tip in the arm plane, (n + 2, 2), for drawing the arm."""
        pts = joint_positions(self.model, self.state.q)
        tip = tool_tip(self.model, self.config.tool, self.state.t, self.state.q, self.state.qd).p
        return np.vstack([pts, tip])
