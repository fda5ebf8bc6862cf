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

from dataclasses import dataclass, field, replace

import numpy as np

from spgc_drone.control.attitude import (
    INDIAttitude,
    QuadAllocation,
    thrust_vector_to_attitude,
)
from spgc_drone.control.batch import BatchINDIAttitude
from spgc_drone.control.config import AttitudeGains, NominalVehicle
from spgc_drone.control.estimator import IncrementalEstimator
from spgc_drone.control.filters import BatchButterworth2
from spgc_drone.control.quad import ActuatorCommand, Reference, VehicleMeasurement, sample_interval
from spgc_drone.control.rotation import quat_to_rot
from spgc_drone.evaluation.plugin import BatchCommand, TrackStep, batch_violation, track_output
from spgc_drone.geometry import ARRAY, SCALAR, Elementwise, quadx_wrench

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


def position_terms(ep, ev, a_d, j_d, a_f, tau_f, integral, g: INDIPeerGains, dt: float, ops: Elementwise):
    """The outer loop and the thrust-vector increment, per axis: (tau_c, j_ref, integral).

    a_ref = a_d + Kx e_p + Kv e_v + Ki int e_p,  tau_c = tau_f + (a_ref - a_f),
    j_ref = j_d + kj [Kx e_v + Kv (a_d - a_f) + Ki e_p]; the integral is clamped so that Ki int e_p stays within
    i_limit (anti-windup). Each argument is a 3-sequence of floats (one vehicle, ops = SCALAR) or of (N,)
    arrays (N vehicles, ops = ARRAY): the same arithmetic in the same order for both.
    """
    tau_c, j_ref, out_int = [], [], []
    lim, kj = g.i_limit, g.kj
    for i in range(3):
        ki = g.ki[i]
        s = integral[i]
        if ki > 0.0:
            s = ops.minimum(ops.maximum(s + ep[i] * dt, -lim / ki), lim / ki)
        a_ref = a_d[i] + g.kx[i] * ep[i] + g.kv[i] * ev[i] + ki * s
        tau_c.append(tau_f[i] + (a_ref - a_f[i]))
        j = j_d[i]
        if kj:
            j = j + kj * (g.kx[i] * ev[i] + g.kv[i] * (a_d[i] - a_f[i]) + ki * ep[i])
        j_ref.append(j)
        out_int.append(s)
    return tau_c, j_ref, out_int


def limit_thrust(tau, up_min: float, tau_max: float, ops: Elementwise):
    """Keep the specific thrust vector achievable: at least ``up_min`` upward (NED: negative z), at most
    ``tau_max`` in norm. (tau, saturated); floats or (N,) arrays per component."""
    low = tau[2] > -up_min
    t2 = ops.where(low, -up_min, tau[2])
    n = ops.sqrt(tau[0] * tau[0] + tau[1] * tau[1] + t2 * t2)
    big = n > tau_max
    s = ops.where(big, tau_max / n, 1.0)
    return [ops.where(big, tau[0] * s, tau[0]), ops.where(big, tau[1] * s, tau[1]), ops.where(big, t2 * s, t2)], \
        low | big


def measured(R, f, w, vehicle: NominalVehicle):
    """a (NED, m/s^2) from the accelerometer f, the realised specific thrust vector (N/kg) from the rotor
    speeds w, and the rotor thrusts; R the attitude's rotation, components floats or (N,) arrays."""
    a = [R[i][0] * f[0] + R[i][1] * f[1] + R[i][2] * f[2] for i in range(3)]
    a[2] = a[2] + vehicle.gravity
    k = vehicle.thrust_coeff
    T = [k * w[0] * w[0], k * w[1] * w[1], k * w[2] * w[2], k * w[3] * w[3]]
    s = (T[0] + T[1] + T[2] + T[3]) / vehicle.mass
    return a, [-R[0][2] * s, -R[1][2] * s, -R[2][2] * s], T


class _BatchEstimator:
    """IncrementalEstimator for (3, N) components at the design rate: both signals through one filter."""

    def __init__(self, rate_hz: float, cutoff_hz: float | None, n: int) -> None:
        self._fx = BatchButterworth2(cutoff_hz, rate_hz, (3, n)) if cutoff_hz else None
        self._fu = BatchButterworth2(cutoff_hz, rate_hz, (3, n)) if cutoff_hz else None
        self._started = False

    def update(self, x2dot, u_realised, dt=None):
        x, u = np.array(x2dot, float), np.array(u_realised, float)
        if self._fx is None or self._fu is None:
            return x, u
        if not self._started:
            self._started = True
            self._fx.reset(x)
            self._fu.reset(u)
            return x, u
        return self._fx.update(x), self._fu.update(u)


