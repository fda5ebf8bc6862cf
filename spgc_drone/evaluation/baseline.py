"""The simulator's PX4 cascade (sim.autopilot.px4_control) run in-process as a baseline controller.

This is what ``spgc fly --mode baseline`` flies over MAVLink: the companion streams SET_POSITION_TARGET_LOCAL_NED
with the reference's position, velocity and acceleration, and the autopilot's PX4 position/velocity loop
(every 1 / POSITION_LOOP_HZ s) and attitude/rate loops (every step) turn it into normalised torque and
thrust. Here the same cascade is fed the same setpoint directly, with the autopilot's loop rates, its hover
thrust from the vehicle's nominal mass and its measured state (no EKF, as in the autopilot emulation).

One class flies one vehicle (``update``, the harness's plug-in interface) or N at once (``n=N``,
``update_batch``, the batched runner's): the cascade is the same code on (3,) or (3, N) vectors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.autopilot.core import POSITION_LOOP_HZ
from sim.autopilot.px4_control import AttitudeSetpoint, PX4Cascade, PX4Gains, TrajectorySetpoint
from sim.params import QuadParams
from sim.physics.mixer import Mixer
from spgc_drone.control.config import NominalVehicle
from spgc_drone.control.quad import ActuatorCommand, Reference, VehicleMeasurement, sample_interval
from spgc_drone.evaluation.plugin import BatchCommand, TrackStep, batch_violation, track_output


@dataclass(slots=True)
class _State:
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray


def nominal_mixer(vehicle: NominalVehicle) -> Mixer:
    """The quad-X mixer of the controller's nominal vehicle (the cascade's output is read before it)."""
    return Mixer(QuadParams(mass=vehicle.mass, inertia=vehicle.inertia, arm_length=vehicle.arm_length,
                            rotor_thrust_max=vehicle.rotor_thrust_max, motor_tau=vehicle.motor_tau,
                            yaw_torque_per_thrust=vehicle.yaw_torque_per_thrust, gravity=vehicle.gravity,
                            thrust_coeff=vehicle.thrust_coeff))


class PX4Baseline:
    """PX4 position/velocity/attitude/rate cascade fed p, v, a setpoints: ``update(meas, ref) -> TrackStep``.

    With ``n`` set it flies n vehicles that share the clock: ``update_batch(meas, ref) -> BatchCommand``
    with (n, k) measurement arrays (sim.physics.batch.BatchMeasurement) and a BatchReference.
    """

    def __init__(self, vehicle: NominalVehicle, eps_lo, eps_hi, rate_hz: float,
                 gains: PX4Gains | None = None, position_loop_hz: float = POSITION_LOOP_HZ,
                 n: int | None = None) -> None:
        hover = vehicle.mass * vehicle.gravity / (4.0 * vehicle.rotor_thrust_max)
        self.cascade = PX4Cascade(gains or PX4Gains(), nominal_mixer(vehicle), hover, n=n)
        self.cascade.landed = False  # the runs start in the air: integrators run from the first step
        self.dt = 1.0 / rate_hz  # nominal: the first sample's interval; then the timestamps' own
        self._pos_period = 1.0 / position_loop_hz
        self._t_prev: float | None = None
        self._t_pos: float | None = None  # when the position loop last ran
        self._att_sp: AttitudeSetpoint | None = None
        self.eps_lo = np.asarray(eps_lo, float)
        self.eps_hi = np.asarray(eps_hi, float)

    def _command(self, t: float, state: _State, p_d, v_d, a_d, yaw):
        """The cascade on one sample: (torque, thrust, saturated) for (3,) or (3, N) vectors."""
        dt = sample_interval(t, self._t_prev, self.dt)
        self._t_prev = t
        # The position loop runs at its own rate on the samples' clock, as PX4's does, whatever the stream rate.
        if self._att_sp is None or t - self._t_pos >= self._pos_period - 0.5 * dt:
            sp = TrajectorySetpoint(position=p_d, velocity=v_d, acceleration=a_d, yaw=yaw)
            period = self._pos_period if self._t_pos is None else sample_interval(t, self._t_pos, self._pos_period)
            self._att_sp = self.cascade.position_velocity(state, sp, period)
            self._t_pos = t
        torque, thrust = self.cascade.control(state, self._att_sp, dt)
        saturated = (thrust >= self.cascade.gains.MPC_THR_MAX) | ~np.isfinite(thrust)
        return torque, thrust, saturated

    def update(self, meas: VehicleMeasurement, ref: Reference) -> TrackStep:
        state = _State(np.asarray(meas.p, float), np.asarray(meas.v, float), np.asarray(meas.q, float),
                       np.asarray(meas.gyro, float))
        torque, thrust, saturated = self._command(float(meas.t), state, tuple(ref.p), tuple(ref.v), tuple(ref.a),
                                                  ref.yaw)
        return TrackStep(ActuatorCommand((float(torque[0]), float(torque[1]), float(torque[2])), float(thrust)),
                         track_output(meas.p, ref.p, self.eps_lo, self.eps_hi), bool(saturated))

    def update_batch(self, meas, ref) -> BatchCommand:
        """N vehicles at once (``n`` set): measurement fields (N, k), reference fields (N, 3)."""
        state = _State(np.asarray(meas.p, float).T, np.asarray(meas.v, float).T, np.asarray(meas.q, float).T,
                       np.asarray(meas.gyro, float).T)
        yaw = np.broadcast_to(np.asarray(ref.yaw, float), (self.cascade.n,))
        torque, thrust, saturated = self._command(float(meas.t), state, ref.p.T, ref.v.T, ref.a.T, yaw)
        return BatchCommand(torque.T, thrust, batch_violation(meas.p, ref.p, self.eps_lo, self.eps_hi), saturated)
