"""The simulator's PX4 cascade (sim.autopilot.px4_control) run in-process as a baseline controller.

This is what ``spgc fly --mode baseline`` flies over MAVLink: the companion streams SET_POSITION_TARGET_LOCAL_NED
with the reference's position, velocity and acceleration, and the autopilot's PX4 position/velocity loop
(every 1 / POSITION_LOOP_HZ s) and attitude/rate loops (every step) turn it into normalised torque and
thrust. Here the same cascade is fed the same setpoint directly, with the autopilot's loop rates, its hover
thrust from the vehicle's nominal mass and its measured state (no EKF, as in the autopilot emulation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.autopilot.core import POSITION_LOOP_HZ
from sim.autopilot.px4_control import PX4Cascade, PX4Gains, TrajectorySetpoint
from sim.params import QuadParams
from sim.physics.mixer import Mixer
from spgc_drone.control.config import NominalVehicle
from spgc_drone.control.quad import ActuatorCommand, Reference, VehicleMeasurement, sample_interval
from spgc_drone.evaluation.plugin import TrackStep, track_output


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
    """PX4 position/velocity/attitude/rate cascade fed p, v, a setpoints: ``update(meas, ref) -> TrackStep``."""

    def __init__(self, vehicle: NominalVehicle, eps_lo, eps_hi, rate_hz: float,
                 gains: PX4Gains | None = None, position_loop_hz: float = POSITION_LOOP_HZ) -> None:
        hover = vehicle.mass * vehicle.gravity / (4.0 * vehicle.rotor_thrust_max)
        self.cascade = PX4Cascade(gains or PX4Gains(), nominal_mixer(vehicle), hover)
        self.cascade.landed = False  # the runs start in the air: integrators run from the first step
        self.dt = 1.0 / rate_hz  # nominal: the first sample's interval; then the timestamps' own
        self._pos_period = 1.0 / position_loop_hz
        self._t_prev: float | None = None
        self._t_pos: float | None = None  # when the position loop last ran
        self._att_sp = None
        self.eps_lo = np.asarray(eps_lo, float)
        self.eps_hi = np.asarray(eps_hi, float)

    def update(self, meas: VehicleMeasurement, ref: Reference) -> TrackStep:
        state = _State(np.asarray(meas.p, float), np.asarray(meas.v, float), np.asarray(meas.q, float),
                       np.asarray(meas.gyro, float))
        t = float(meas.t)
        dt = sample_interval(t, self._t_prev, self.dt)
        self._t_prev = t
        # The position loop runs at its own rate on the samples' clock, as PX4's does, whatever the stream rate.
        if self._att_sp is None or t - self._t_pos >= self._pos_period - 0.5 * dt:
            sp = TrajectorySetpoint(position=tuple(ref.p), velocity=tuple(ref.v), acceleration=tuple(ref.a),
                                    yaw=ref.yaw)
            period = self._pos_period if self._t_pos is None else sample_interval(t, self._t_pos, self._pos_period)
            self._att_sp = self.cascade.position_velocity(state, sp, period)
            self._t_pos = t
        self.cascade.update(state, self._att_sp, dt)
        c = self.cascade
        torque = (float(c.last_torque[0]), float(c.last_torque[1]), float(c.last_torque[2]))
        saturated = c.last_thrust >= c.gains.MPC_THR_MAX or not math.isfinite(c.last_thrust)
        return TrackStep(ActuatorCommand(torque, float(c.last_thrust)),
                         track_output(meas.p, ref.p, self.eps_lo, self.eps_hi), bool(saturated))
