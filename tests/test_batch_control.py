"""The batched SP-PGC drone controller against SPGCQuadController on the same inputs."""

import numpy as np
import pytest

from spgc_drone.control.batch import BatchReference, BatchSPGCQuadController, rot_to_quat_batch
from spgc_drone.control.config import controller_preset
from spgc_drone.control.quad import Reference, SPGCQuadController, VehicleMeasurement
from spgc_drone.control.rotation import quat_to_rot, rot_to_quat


class _Meas:
    def __init__(self, **kw):
        self.__dict__.update(kw)


def _random_inputs(rng, n, k, err_scale):
    """k samples of n vehicles' measurements and references; errors up to err_scale (m) around p_d."""
    out = []
    q = rng.standard_normal((n, 4)) * np.array([1.0, 0.1, 0.1, 0.3])
    q[:, 0] = np.abs(q[:, 0]) + 1.0
    for _ in range(k):
        q = q + 0.01 * rng.standard_normal((n, 4))
        qn = q / np.linalg.norm(q, axis=1, keepdims=True)
        p_d = rng.uniform(-3, 3, (n, 3))
        meas = _Meas(
            p=p_d + err_scale * rng.uniform(-1, 1, (n, 3)),
            v=rng.standard_normal((n, 3)),
            q=qn,
            gyro=0.5 * rng.standard_normal((n, 3)),
            accel=np.array([0.0, 0.0, -9.81]) + rng.standard_normal((n, 3)),
            rotor_speed=rng.uniform(500.0, 900.0, (n, 4)),
        )
        ref = BatchReference(
            p=p_d,
            v=rng.standard_normal((n, 3)),
            a=rng.standard_normal((n, 3)),
            j=rng.standard_normal((n, 3)),
            yaw=rng.uniform(-3, 3, n),
        )
        out.append((meas, ref))
    return out


@pytest.mark.parametrize("preset", ["default", "paper", "no-barrier", "fast-loop"])
def test_batch_controller_matches_scalar(preset):
    rng = np.random.default_rng(11)
    n, k = 12, 40
    cfg = controller_preset(preset)
    eps = rng.uniform(0.03, 0.1, (n, 3))
    eps_hi = eps * rng.uniform(0.8, 1.2, (n, 3))
    batch = BatchSPGCQuadController(cfg, eps, eps_hi, 1000.0)
    singles = [SPGCQuadController(cfg, eps[i], eps_hi[i], 1000.0) for i in range(n)]
    seen_violation = seen_cap = False
    worst = 0.0
    for meas, ref in _random_inputs(rng, n, k, err_scale=0.09):
        got = batch.update(meas, ref)
        for i, c in enumerate(singles):
            vm = VehicleMeasurement(
                t=0.0,
                p=meas.p[i].tolist(),
                v=meas.v[i].tolist(),
                q=meas.q[i].tolist(),
                gyro=meas.gyro[i].tolist(),
                accel=meas.accel[i].tolist(),
                rotor_speed=meas.rotor_speed[i].tolist(),
            )
            st = c.update(
                vm,
                Reference(
                    p=ref.p[i].tolist(),
                    v=ref.v[i].tolist(),
                    a=ref.a[i].tolist(),
                    j=ref.j[i].tolist(),
                    yaw=float(ref.yaw[i]),
                ),
            )
            want = np.concatenate(
                [
                    st.command.torque,
                    [st.command.thrust],
                    st.position.u,
                    st.position.P,
                    st.position.z_dot,
                    st.q_des,
                    st.omega_ff,
                    st.attitude.tau,
                ]
            )
            have = np.concatenate(
                [
                    got.torque[i],
                    [got.thrust_norm[i]],
                    got.u[i],
                    got.P[i],
                    got.z_dot[i],
                    got.q_des[i],
                    got.omega_ff[i],
                    got.tau[i],
                ]
            )
            scale = np.maximum(1.0, np.abs(want))
            worst = max(worst, float(np.max(np.abs(have - want) / scale)))
            assert bool(got.violation[i]) == st.position.violation
            assert bool(got.saturated[i]) == st.saturated
            seen_violation |= st.position.violation
            seen_cap |= bool(np.any(np.asarray(st.position.P) == c.position.gains.P_max))  # the loop-derived cap
    assert worst < 1e-9
    assert seen_violation  # the guard branch was exercised
    if preset in ("default", "fast-loop"):
        assert seen_cap  # and the stiffness cap


def test_rot_to_quat_batch_covers_every_branch():
    rng = np.random.default_rng(2)
    qs = rng.standard_normal((400, 4))
    qs[:4] = np.eye(4)  # the four dominant components, one per branch of Shepperd's method
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    Rs = [quat_to_rot(q) for q in qs]
    R = tuple(tuple(np.array([r[i][j] for r in Rs]) for j in range(3)) for i in range(3))
    got = rot_to_quat_batch(R).T
    want = np.array([rot_to_quat(r) for r in Rs])
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_bad_gains_are_refused_like_the_scalar_controller():
    from spgc_drone.control.position import GainError

    with pytest.raises(GainError, match="positive"):
        BatchSPGCQuadController(controller_preset("default"), [[0.05, 0.05, -0.01]], [0.05] * 3, 1000.0)
