"""The in-process closed loop: the simulator's physics and a controller wired without sockets.

For unit tests and Monte Carlo sweeps. The timing is the MAVLink lockstep's: at step k the controller sees the
measurement taken at t_k and its command acts over [t_k, t_k + dt], so both paths give the same trajectory.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.params import SimConfig
from sim.physics.mixer import Mixer, normalised_wrench
from sim.physics.quadrotor import Quadrotor
from sim.physics.sensors import Measurement
from spgc_drone.control.quad import QuadStep, Reference, VehicleMeasurement

DIVERGED_ERROR = 1.0
"""A run whose true error exceeds this (m, twenty bounds) has lost control; the loop stops there."""


@dataclass
class RunResult:
    """Per-sample traces of one closed-loop run and its summary figures (true errors, from ground truth)."""

    t: np.ndarray
    p: np.ndarray
    p_d: np.ndarray
    e1_measured: np.ndarray
    eps_lo: np.ndarray
    eps_hi: np.ndarray
    violations: int
    saturated: int
    collided: bool
    min_distance: float
    diverged: bool
    extra: dict = field(default_factory=dict)

    @property
    def e(self) -> np.ndarray:
        return self.p - self.p_d

    @property
    def max_abs_e(self) -> np.ndarray:
        return np.max(np.abs(self.e), axis=0)

    @property
    def rms_e(self) -> np.ndarray:
        return np.sqrt(np.mean(self.e**2, axis=0))

    @property
    def margin(self) -> np.ndarray:
        """Smallest distance of the true error to either bound per axis over the run (negative: broken)."""
        e = self.e
        return np.minimum(np.min(self.eps_hi - e, axis=0), np.min(e + self.eps_lo, axis=0))

    @property
    def inside(self) -> bool:
        return bool(np.all(self.margin > 0)) and not self.diverged


def measurement_of(m) -> VehicleMeasurement:
    """The controller's view of a simulator measurement (what MAVLink would carry)."""
    # Plain floats, as MAVLink delivers them: the controller's scalar code is several times faster on them.
    return VehicleMeasurement(t=m.t, p=m.p.tolist(), v=m.v.tolist(), q=m.q.tolist(), gyro=m.gyro.tolist(),
                              accel=m.accel.tolist(), rotor_speed=m.rotor_speed.tolist())


def sim_measurement(m: VehicleMeasurement) -> Measurement:
    """The simulator's Measurement (numpy arrays) of the same readings, for an ``on_step`` callback."""
    return Measurement(m.t, np.array(m.p), np.array(m.v), np.array(m.q), np.array(m.gyro), np.array(m.accel),
                       np.array(m.rotor_speed))


def control_hold(physics_rate_hz: float, control_rate_hz: float | None) -> int:
    """Physics steps per control sample for a zero-order-hold controller; the rates must divide evenly."""
    if control_rate_hz is None:
        return 1
    if not control_rate_hz > 0.0 or control_rate_hz > physics_rate_hz:
        raise ValueError(f"control_rate_hz must be in (0, {physics_rate_hz:g}] (the physics rate), "
                         f"got {control_rate_hz}")
    hold = int(round(physics_rate_hz / control_rate_hz))
    if abs(hold * control_rate_hz - physics_rate_hz) > 1e-6 * physics_rate_hz:
        raise ValueError(f"control_rate_hz {control_rate_hz:g} does not divide the physics rate "
                         f"{physics_rate_hz:g} Hz; use {physics_rate_hz / hold:g} Hz or another divisor")
    return hold


