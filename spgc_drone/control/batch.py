"""The drone's SP-PGC controller for N vehicles at once: control.quad.SPGCQuadController, vectorised.

The same law, term for term and in the same order of operations (so one vehicle here equals the scalar
controller to rounding; tests/test_batch_control.py checks it): the incremental estimator of (5)-(8) with its
Butterworth filters, the position law (16)-(22) with the guard and the stiffness cap of
spgc_drone.control.position, the thrust-vector limit, the attitude target with jerk feed-forward and the INDI
attitude loop. The barrier itself is spgc_drone.control.blf.barrier_terms, which is plain arithmetic and
takes arrays.

All vehicles share one ControllerConfig (gains, nominal vehicle) and rate; the bounds eps_lo, eps_hi may
differ per vehicle. Arrays are (N, 3) per vehicle and axis, (N,) per vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from spgc_drone.control.attitude import AttitudeOutput, indi_terms, lead_step, thrust_vector_to_attitude
from spgc_drone.control.config import AttitudeGains, ControllerConfig, NominalVehicle
from spgc_drone.control.filters import BatchButterworth2
from spgc_drone.control.position import SPGCController, SPGCOutput, apply_pinv, law_terms
from spgc_drone.control.quad import MIN_THRUST_FRACTION, complementary_step, position_gains
from spgc_drone.geometry import (
    ARRAY,
    lever,
    normalisation_scales,
    quadx_wrench,
    quat_conj,
    quat_mul,
    quat_to_rot,
    rot_to_quat_batch,  # noqa: F401  (re-exported: the batch's public name)
)


@dataclass
class BatchReference:
    """p_d and its first three derivatives (N, 3) at one instant for N vehicles, and the headings (N,)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    yaw: np.ndarray | float = 0.0


@dataclass
class BatchStep(SPGCOutput):
    """One control step of N vehicles: the law's signals of SPGCOutput, (N, 3) each (u before the limit;
    violation (N,) bool), the normalised command and what the harness and the log use."""

    torque: np.ndarray  # (N, 3) normalised roll, pitch, yaw torque in [-1, 1]
    thrust_norm: np.ndarray  # (N,) normalised thrust in [0, 1]
    x2dot_0: np.ndarray
    u_0: np.ndarray
    u_applied: np.ndarray  # (N, 3) after the limit
    q_des: np.ndarray  # (N, 4)
    omega_ff: np.ndarray
    thrust: np.ndarray  # (N,) N
    tau: np.ndarray  # (N, 3) N m
    saturated: np.ndarray  # (N,) bool


def thrust_vector_to_attitude_batch(u: np.ndarray, yaw, u_dot: np.ndarray | None):
    """attitude.thrust_vector_to_attitude for (3, N) u: (q_des (4, N), omega_ff (3, N))."""
    q_des, omega_ff = thrust_vector_to_attitude(u, yaw, u_dot, ARRAY)
    return q_des, np.stack(omega_ff)


