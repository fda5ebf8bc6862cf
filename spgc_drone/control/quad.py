"""The drone's SP-PGC controller: incremental estimator + position law (16)-(22) + INDI attitude.

A plug-in controller in the RotorPy sense: ``update(measurement, reference) -> QuadStep``. It reads only what a
companion computer gets over MAVLink (position, velocity, attitude, gyro, specific force, rotor speeds) and its
own nominal vehicle; it never sees the simulator's true plant.

Sample times come from the measurements' timestamps: ``rate_hz`` is only the nominal rate, used for the first
sample and for a sample whose timestamp does not advance. An autopilot streams at its own rate (PX4: 100-250
Hz), with jitter and dropped samples, so every sample-time-dependent part (the estimator's and INDI's filters,
the angular-acceleration difference) takes the actual interval since the previous sample.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from spgc_drone.control.attitude import (
    AttitudeOutput,
    INDIAttitude,
    QuadAllocation,
    thrust_vector_to_attitude,
)
from spgc_drone.control.config import ControllerConfig
from spgc_drone.control.estimator import IncrementalEstimator
from spgc_drone.control.loop import DEFAULT_PHASE_MARGIN_DEG, loop_cap, quad_inner_loop
from spgc_drone.control.position import SPGCController, SPGCGainsND, SPGCOutput
from spgc_drone.control.rotation import quat_to_rot
from spgc_drone.geometry import quadx_wrench

MIN_THRUST_FRACTION = 0.2
"""The thrust vector's upward component never drops below this fraction of the nominal weight (no free fall)."""


@dataclass(slots=True)
class VehicleMeasurement:
    """What the companion measures at time t (NED, body FRD, quaternion w-x-y-z body-to-world)."""

    t: float
    p: Sequence[float]
    v: Sequence[float]
    q: Sequence[float]
    gyro: Sequence[float]
    accel: Sequence[float]
    rotor_speed: Sequence[float]


@dataclass(slots=True)
class Reference:
    """p_d and its first three derivatives at one instant, and the heading; ``bound`` (None: the controller's
    constant eps) is the safety bound in force now, a moving one: per axis eps_lo, eps_hi, their first and
    second derivatives (six sequences of 3, spgc_drone.planning.tvbound)."""

    p: Sequence[float]
    v: Sequence[float]
    a: Sequence[float]
    j: Sequence[float]
    yaw: float = 0.0
    bound: tuple | None = None


@dataclass(slots=True)
class ActuatorCommand:
    """SET_ACTUATOR_CONTROL_TARGET group 0: normalised roll, pitch, yaw torque in [-1, 1], thrust in [0, 1]."""

    torque: tuple[float, float, float]
    thrust: float


@dataclass(slots=True)
class QuadStep:
    """One control step: the command and the internals the log keeps.

    ``position`` (the law's SPGCOutput) is built from ``law_signals`` on its first read: the companion reads it
    for the log after the setpoint is out, so its arrays are not on the way from measurement to command."""

    command: ActuatorCommand
    law_signals: tuple
    law: SPGCController
    attitude: AttitudeOutput
    x2dot_0: list[float]
    u_0: list[float]
    u_applied: tuple[float, float, float]
    q_des: tuple[float, float, float, float]
    omega_ff: tuple[float, float, float]
    thrust: float
    saturated: bool
    _position: SPGCOutput | None = None

    @property
    def position(self) -> SPGCOutput:
        if self._position is None:
            self._position = self.law.output(self.law_signals)
        return self._position


@functools.lru_cache(maxsize=64)
def loop_derived_cap(config: ControllerConfig, rate_hz: float) -> float:
    """The barrier cap from the loop: the largest P with ``cap_margin_deg`` of phase margin on the lateral axes.

    The inner loop is the nominal vehicle's (its motor lag) under the INDI gains at ``rate_hz``
    (spgc_drone.control.loop); the lateral axes are the slower ones, so their cap holds for all three.
    """
    pg, att = config.position, config.attitude
    G = quad_inner_loop(config.vehicle.motor_tau, att.Kp[0], att.Kd[0], rate_hz, att.motor_lead_tau)
    margin = pg.cap_margin_deg if pg.cap_margin_deg is not None else DEFAULT_PHASE_MARGIN_DEG
    return loop_cap(pg.L1[0], pg.L2[0], pg.K1[0], G, margin)


