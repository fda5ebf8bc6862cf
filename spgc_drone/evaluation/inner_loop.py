"""The acceleration loop the position law sits on, measured in-process: commanded to realised acceleration.

The position law of (21)-(22) asks for an acceleration: du = gbar^+ (a_cmd - x2dot_0) with
a_cmd = z_dot - L2 e2 - P e1. Everything between that a_cmd and the vehicle's true acceleration (the
incremental estimator and its filters, the thrust-vector-to-attitude map, INDI, the mixer, the motors, the
rigid body) is the inner loop. Here the position law is replaced by a commanded acceleration a_cmd(t), the
rest of the drone's controller and the simulator's physics stay as they fly, and the true acceleration is
read from the plant's velocity. Step response (t10 / t50 / t90, overshoot, the mean delay) and the phase at
given frequencies come out; they are the loop figures the barrier's cap is derived from
(spgc_drone.control.loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sim.params import Disturbances, SimConfig
from spgc_drone.control.config import ControllerConfig
from spgc_drone.control.position import SPGCOutput
from spgc_drone.control.quad import SPGCQuadController
from spgc_drone.harness import run_closed_loop

HOVER = (0.0, 0.0, -5.0)
AXES = {"x": 0, "y": 1, "z": 2}


class _AccelerationCommand:
    """Stands in for SPGCController: u = u_0 + gbar^+ (a_cmd - x2dot_0), with a_cmd passed as the reference's a."""

    def __init__(self, gbar_pinv: np.ndarray) -> None:
        self._pinv = np.asarray(gbar_pinv, float)

    def law(self, x1, x2, x2dot_0, u_0, p_d, v_d, a_d, e_sched=None, bound=None) -> tuple:
        """The signals as SPGCController.law gives them: (u, du, e1, e2, z, z_dot, P, margin, violation)."""
        du = self._pinv @ (np.asarray(a_d, float) - np.asarray(x2dot_0, float))
        zero = [0.0, 0.0, 0.0]
        return ((np.asarray(u_0, float) + du).tolist(), du.tolist(),
                (np.asarray(x1, float) - np.asarray(p_d, float)).tolist(), zero, zero,
                [float(a) for a in a_d], [1.0, 1.0, 1.0], [math.inf] * 3, False)

    def output(self, signals: tuple) -> SPGCOutput:
        u, du, e1, e2, z, z_dot, P, margin, violation = signals
        return SPGCOutput(u=np.array(u), du=np.array(du), e1=np.array(e1), e2=np.array(e2), z=np.array(z),
                          z_dot=np.array(z_dot), P=np.array(P), violation=violation, margin=np.array(margin))

    def update(self, x1, x2, x2dot_0, u_0, p_d, v_d, a_d, e_sched=None, bound=None) -> SPGCOutput:
        return self.output(self.law(x1, x2, x2dot_0, u_0, p_d, v_d, a_d, e_sched, bound))


@dataclass(frozen=True)
class _CommandReference:
    """a_cmd(t) on one axis, with p and v its exact integrals from rest (so the harness's error stays small)."""

    axis: int
    amplitude: float
    t0: float
    freq_hz: float | None = None  # None: a step at t0

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        s = np.maximum(t - self.t0, 0.0)
        n = len(t)
        p, v, a, j = (np.zeros((n, 3)) for _ in range(4))
        p[:] = HOVER
        A = self.amplitude
        if self.freq_hz is None:
            a[:, self.axis] = np.where(t >= self.t0, A, 0.0)
            v[:, self.axis] = A * s
            p[:, self.axis] += 0.5 * A * s * s
        else:
            w = 2.0 * math.pi * self.freq_hz
            on = t >= self.t0
            a[:, self.axis] = np.where(on, A * np.sin(w * s), 0.0)
            v[:, self.axis] = np.where(on, A * (1.0 - np.cos(w * s)) / w, 0.0)
            p[:, self.axis] += np.where(on, A * (s / w - np.sin(w * s) / (w * w)), 0.0)
        return p, v, a, j