class BatchSPGCQuadController:
    """SPGCQuadController for N vehicles: ``update(measurement, reference) -> BatchStep``.

    ``measurement`` is anything with (N, k) arrays p, v, q, gyro, accel, rotor_speed (sim.physics.batch's
    BatchMeasurement, or a stack of what MAVLink carries); eps_lo, eps_hi are (N, 3) or (3,) (m).
    """

    def __init__(
        self,
        config: ControllerConfig,
        eps_lo: ArrayLike,
        eps_hi: ArrayLike,
        rate_hz: float,
        n: int | None = None,
    ) -> None:
        lo = np.atleast_2d(np.asarray(eps_lo, float))
        hi = np.atleast_2d(np.asarray(eps_hi, float))
        n = n if n is not None else max(lo.shape[0], hi.shape[0])
        lo = np.broadcast_to(lo, (n, 3)).copy()
        hi = np.broadcast_to(hi, (n, 3)).copy()
        self.n = n
        self.config = config
        self.vehicle = config.vehicle
        self.rate_hz = rate_hz
        pg = config.position
        # Validation and the pinv of gbar come from the scalar controller, built once per distinct bound.
        scalar: dict[tuple, SPGCController] = {}
        caps = np.zeros((n, 2, 3))
        rec_caps = np.zeros((n, 2, 3))
        for i in range(n):
            key = (*lo[i].tolist(), *hi[i].tolist())
            if key not in scalar:
                scalar[key] = SPGCController(position_gains(config, lo[i], hi[i], rate_hz))
            ctrl = scalar[key]
            for ax, cap in enumerate(ctrl.caps):
                caps[i, :, ax] = cap if cap is not None else (-np.inf, np.inf)
            for ax, (c_lo, c_hi) in enumerate(ctrl.recovery_caps):
                rec_caps[i, :, ax] = c_lo, c_hi
        first = next(iter(scalar.values()))
        self.gains = first.gains
        self.gbar_pinv = first.gbar_pinv
        self._pinv_rows = [list(map(float, row)) for row in self.gbar_pinv]
        f = pg.design_fraction
        self.eps_lo = f * lo  # what the law uses (position_gains scales by design_fraction)
        self.eps_hi = f * hi
        self.L1 = np.asarray(pg.L1, float)
        self.L2 = np.asarray(pg.L2, float)
        self.K1 = np.asarray(pg.K1, float)
        self.barrier = bool(pg.barrier)
        cap = first.gains.P_max  # the loop-derived cap when the configuration asks for one
        self.P_max = float(cap) if cap is not None else 0.0
        self.capped = self.barrier and cap is not None
        fc = pg.barrier_filter_hz
        self._sched_alpha = 1.0 - np.exp(-2.0 * np.pi * fc / rate_hz) if fc else None
        self._e_sched: np.ndarray | None = None
        self.cap_lo, self.cap_hi = caps[:, 0, :], caps[:, 1, :]
        self.P_recover = first.P_recover  # SPGCController's recovery of an uncapped barrier, per vehicle and axis
        self.rec_lo, self.rec_hi = rec_caps[:, 0, :], rec_caps[:, 1, :]
        self.recovering = np.zeros((n, 3), bool)
        cut = pg.accel_filter_hz
        self._fx = BatchButterworth2(cut, rate_hz, (n, 3)) if cut else None
        self._fu = BatchButterworth2(cut, rate_hz, (n, 3)) if cut else None
        self._started = False
        self.dt = 1.0 / rate_hz
        self.attitude = BatchINDIAttitude(config.attitude, self.vehicle, rate_hz, n)
        v = self.vehicle
        self.a = lever(v.arm_length)
        self.k_yaw = v.yaw_torque_per_thrust
        rp, yaw, self.thrust_scale = normalisation_scales(self.a, self.k_yaw, v.rotor_thrust_max)
        self.torque_scale = np.array([rp, rp, yaw])
        self._gbar_inv = np.array([1.0 / g for g in pg.gbar])
        self._u_max = 0.95 * self.thrust_scale
        self._u_up_min = MIN_THRUST_FRACTION * v.mass * v.gravity

    def _estimate(self, x2dot: np.ndarray, u_real: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """IncrementalEstimator.update: x2dot_0, u_0 through the same filter (eq. 6)."""
        if self._fx is None:
            return x2dot, u_real
        if not self._started:
            self._fx.reset(x2dot)
            self._fu.reset(u_real)
            self._started = True
            return x2dot, u_real
        return self._fx.update(x2dot), self._fu.update(u_real)

    def _schedule_error(self, x1, x2, p_d, v_d) -> np.ndarray:
        """SPGCQuadController._schedule_error: e1 through the complementary filter."""
        e = x1 - p_d
        if self._e_sched is None:
            self._e_sched = e
            return e
        self._e_sched = complementary_step(self._e_sched, e, x2 - v_d, 1.0 / self.rate_hz, self._sched_alpha)
        return self._e_sched

    def _position(self, x1, x2, x2dot_0, u_0, p_d, v_d, a_d, e_sched=None):
        """SPGCController.update, eqs. (16)-(22): position.law_terms on (N, 3) arrays."""
        e = x1 - p_d
        cap = (self.cap_lo, self.cap_hi, self.P_max) if self.capped else None
        rec: np.ndarray | bool = False
        if self.P_recover is not None:
            s = e if e_sched is None else e_sched
            outside = ~((-self.eps_lo < e) & (e < self.eps_hi))
            rec = self.recovering = outside | (self.recovering & ~((self.rec_lo < s) & (s < self.rec_hi)))
            cap = (np.where(rec, np.inf, -np.inf), np.where(rec, -np.inf, np.inf), self.P_recover)  # held at P_recover
        with np.errstate(all="ignore"):
            w, z, zd, e2, P, inside, margin = law_terms(
                e, x2, v_d, a_d, x2dot_0, self.eps_lo, self.eps_hi, self.L1, self.K1, self.L2, self.barrier, cap,
                e_sched, ARRAY, rec)
        du = np.stack(apply_pinv(self._pinv_rows, list(w.T)), axis=1)
        return u_0 + du, du, e, e2, z, zd, P, margin, ~inside.all(axis=1)

    def _limit(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ux, uy, uz = u[:, 0], u[:, 1], u[:, 2]
        low = uz > -self._u_up_min
        uz = np.where(low, -self._u_up_min, uz)
        n = np.sqrt(ux * ux + uy * uy + uz * uz)
        big = n > self._u_max
        s = np.where(big, self._u_max / n, 1.0)
        out = np.stack(
            (np.where(big, ux * s, ux), np.where(big, uy * s, uy), np.where(big, uz * s, uz)), axis=1
        )
        return out, low | big

    def update(self, meas, ref: BatchReference) -> BatchStep:
        q = np.asarray(meas.q, float).T  # (4, N)
        R = quat_to_rot(q)
        f = np.asarray(meas.accel, float).T
        a_world = np.stack([R[i][0] * f[0] + R[i][1] * f[1] + R[i][2] * f[2] for i in range(3)], axis=1)
        a_world[:, 2] += self.vehicle.gravity
        ws = np.asarray(meas.rotor_speed, float).T
        T = self.vehicle.thrust_coeff * ws * ws  # (4, N)
        T_total = T[0] + T[1] + T[2] + T[3]
        u_real = np.stack((-R[0][2] * T_total, -R[1][2] * T_total, -R[2][2] * T_total), axis=1)
        x2dot_0, u_0 = self._estimate(a_world, u_real)
        x1, x2 = np.asarray(meas.p, float), np.asarray(meas.v, float)
        e_sched = None if self._sched_alpha is None else self._schedule_error(x1, x2, ref.p, ref.v)
        u, du, e1, e2, z, zd, P, margin, violation = self._position(
            x1, x2, x2dot_0, u_0, ref.p, ref.v, ref.a, e_sched
        )
        ul, saturated = self._limit(u)
        u_dot = (self._gbar_inv * ref.j).T if self.config.position.jerk_feedforward else None
        q_des, omega_ff = thrust_vector_to_attitude_batch(ul.T, ref.yaw, u_dot)
        thrust = np.maximum(0.0, -(ul[:, 0] * R[0][2] + ul[:, 1] * R[1][2] + ul[:, 2] * R[2][2]))
        tau_real = np.stack(quadx_wrench(self.a, self.k_yaw, *T)[:3], axis=1)
        att = self.attitude.update(q, np.asarray(meas.gyro, float).T, tau_real.T, q_des, omega_ff)
        tau = np.stack(att.tau, axis=1)
        torque_n = np.clip(tau / self.torque_scale, -1.0, 1.0)
        thrust_n = np.clip(thrust / self.thrust_scale, 0.0, 1.0)
        return BatchStep(
            torque=torque_n,
            thrust_norm=thrust_n,
            u=u,
            du=du,
            e1=e1,
            e2=e2,
            z=z,
            z_dot=zd,
            P=P,
            margin=margin,
            violation=violation,
            x2dot_0=x2dot_0,
            u_0=u_0,
            u_applied=ul,
            q_des=q_des.T,
            omega_ff=omega_ff.T,
            thrust=thrust,
            tau=tau,
            saturated=saturated,
        )


class BatchINDIAttitude:
    """INDIAttitude for N vehicles: (4, N) / (3, N) components at the design rate (indi_terms, lead_step: one law).

    The SP-PGC batch controller and the batched INDI position peer both fly it.
    """

    def __init__(self, gains: AttitudeGains, vehicle: NominalVehicle, rate_hz: float, n: int) -> None:
        self.Kp, self.Kd, self.J = gains.Kp, gains.Kd, vehicle.inertia
        self.dt = 1.0 / rate_hz
        self._gyro_f = BatchButterworth2(gains.gyro_filter_hz, rate_hz, (3, n))
        self._tau_f = BatchButterworth2(gains.gyro_filter_hz, rate_hz, (3, n))
        self._w_prev: np.ndarray | None = None
        self._tilt_limit = gains.tilt_accel_limit
        lead = gains.motor_lead_tau
        self._lead = None if lead is None else (float(vehicle.motor_tau), float(lead))
        self._lead_x = self._lead_y = np.zeros((2, n))

    def update(self, q, gyro, tau_realised, q_des, omega_ff, dt=None):
        gyro, tau_realised = np.asarray(gyro, float), np.array(tau_realised, float)
        first = self._w_prev is None
        if first:
            self._gyro_f.reset(gyro)
            self._tau_f.reset(tau_realised)
            self._w_prev = gyro
        wf = self._gyro_f.update(gyro)
        tau0 = self._tau_f.update(tau_realised)
        alpha_f = (wf - self._w_prev) * (1.0 / self.dt)
        self._w_prev = wf
        tau, alpha_des, err = indi_terms(quat_mul(quat_conj(q), q_des), gyro, omega_ff, tau0, alpha_f, self.Kp,
                                         self.Kd, self.J, self._tilt_limit, ARRAY)
        if self._lead is not None:
            x = np.array(tau[:2])
            if first:
                self._lead_x, self._lead_y = x, x
            else:
                y = lead_step(*self._lead, self.dt, x, self._lead_x, self._lead_y)
                self._lead_x, self._lead_y = x, y
                tau = (y[0], y[1], tau[2])
        return AttitudeOutput(tau=tau, alpha_des=alpha_des, alpha_f=tuple(alpha_f), att_error=err)