def position_gains(config: ControllerConfig, eps_lo, eps_hi, rate_hz: float = 1000.0) -> SPGCGainsND:
    """The drone's 3 x 3 gains of (16)-(22) from the mission's controller section and bounds.

    With ``cap_margin_deg`` set, P_max comes from the loop at ``rate_hz`` (loop_derived_cap). An uncapped
    barrier recovers from a sample outside the bound at the same loop-derived stiffness (SPGCGainsND.P_recover,
    at the default phase margin).
    """
    pg = config.position
    f = pg.design_fraction
    P_max = pg.P_max
    P_recover = None
    if pg.barrier and pg.cap_margin_deg is not None:
        P_max = max(1.0, loop_derived_cap(config, rate_hz))
    elif pg.barrier and P_max is None:
        P_recover = max(1.0, loop_derived_cap(config, rate_hz))
    return SPGCGainsND(
        gbar=np.diag(pg.gbar),
        L1=np.asarray(pg.L1, float),
        L2=np.asarray(pg.L2, float),
        K1=np.asarray(pg.K1, float),
        eps_lo=f * np.asarray(eps_lo, float),
        eps_hi=f * np.asarray(eps_hi, float),
        barrier=pg.barrier,
        P_max=P_max,
        P_recover=P_recover,
    )


def sample_interval(t: float, t_prev: float | None, nominal: float) -> float:
    """The interval since the previous sample, in whole microseconds (MAVLink's time_usec grain); ``nominal``
    when there is no previous sample or the timestamp did not advance."""
    if t_prev is None:
        return nominal
    us = round((t - t_prev) * 1e6)
    return us / 1e6 if us > 0 else nominal


def complementary_step(e_f, e, e_dot, dt: float, alpha):
    """The scheduled error's complementary filter, one step: predicted with the measured rate e_dot over dt,
    corrected towards the measured e by alpha = 1 - exp(-w_c dt). Floats or arrays."""
    pred = e_f + dt * e_dot
    return pred + alpha * (e - pred)


