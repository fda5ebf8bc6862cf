"""The px4 and se3 baselines for N vehicles at once equal N scalar controllers (one source, two shapes)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.autopilot.px4_control import (
    bodyz_to_attitude,
    constrain_xy,
    dcm_to_quat,
    limit_tilt,
    quat_between,
    quat_to_dcm,
)
from spgc_drone.control.batch import BatchReference
from spgc_drone.control.config import ControllerConfig
from spgc_drone.control.quad import Reference, VehicleMeasurement
from spgc_drone.evaluation.baseline import PX4Baseline
from spgc_drone.evaluation.se3 import SE3Controller

N = 6
vec = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)


def _unit(v):
    v = np.asarray(v, float)
    n = np.linalg.norm(v)
    return v / n if n > 1e-3 else np.array([0.0, 0.0, 1.0])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(vec, vec, st.floats(-math.pi, math.pi), st.floats(0.1, 4.0)), min_size=1, max_size=5))
def test_geometry_on_columns_equals_each_vector_alone(cases):
    U = np.array([_unit(a) for a, _, _, _ in cases]).T  # (3, N)
    V = np.array([_unit(b) for _, b, _, _ in cases]).T
    yaw = np.array([c[2] for c in cases])
    vmax = 2.0
    got = [quat_between(U, V), limit_tilt(U, (0.0, 0.0, 1.0), 0.6), bodyz_to_attitude(U, yaw),
           constrain_xy(U[:2] * 2, V[:2] * 2, vmax)]
    for i in range(len(cases)):
        want = [quat_between(U[:, i], V[:, i]), limit_tilt(U[:, i], (0.0, 0.0, 1.0), 0.6),
                bodyz_to_attitude(U[:, i], yaw[i]), constrain_xy(U[:2, i] * 2, V[:2, i] * 2, vmax)]
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g[..., i], w, rtol=1e-12, atol=1e-12)
    # The rotation of the attitude has the asked body z axis; dcm_to_quat inverts quat_to_dcm (up to sign).
    q = bodyz_to_attitude(U, yaw)
    # Through a quaternion the axis keeps about sqrt(machine eps) near a horizontal body z (6e-8 seen).
    np.testing.assert_allclose(quat_to_dcm(q)[:, 2], U, atol=1e-6)
    q2 = dcm_to_quat(quat_to_dcm(q))
    np.testing.assert_allclose(np.abs(np.sum(q2 * q, axis=0)), 1.0, atol=1e-9)


def _samples(rng, k):
    """k measurement/reference samples for N vehicles near hover, with some tilt and spread."""
    out = []
    for j in range(k):
        p = rng.normal(0, 0.3, (N, 3))
        q = rng.normal(0, 0.15, (N, 4))
        q[:, 0] = 1.0
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        meas = SimpleNamespace(t=0.001 * j, p=p, v=rng.normal(0, 0.5, (N, 3)), q=q, gyro=rng.normal(0, 0.5, (N, 3)))
        ref = BatchReference(p=rng.normal(0, 0.3, (N, 3)), v=rng.normal(0, 0.5, (N, 3)), a=rng.normal(0, 2.0, (N, 3)),
                             j=rng.normal(0, 5.0, (N, 3)), yaw=rng.uniform(-3, 3, N))
        out.append((meas, ref))
    return out


def _scalar(meas, ref, i):
    m = VehicleMeasurement(t=meas.t, p=meas.p[i].tolist(), v=meas.v[i].tolist(), q=meas.q[i].tolist(),
                           gyro=meas.gyro[i].tolist(), accel=[0.0, 0.0, -9.8], rotor_speed=[0.0] * 4)
    r = Reference(p=ref.p[i].tolist(), v=ref.v[i].tolist(), a=ref.a[i].tolist(), j=ref.j[i].tolist(),
                  yaw=float(ref.yaw[i]))
    return m, r


def _compare(batch, scalars, samples):
    for meas, ref in samples:
        got = batch.update_batch(meas, ref)
        for i, c in enumerate(scalars):
            want = c.update(*_scalar(meas, ref, i))
            np.testing.assert_allclose(got.torque[i], want.command.torque, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(got.thrust_norm[i], want.command.thrust, rtol=1e-9, atol=1e-12)
            assert bool(got.saturated[i]) == want.saturated
            assert bool(got.violation[i]) == want.position.violation


def test_px4_baseline_for_n_vehicles_equals_n_scalar_baselines():
    vehicle = ControllerConfig().vehicle
    lo = np.full((N, 3), 0.2)
    hi = np.linspace(0.1, 0.6, N)[:, None] * np.ones(3)
    samples = _samples(np.random.default_rng(1), 40)  # several position-loop periods: the integrators run
    batch = PX4Baseline(vehicle, lo, hi, 1000.0, n=N)
    scalars = [PX4Baseline(vehicle, lo[i], hi[i], 1000.0) for i in range(N)]
    _compare(batch, scalars, samples)
    assert np.any(batch.cascade._vel_int != 0.0)


def test_se3_for_n_vehicles_equals_n_scalar_controllers():
    vehicle = ControllerConfig().vehicle
    lo = np.full((N, 3), 0.2)
    hi = np.full((N, 3), 0.3)
    samples = _samples(np.random.default_rng(2), 10)
    batch = SE3Controller(vehicle, lo, hi)
    scalars = [SE3Controller(vehicle, lo[i], hi[i]) for i in range(N)]
    _compare(batch, scalars, samples)
    assert np.ptp(batch._f_prev) > 0  # per-vehicle state kept apart