def _fly(config: ControllerConfig, ref: _CommandReference, duration: float, motor_tau: float | None,
         rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, commanded a, true a) on ref.axis, sampled every physics step (1 kHz)."""
    sim = SimConfig(disturbances=Disturbances(motor_tau=motor_tau))
    eps = np.full(3, 1.0)
    ctrl = SPGCQuadController(config, eps, eps, rate_hz)
    ctrl.position = _AccelerationCommand(ctrl.position.gbar_pinv)
    ts: list[float] = []
    vs: list[float] = []
    hold = int(round(sim.rate_hz / rate_hz))

    def on_step(t, meas, step, state):
        ts.append(t)
        vs.append(float(state.v[ref.axis]))

    run_closed_loop(sim, ctrl, ref, duration, eps, eps, on_step=on_step, control_rate_hz=rate_hz)
    t = np.asarray(ts)
    v = np.asarray(vs)
    dt = hold / sim.rate_hz
    a_true = np.diff(v) / dt  # the mean acceleration over [t_k, t_k+1]
    tm = t[:-1] + 0.5 * dt
    _, _, a_cmd, _ = ref.evaluate(t[:-1])
    return tm, a_cmd[:, ref.axis], a_true


@dataclass(frozen=True)
class StepResponse:
    """Commanded-to-realised acceleration step on one axis (times in s after the step)."""

    axis: str
    t10: float
    t50: float
    t90: float
    overshoot: float  # fraction of the step
    mean_delay: float  # integral of (1 - y) over the window: the low-frequency equivalent delay

    def row(self) -> str:
        return (f"{self.axis}: t10/t50/t90 = {self.t10 * 1e3:.0f} / {self.t50 * 1e3:.0f} / {self.t90 * 1e3:.0f} ms, "
                f"overshoot {self.overshoot * 100:.1f} %, equivalent delay {self.mean_delay * 1e3:.0f} ms")


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    above = np.nonzero(y >= level)[0]
    if len(above) == 0:
        return math.inf
    k = int(above[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


def step_response(config: ControllerConfig, axis: str = "x", amplitude: float = 1.0, motor_tau: float | None = None,
                  rate_hz: float = 1000.0, window: float = 0.6) -> StepResponse:
    """A step of ``amplitude`` m/s^2 in commanded acceleration on ``axis``, hovering, true plant ``motor_tau``."""
    i = AXES[axis]
    sign = -1.0 if axis == "z" else 1.0  # z is NED: command an upward step, away from the thrust floor
    t0 = 0.3
    ref = _CommandReference(i, sign * amplitude, t0)
    t, _, a = _fly(config, ref, t0 + window, motor_tau, rate_hz)
    y = sign * a / amplitude
    after = t >= t0
    ts, ys = t[after] - t0, y[after]
    dt = float(ts[1] - ts[0])
    return StepResponse(axis=axis, t10=_crossing(ts, ys, 0.1), t50=_crossing(ts, ys, 0.5),
                        t90=_crossing(ts, ys, 0.9), overshoot=max(0.0, float(np.max(ys)) - 1.0),
                        mean_delay=float(np.sum(1.0 - ys) * dt))


def phase_at(config: ControllerConfig, freq_hz: float, axis: str = "x", amplitude: float = 0.5,
             motor_tau: float | None = None, rate_hz: float = 1000.0, cycles: int = 3) -> tuple[float, float]:
    """(gain, phase in degrees) of realised over commanded acceleration at ``freq_hz``.

    One settling cycle, then a least-squares fit of sin and cos over ``cycles`` whole periods.
    """
    i = AXES[axis]
    t0 = 0.2
    period = 1.0 / freq_hz
    ref = _CommandReference(i, amplitude, t0, freq_hz)
    t, _, a = _fly(config, ref, t0 + (cycles + 1) * period, motor_tau, rate_hz)
    w = 2.0 * math.pi * freq_hz
    sel = t >= t0 + period
    s = t[sel] - t0
    basis = np.stack([np.sin(w * s), np.cos(w * s), np.ones_like(s)], axis=1)
    c, *_ = np.linalg.lstsq(basis, a[sel], rcond=None)
    gain = math.hypot(c[0], c[1]) / amplitude
    return gain, math.degrees(math.atan2(c[1], c[0]))


def with_attitude(config: ControllerConfig, **changes) -> ControllerConfig:
    """The configuration with attitude gains replaced (for sweeps)."""
    return replace(config, attitude=replace(config.attitude, **changes))