class SPGCQuadController:
    """Position (SP-PGC) and attitude (INDI) loops of the drone, at the measurement rate (timestamps)."""

    def __init__(self, config: ControllerConfig, eps_lo, eps_hi, rate_hz: float) -> None:
        self.config = config
        self.vehicle = config.vehicle
        self.rate_hz = rate_hz
        self.position = SPGCController(position_gains(config, eps_lo, eps_hi, rate_hz))
        fc = config.position.barrier_filter_hz
        self._sched_wc = 2.0 * math.pi * fc if fc else None  # the complementary filter's crossover, rad/s
        self._e_sched: list[float] | None = None
        self.estimator = IncrementalEstimator(3, 3, rate_hz, config.position.accel_filter_hz)
        self.attitude = INDIAttitude(config.attitude, config.vehicle, rate_hz)
        self.allocation = QuadAllocation(config.vehicle)
        self._gbar_inv = [1.0 / g for g in config.position.gbar]
        self._u_max = 0.95 * self.allocation.thrust_scale
        self._u_up_min = MIN_THRUST_FRACTION * self.vehicle.mass * self.vehicle.gravity
        self._dt_nominal = 1.0 / rate_hz
        self._design_fraction = float(config.position.design_fraction)
        self._t_prev: float | None = None
        self.dt = self._dt_nominal  # the last sample's interval
        self._sched_dt, self._sched_a = 0.0, 0.0  # the complementary filter's alpha for that interval
        self._thrust_coeff = float(self.vehicle.thrust_coeff)
        self._gravity = float(self.vehicle.gravity)
        self._jerk_ff = bool(config.position.jerk_feedforward)

    def rotor_thrust(self, rotor_speed: Sequence[float]) -> list[float]:
        """Realised rotor thrusts from measured rotor speeds, with the nominal thrust coefficient."""
        k = self._thrust_coeff
        w0, w1, w2, w3 = rotor_speed  # a quad's four (written out: the 1 kHz loop's)
        return [k * w0 * w0, k * w1 * w1, k * w2 * w2, k * w3 * w3]

    def _limit(self, u: Sequence[float]) -> tuple[tuple[float, float, float], bool]:
        """Keep the thrust vector achievable: at least a minimum upward part, at most the total thrust."""
        ux, uy, uz = u  # floats: the law's u
        saturated = False
        if uz > -self._u_up_min:  # NED: upward thrust has negative z
            uz, saturated = -self._u_up_min, True
        n = math.sqrt(ux * ux + uy * uy + uz * uz)
        if n > self._u_max:
            s = self._u_max / n
            ux, uy, uz, saturated = ux * s, uy * s, uz * s, True
        return (ux, uy, uz), saturated

    def _schedule_error(self, meas: VehicleMeasurement, ref: Reference) -> list[float]:
        """e1 through a complementary filter: predicted with the measured velocity error, corrected by e1.

        Below the crossover it follows the measured e1, above it the integral of e1_dot, so position noise
        (the larger one at 1 kHz) is averaged out while a real excursion is followed without lag.
        """
        e = [a - b for a, b in zip(meas.p, ref.p)]  # noqa: B905
        ef = self._e_sched
        if ef is None:
            self._e_sched = e
            return e
        dt = self.dt
        if dt != self._sched_dt:  # alpha depends on the interval only: once per distinct interval
            self._sched_dt, self._sched_a = dt, 1.0 - math.exp(-self._sched_wc * dt)
        a = self._sched_a
        v, v_d = meas.v, ref.v
        self._e_sched = ef = [complementary_step(ef[i], e[i], v[i] - v_d[i], dt, a) for i in range(3)]
        return ef[:]

    def update(self, meas: VehicleMeasurement, ref: Reference) -> QuadStep:
        t = float(meas.t)
        dt = self.dt = sample_interval(t, self._t_prev, self._dt_nominal)
        self._t_prev = t
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = quat_to_rot(meas.q)
        f0, f1, f2 = meas.accel
        a_world = [r00 * f0 + r01 * f1 + r02 * f2, r10 * f0 + r11 * f1 + r12 * f2,
                   r20 * f0 + r21 * f1 + r22 * f2 + self._gravity]
        T0, T1, T2, T3 = self.rotor_thrust(meas.rotor_speed)
        T_total = T0 + T1 + T2 + T3
        u_real = [-r02 * T_total, -r12 * T_total, -r22 * T_total]
        x2dot_0, u_0 = self.estimator.update(a_world, u_real, dt)
        e_sched = self._schedule_error(meas, ref) if self._sched_wc is not None else None
        bound = ref.bound
        if bound is not None:  # the law runs on design_fraction of the safety bound, as position_gains does
            f = self._design_fraction
            bound = tuple([f * float(x) for x in b] for b in bound)
        law = self.position
        signals = law.law(meas.p, meas.v, x2dot_0, u_0, ref.p, ref.v, ref.a, e_sched, bound)
        u, saturated = self._limit(signals[0])
        u_dot = None
        if self._jerk_ff:
            g_inv, j = self._gbar_inv, ref.j
            u_dot = [g_inv[0] * j[0], g_inv[1] * j[1], g_inv[2] * j[2]]
        q_des, omega_ff = thrust_vector_to_attitude(u, ref.yaw, u_dot)
        thrust = -(u[0] * r02 + u[1] * r12 + u[2] * r22)
        thrust = thrust if thrust > 0.0 else 0.0  # max(0.0, thrust) (NaN included) without the builtin's slow call
        al = self.allocation
        roll, pitch, yaw, _ = quadx_wrench(al.a, al.k, T0, T1, T2, T3)
        att = self.attitude.update(meas.q, meas.gyro, (roll, pitch, yaw), q_des, omega_ff, dt)
        torque_n, thrust_n = al.normalise(att.tau, thrust)
        return QuadStep(ActuatorCommand(torque_n, thrust_n), signals, law, att, x2dot_0, u_0, u, q_des, omega_ff,
                        thrust, saturated)
