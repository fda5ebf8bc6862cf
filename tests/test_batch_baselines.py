"""The px4, se3 and INDI-peer baselines for N vehicles at once equal N scalar controllers (one source, two shapes)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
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


def _compare(batch, scalars, samples, scalar_of=None):
    """Each vehicle of the batch against its scalar twin, sample by sample; the last batched output."""
    scalar_of = scalar_of or _scalar
    got = None
    for meas, ref in samples:
        got = batch.update_batch(meas, ref)
        for i, c in enumerate(scalars):
            want = c.update(*scalar_of(meas, ref, i))
            np.testing.assert_allclose(got.torque[i], want.command.torque, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(got.thrust_norm[i], want.command.thrust, rtol=1e-9, atol=1e-12)
            assert bool(got.saturated[i]) == want.saturated
            assert bool(got.violation[i]) == want.position.violation
    return got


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


def _indi_samples(rng, k):
    """_samples with what the INDI peer also reads: an accelerometer near -g and rotor speeds near hover."""
    out = []
    for meas, ref in _samples(rng, k):
        meas.accel = rng.normal(0, 1.0, (N, 3)) + np.array([0.0, 0.0, -9.8])
        meas.rotor_speed = rng.uniform(500.0, 900.0, (N, 4))
        out.append((meas, ref))
    return out


def _indi_scalar(meas, ref, i):
    m, r = _scalar(meas, ref, i)
    m.accel, m.rotor_speed = meas.accel[i].tolist(), meas.rotor_speed[i].tolist()
    return m, r


@pytest.mark.parametrize("gains", ["default", "tuned", "lead"])
def test_indi_peer_for_n_vehicles_equals_n_scalar_peers(gains):
    from spgc_drone.control.config import FAST_ATTITUDE
    from spgc_drone.evaluation.gains import load_gains, tuned_file
    from spgc_drone.evaluation.indi_peer import INDIPeerGains, INDIPositionPeer, indi_gains_from_dict

    # tuned: the shipped file (Ki > 0 and kj > 0: the integral and the feedback jerk run); lead: the attitude
    # loop's motor-inverse lead and tilt priority on, the integral clamped (small i_limit).
    g = {"default": INDIPeerGains(), "tuned": indi_gains_from_dict(load_gains(tuned_file("indi"))[1]),
         "lead": INDIPeerGains(ki=(30.0, 30.0, 30.0), i_limit=0.01, kj=1.0, attitude=FAST_ATTITUDE)}[gains]
    vehicle = ControllerConfig().vehicle
    lo = np.full((N, 3), 0.2)
    hi = np.linspace(0.1, 0.6, N)[:, None] * np.ones(3)
    samples = _indi_samples(np.random.default_rng(3), 30)
    batch = INDIPositionPeer(vehicle, lo, hi, 1000.0, g, n=N)
    scalars = [INDIPositionPeer(vehicle, lo[i], hi[i], 1000.0, g) for i in range(N)]
    got = _compare(batch, scalars, samples, _indi_scalar)
    assert np.ptp(batch._int[0]) > 0 if max(g.ki) > 0 else not np.any(batch._int[0])  # per-vehicle integrals
    assert not np.all(np.abs(got.torque) == 1.0)  # not every command clipped: the comparison saw the law


def test_indi_peer_update_batch_needs_n():
    from spgc_drone.evaluation.indi_peer import INDIPositionPeer

    peer = INDIPositionPeer(ControllerConfig().vehicle, np.full(3, 0.2), np.full(3, 0.2), 1000.0)
    meas, ref = _indi_samples(np.random.default_rng(4), 1)[0]
    with pytest.raises(ValueError, match="built with n"):
        peer.update_batch(meas, ref)
