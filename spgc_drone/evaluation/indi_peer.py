"""INDI position control with differential-flatness feed-forward (Tal and Karaman, IEEE TCST 29(3), 2021): a peer.

E. Tal and S. Karaman, "Accurate Tracking of Aggressive Quadrotor Trajectories Using Incremental Nonlinear
Dynamic Inversion and Differential Flatness". The law, in its own terms and this project's NED frames:

    a_ref = a_d + Kx (p_d - p) + Kv (v_d - v) + Ki int (p_d - p) dt        PD(+I) outer loop + acceleration FF
    tau_c = tau_f + (a_ref - a_f)                                          the INDI thrust-vector increment
    j_ref = j_d + kj [Kx (v_d - v) + Kv (a_d - a_f) + Ki (p_d - p)]        the jerk reference (kj = 1: d/dt a_ref)
    z_b   = -tau_c / |tau_c|,  heading yaw_d                              attitude from the thrust vector (flatness)
    Omega_ref from d/dt z_b = -(I - z_b z_b') j_ref / |tau_c|             angular-rate feed-forward (flatness)
    tau   = tau_0f + J (alpha_ref - Omega_dot_f)                          INDI on the attitude

tau_c is the specific thrust vector (N/kg, the thrust per unit mass along -z_b); a_f is the measured linear
acceleration (accelerometer rotated to NED plus gravity) and tau_f the realised specific thrust (measured rotor
speeds times the nominal thrust coefficient, along the measured body axis), both through the *same* low-pass
filter so the increment compares signals of equal delay. The paper's angular-acceleration feed-forward from snap
is left out: the planner's references here carry p, v, a, j only (the attitude loop then sees Omega_dot_ref =
0, as in the project's own SP-PGC). The collective thrust is the commanded vector's projection on the current
body axis.

This reuses the project's pieces rather than copying them: the one-step-backward pair (a_f, tau_f) is
spgc_drone.control.estimator.IncrementalEstimator (Butterworth2 filters on the samples' own intervals), the
attitude target and its rate feed-forward come from spgc_drone.control.attitude.thrust_vector_to_attitude, and
the attitude loop is spgc_drone.control.attitude.INDIAttitude. With Ki = 0 and Kx = 1 + L2 (L1 + K1),
Kv = L1 + K1 + L2 this is exactly ``spgc-no-barrier`` (P = I), apart from the feedback terms of j_ref; the
default gains below are that linearisation (37 s^-2, 12 s^-1), so the untuned peer and the ablation start from
the same point and the tuned peer (spgc_drone.evaluation.tuning) is what an INDI user would fly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from spgc_drone.control.attitude import INDIAttitude, QuadAllocation, thrust_vector_to_attitude
from spgc_drone.control.config import AttitudeGains, NominalVehicle
from spgc_drone.control.estimator import IncrementalEstimator
from spgc_drone.control.quad import ActuatorCommand, Reference, VehicleMeasurement, sample_interval
from spgc_drone.control.rotation import quat_to_rot
from spgc_drone.evaluation.plugin import TrackStep, track_output

MIN_UP_FRACTION = 0.2
"""The commanded thrust keeps at least this fraction of the weight upward (no commanded free fall)."""


@dataclass(frozen=True)
class INDIPeerGains:
    """Outer loop Kx (1/s^2), Kv (1/s), Ki (1/s^3) per axis; ``i_limit`` bounds Ki int e (m/s^2); the filter
    cutoff of the (a_f, tau_f) pair (Hz); ``kj`` the weight of the feedback part of j_ref (0: the reference's
    jerk only, 1: the whole derivative of a_ref); and the INDI attitude loop's gains (spgc_drone.control.config).

    kj defaults to 0: with kj = 1 and the default gains, 3 of 8 random certified worlds (world seeds
    10000-10007, 4 s of each plan, certified_200's uncertainty mix: motor lag 20-50 ms against the assumed 30)
    lost control, the feedback jerk turning the attitude target faster than those motors follow; the tuner
    searches kj in [0, 1]."""

    kx: tuple[float, float, float] = (37.0, 37.0, 37.0)
    kv: tuple[float, float, float] = (12.0, 12.0, 12.0)
    ki: tuple[float, float, float] = (0.0, 0.0, 0.0)
    i_limit: float = 3.0
    accel_filter_hz: float = 25.0
    kj: float = 0.0
    attitude: AttitudeGains = field(default_factory=AttitudeGains)


def indi_gains_from_dict(values: dict) -> INDIPeerGains:
    """INDIPeerGains from a flat mapping (a tuned-gains file): scalars broadcast to the three axes;
    ``att_kp``/``att_kd`` set roll and pitch of the attitude loop (yaw keeps its default), ``filter_hz`` sets
    both the acceleration and the gyro filter."""
    g = INDIPeerGains()
    kw: dict = {}
    for name in ("kx", "kv", "ki"):
        if name in values:
            v = values[name]
            kw[name] = tuple(float(x) for x in v) if isinstance(v, list | tuple) else (float(v),) * 3
    for name in ("i_limit", "kj"):
        if name in values:
            kw[name] = float(values[name])
    att = g.attitude
    if "att_kp" in values:
        kp = float(values["att_kp"])
        att = replace(att, Kp=(kp, kp, att.Kp[2]))
    if "att_kd" in values:
        kd = float(values["att_kd"])
        att = replace(att, Kd=(kd, kd, att.Kd[2]))
    if "filter_hz" in values:
        fc = float(values["filter_hz"])
        kw["accel_filter_hz"] = fc
        att = replace(att, gyro_filter_hz=fc)
    return replace(g, attitude=att, **kw)


class INDIPositionPeer:
    """Tal and Karaman's INDI position + attitude controller: ``update(measurement, reference) -> TrackStep``."""

    def __init__(self, vehicle: NominalVehicle, eps_lo, eps_hi, rate_hz: float,
                 gains: INDIPeerGains | None = None) -> None:
        g = self.gains = gains or INDIPeerGains()
        for name in ("kx", "kv"):
            if min(getattr(g, name)) <= 0.0:
                raise ValueError(f"INDIPeerGains.{name} must be > 0 on every axis, got {getattr(g, name)}")
        if min(g.ki) < 0.0:
            raise ValueError(f"INDIPeerGains.ki must be >= 0 on every axis, got {g.ki}")
        self.vehicle = vehicle
        self.allocation = QuadAllocation(vehicle)
        self.estimator = IncrementalEstimator(3, 3, rate_hz, g.accel_filter_hz)
        self.attitude = INDIAttitude(g.attitude, vehicle, rate_hz)
        self._kx, self._kv, self._ki = list(g.kx), list(g.kv), list(g.ki)
        self._int = [0.0, 0.0, 0.0]  # int (p_d - p) dt, m s
        self._dt_nominal = 1.0 / rate_hz
        self._t_prev: float | None = None
        self._tau_max = 0.95 * self.allocation.thrust_scale / vehicle.mass  # specific thrust, N/kg
        self._tau_up_min = MIN_UP_FRACTION * vehicle.gravity
        self.eps_lo = np.asarray(eps_lo, float)
        self.eps_hi = np.asarray(eps_hi, float)

    def _measured(self, meas: VehicleMeasurement, R) -> tuple[list[float], list[float], list[float]]:
        """a (NED, m/s^2) from the accelerometer, the realised specific thrust vector (N/kg) and rotor thrusts."""
        f = meas.accel
        a = [R[i][0] * f[0] + R[i][1] * f[1] + R[i][2] * f[2] for i in range(3)]
        a[2] += self.vehicle.gravity
        k = self.vehicle.thrust_coeff
        T = [k * float(w) * float(w) for w in meas.rotor_speed]
        s = (T[0] + T[1] + T[2] + T[3]) / self.vehicle.mass
        return a, [-R[0][2] * s, -R[1][2] * s, -R[2][2] * s], T

    def _limit(self, tau: list[float]) -> tuple[list[float], bool]:
        """Keep the specific thrust vector achievable: a minimum upward part, at most the rotors' total."""
        saturated = False
        if tau[2] > -self._tau_up_min:  # NED: upward thrust has negative z
            tau[2], saturated = -self._tau_up_min, True
        n = math.sqrt(tau[0] * tau[0] + tau[1] * tau[1] + tau[2] * tau[2])
        if n > self._tau_max:
            s = self._tau_max / n
            tau, saturated = [x * s for x in tau], True
        return tau, saturated

    def update(self, meas: VehicleMeasurement, ref: Reference) -> TrackStep:
        dt = sample_interval(float(meas.t), self._t_prev, self._dt_nominal)
        self._t_prev = float(meas.t)
        R = quat_to_rot(meas.q)
        a_meas, tau_meas, T = self._measured(meas, R)
        a_f, tau_f = self.estimator.update(a_meas, tau_meas, dt)
        tau_c = [0.0, 0.0, 0.0]
        j_ref = [0.0, 0.0, 0.0]
        lim, kj = self.gains.i_limit, self.gains.kj
        for i in range(3):
            ep = float(ref.p[i]) - float(meas.p[i])
            ev = float(ref.v[i]) - float(meas.v[i])
            ki = self._ki[i]
            if ki > 0.0:  # the integral is clamped so that Ki int e stays within i_limit (anti-windup)
                self._int[i] = min(max(self._int[i] + ep * dt, -lim / ki), lim / ki)
            a_ref = float(ref.a[i]) + self._kx[i] * ep + self._kv[i] * ev + ki * self._int[i]
            tau_c[i] = tau_f[i] + (a_ref - a_f[i])
            j_ref[i] = float(ref.j[i])
            if kj:
                j_ref[i] += kj * (self._kx[i] * ev + self._kv[i] * (float(ref.a[i]) - a_f[i]) + ki * ep)
        tau_c, saturated = self._limit(tau_c)
        m = self.vehicle.mass
        u = [m * x for x in tau_c]
        q_des, omega_ff = thrust_vector_to_attitude(u, ref.yaw, [m * x for x in j_ref])
        thrust = max(0.0, -(u[0] * R[0][2] + u[1] * R[1][2] + u[2] * R[2][2]))
        tau_real, _ = self.allocation.wrench(T)
        att = self.attitude.update(meas.q, meas.gyro, tau_real, q_des, omega_ff, dt)
        torque_n, thrust_n = self.allocation.normalise(att.tau, thrust)
        return TrackStep(ActuatorCommand(torque_n, thrust_n), track_output(meas.p, ref.p, self.eps_lo, self.eps_hi),
                         saturated)