def run_closed_loop(
    sim: SimConfig,
    controller,
    reference,
    duration: float,
    eps_lo,
    eps_hi,
    world=None,
    on_step: Callable[[float, object, QuadStep, object], None] | None = None,
    control_rate_hz: float | None = None,
    diverged_error: float = DIVERGED_ERROR,
) -> RunResult:
    """Fly ``reference`` (``evaluate(t) -> (p, v, a, j)``) for ``duration`` s, starting trimmed on it.

    ``controller.update(VehicleMeasurement, Reference) -> QuadStep``. ``on_step(t, measurement, step, state)``
    is called every sample (for logging). The plant starts in the air at the reference's first point, at
    rest, with the rotors at the true hover thrust (as the paper's runs start with zero error).

    ``control_rate_hz`` (None: every physics step) runs the controller at a slower rate that divides the
    physics rate: it measures and commands every ``sim.rate_hz / control_rate_hz`` steps and the rotor command
    is held in between (zero-order hold); ``on_step`` is then called at the control samples only. The true
    error is still checked at every physics step. Any plug-in whose step has ``command`` (normalised torque
    and thrust), ``position.e1``, ``position.violation`` and ``saturated`` can be flown
    (spgc_drone.evaluation.registry). ``diverged_error`` (m) is where the run counts as lost and stops.
    """
    dt = 1.0 / sim.rate_hz
    n = int(round(duration * sim.rate_hz))
    hold = control_hold(sim.rate_hz, control_rate_hz)
    times = np.arange(n) * dt
    P_d, V_d, A_d, J_d = reference.evaluate(times)
    quad = Quadrotor(sim, start=tuple(P_d[0]), world=world, on_ground=False)
    quad.trim()
    mixer = Mixer(sim.vehicle)
    violations = saturated = 0
    diverged = False
    k_end = n
    P_list, V_list, A_list, J_list = P_d.tolist(), V_d.tolist(), A_d.tolist(), J_d.tolist()
    p_rows = [None] * n
    e1_rows = [None] * n
    rotors = None
    scales, allocate = mixer.scales, mixer.from_wrench_scalar
    for k in range(n):
        pk = P_list[k]
        if hold == 1 or k % hold == 0:
            y = quad.measure_values()  # floats, as MAVLink delivers them: the controller's fast case
            vm = VehicleMeasurement(quad.t, y[0:3], y[3:6], y[6:10], y[10:13], y[13:16], y[16:20])
            step = controller.update(vm, Reference(pk, V_list[k], A_list[k], J_list[k]))
            violations += step.position.violation
            saturated += step.saturated
            if on_step is not None:
                on_step(float(times[k]), sim_measurement(vm), step, quad.state)
            cmd = step.command
            (tr, tp, ty), thrust = cmd.torque, cmd.thrust
            rotors = allocate(*normalised_wrench(scales, float(tr), float(tp), float(ty), float(thrust)))
        p = quad.position
        p_rows[k] = p
        e1_rows[k] = step.position.e1
        err = max(abs(p[0] - pk[0]), abs(p[1] - pk[1]), abs(p[2] - pk[2]))
        if not err <= diverged_error:  # also catches NaN
            diverged, k_end = True, k + 1
            break
        quad.step(rotors)
    p_log = np.array(p_rows[:k_end], dtype=float)
    e1_log = np.array(e1_rows[:k_end], dtype=float)
    return RunResult(
        t=times[:k_end],
        p=p_log,
        p_d=P_d[:k_end],
        e1_measured=e1_log,
        eps_lo=np.asarray(eps_lo, float),
        eps_hi=np.asarray(eps_hi, float),
        violations=violations,
        saturated=saturated,
        collided=bool(quad.collisions),
        min_distance=float(quad.min_distance),
        diverged=diverged,
    )


def flight_end_text(result: RunResult) -> str:
    """The ``flight end`` event of an in-process run: complete when it flew its whole duration (a segment
    flown in the air, from trim to the end; nothing to land or disarm), aborted when it lost control."""
    from spgc_drone.log import events as ev

    if result.diverged:
        return f"{ev.FLIGHT_END}: aborted: lost control (true error over {DIVERGED_ERROR:g} m)"
    return f"{ev.FLIGHT_END}: complete: in-process run of {len(result.t)} samples"


def log_steps(rec, reference, eps_lo, eps_hi) -> Callable[[float, object, QuadStep, object], None]:
    """An ``on_step`` for run_closed_loop that logs what the report judges: /reference, /truth and the whole
    /control/position of an SP-PGC step (the error only, for other plug-ins)."""
    eps_lo, eps_hi = np.asarray(eps_lo, float), np.asarray(eps_hi, float)

    def on_step(t: float, meas, step, state) -> None:
        p, v, a, j = (np.asarray(x, float)[0] for x in reference.evaluate(np.array([t])))
        rec.signal("/reference", t, p_d=p, v_d=v, a_d=a, j_d=j)
        rec.signal("/truth", t, p=state.p, v=state.v, q=state.q, w=state.w)
        o = step.position
        if hasattr(step, "x2dot_0"):
            rec.signal("/control/position", t, e1=o.e1, e2=o.e2, P=o.P, z=o.z, z_dot=o.z_dot,
                       u=np.asarray(step.u_applied, float), du=o.du, x2dot_0=np.asarray(step.x2dot_0, float),
                       u_0=np.asarray(step.u_0, float), eps_lo=eps_lo, eps_hi=eps_hi,
                       violation=bool(o.violation), margin=o.margin)
        else:
            rec.signal("/control/position", t, e1=np.asarray(o.e1, float), eps_lo=eps_lo, eps_hi=eps_hi,
                       violation=bool(o.violation))

    return on_step