class INDIPositionPeer:
    """Tal and Karaman's INDI position + attitude controller: ``update(measurement, reference) -> TrackStep``.

    With ``n``: N vehicles at once, ``update_batch(measurement (N, k) fields, reference (N, 3) fields) ->
    BatchCommand``, the same law (position_terms, limit_thrust, measured, thrust_vector_to_attitude,
    indi_terms) on (N,) arrays per component, stepped at the design rate; eps_lo, eps_hi then (N, 3) or (3,).
    """

    def __init__(self, vehicle: NominalVehicle, eps_lo, eps_hi, rate_hz: float,
                 gains: INDIPeerGains | None = None, n: int | None = None) -> None:
        g = self.gains = gains or INDIPeerGains()
        for name in ("kx", "kv"):
            if min(getattr(g, name)) <= 0.0:
                raise ValueError(f"INDIPeerGains.{name} must be > 0 on every axis, got {getattr(g, name)}")
        if min(g.ki) < 0.0:
            raise ValueError(f"INDIPeerGains.ki must be >= 0 on every axis, got {g.ki}")
        self.vehicle = vehicle
        self.allocation = QuadAllocation(vehicle)
        self.n = n
        self._dt_nominal = 1.0 / rate_hz
        self._t_prev: float | None = None
        self._tau_max = 0.95 * self.allocation.thrust_scale / vehicle.mass  # specific thrust, N/kg
        self._tau_up_min = MIN_UP_FRACTION * vehicle.gravity
        self.estimator: IncrementalEstimator | _BatchEstimator
        self.attitude: INDIAttitude | BatchINDIAttitude
        if n is None:
            self.estimator = IncrementalEstimator(3, 3, rate_hz, g.accel_filter_hz)
            self.attitude = INDIAttitude(g.attitude, vehicle, rate_hz)
            self._int: list = [0.0, 0.0, 0.0]  # int (p_d - p) dt, m s
            self.eps_lo = np.asarray(eps_lo, float)
            self.eps_hi = np.asarray(eps_hi, float)
        else:
            self.estimator = _BatchEstimator(rate_hz, g.accel_filter_hz, n)
            self.attitude = BatchINDIAttitude(g.attitude, vehicle, rate_hz, n)
            self._int = [np.zeros(n), np.zeros(n), np.zeros(n)]
            self.eps_lo = np.broadcast_to(np.asarray(eps_lo, float), (n, 3)).copy()
            self.eps_hi = np.broadcast_to(np.asarray(eps_hi, float), (n, 3)).copy()
        a = self.allocation
        self._torque_scale = np.asarray(a.torque_scale, float)[:, None]

    def _step(self, q, p, v, gyro, accel, w, p_d, v_d, a_d, j_d, yaw, dt: float, ops: Elementwise):
        """One step on components (floats, or (N,) arrays): (torque (N m), thrust (N), saturated)."""
        R = quat_to_rot(q)
        a_meas, tau_meas, T = measured(R, accel, w, self.vehicle)
        a_f, tau_f = self.estimator.update(a_meas, tau_meas, dt)
        ep = [p_d[i] - p[i] for i in range(3)]
        ev = [v_d[i] - v[i] for i in range(3)]
        tau_c, j_ref, self._int = position_terms(ep, ev, a_d, j_d, a_f, tau_f, self._int, self.gains, dt, ops)
        tau_c, saturated = limit_thrust(tau_c, self._tau_up_min, self._tau_max, ops)
        m = self.vehicle.mass
        u = [m * x for x in tau_c]
        q_des, omega_ff = thrust_vector_to_attitude(u, yaw, [m * x for x in j_ref], ops)
        thrust = ops.maximum(0.0, -(u[0] * R[0][2] + u[1] * R[1][2] + u[2] * R[2][2]))
        tau_real = quadx_wrench(self.allocation.a, self.allocation.k, *T)[:3]
        att = self.attitude.update(q, gyro, tau_real, q_des, omega_ff, dt)
        return att.tau, thrust, saturated

    def update(self, meas: VehicleMeasurement, ref: Reference) -> TrackStep:
        dt = sample_interval(float(meas.t), self._t_prev, self._dt_nominal)
        self._t_prev = float(meas.t)
        fl = [float(x) for x in meas.gyro]
        tau, thrust, saturated = self._step(
            meas.q, [float(x) for x in meas.p], [float(x) for x in meas.v], fl, meas.accel,
            [float(x) for x in meas.rotor_speed], [float(x) for x in ref.p], [float(x) for x in ref.v],
            [float(x) for x in ref.a], [float(x) for x in ref.j], ref.yaw, dt, SCALAR)
        torque_n, thrust_n = self.allocation.normalise(tau, thrust)
        return TrackStep(ActuatorCommand(torque_n, thrust_n), track_output(meas.p, ref.p, self.eps_lo, self.eps_hi),
                         saturated)

    def update_batch(self, meas, ref) -> BatchCommand:
        """N vehicles at once (built with ``n``): measurement fields (N, k), reference fields (N, 3)."""
        if self.n is None:
            raise ValueError("INDIPositionPeer.update_batch needs a peer built with n (the number of vehicles)")
        arr = np.asarray
        yaw = np.broadcast_to(arr(ref.yaw, float), (self.n,))
        tau, thrust, saturated = self._step(
            arr(meas.q, float).T, arr(meas.p, float).T, arr(meas.v, float).T, arr(meas.gyro, float).T,
            arr(meas.accel, float).T, arr(meas.rotor_speed, float).T, arr(ref.p, float).T, arr(ref.v, float).T,
            arr(ref.a, float).T, arr(ref.j, float).T, yaw, self._dt_nominal, ARRAY)
        torque_n = np.clip(np.array(tau) / self._torque_scale, -1.0, 1.0)
        thrust_n = np.clip(thrust / self.allocation.thrust_scale, 0.0, 1.0)
        return BatchCommand(torque_n.T, thrust_n, batch_violation(meas.p, ref.p, self.eps_lo, self.eps_hi),
                            np.asarray(saturated))
