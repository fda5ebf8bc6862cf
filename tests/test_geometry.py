"""The shared quaternion and quad-X module: floats and arrays give the same numbers, and the maths holds."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import spgc_drone.geometry as g

unit = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(unit, unit, unit, unit).filter(lambda q: sum(c * c for c in q) > 1e-3).map(g.quat_normalise)


@settings(max_examples=200, deadline=None)
@given(quats, st.tuples(unit, unit, unit))
def test_rotation_matrix_round_trip_and_rotate(q, v):
    R = np.array(g.quat_to_rot(q))
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and math.isclose(np.linalg.det(R), 1.0, abs_tol=1e-12)
    back = np.array(g.rot_to_quat(g.quat_to_rot(q)))
    assert back[0] >= 0.0
    assert np.allclose(back, q, atol=1e-9) or np.allclose(back, -np.array(q), atol=1e-9)  # q and -q: one R
    assert np.allclose(g.quat_rotate(q, v), R @ np.array(v), atol=1e-12)
    assert np.allclose(g.quat_rotate_inverse(q, v), R.T @ np.array(v), atol=1e-12)
    # rotating by q then by q^-1 (the conjugate's rotation) is the identity
    assert np.allclose(g.quat_rotate(g.quat_conj(q), g.quat_rotate(q, v)), v, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(quats, quats)
def test_product_composes_rotations(a, b):
    Rab = np.array(g.quat_to_rot(g.quat_mul(a, b)))
    assert np.allclose(Rab, np.array(g.quat_to_rot(a)) @ np.array(g.quat_to_rot(b)), atol=1e-12)


def test_arrays_with_a_leading_axis_equal_floats():
    rng = np.random.default_rng(4)
    qa = rng.standard_normal((50, 4))
    qa[:4] = np.eye(4)  # one per branch of Shepperd's method
    qb = rng.standard_normal((50, 4))
    A = np.stack(g.quat_normalise(qa.T, g.ARRAY))
    B = np.stack(g.quat_normalise(qb.T, g.ARRAY))
    prod = np.stack(g.quat_mul(A, B))
    R = g.quat_to_rot(A)
    back = g.rot_to_quat_batch(R)
    for i in range(50):
        a, b = g.quat_normalise(qa[i]), g.quat_normalise(qb[i])
        assert np.array_equal(A[:, i], a)
        assert np.array_equal(prod[:, i], g.quat_mul(a, b))
        assert np.allclose(back[:, i], g.rot_to_quat(g.quat_to_rot(a)), atol=1e-15, rtol=0)
    # numpy's vectorised atan2 (its SIMD loops on AVX-512 machines) may round the last bit unlike libm's
    np.testing.assert_array_max_ulp(g.yaw_of(A, g.ARRAY), np.array([g.yaw_of(A[:, i]) for i in range(50)]), maxulp=2)


def test_yaw_and_axis_angle():
    for yaw in (-3.0, -0.5, 0.0, 1.2, 3.1):
        assert math.isclose(g.yaw_of(g.quat_from_yaw(yaw)), yaw, abs_tol=1e-12)
        assert np.allclose(g.quat_from_yaw(yaw), g.quat_from_axis_angle((0.0, 0.0, 1.0), yaw), atol=0)
    q = g.quat_from_axis_angle((1.0, 0.0, 0.0), math.pi / 2)
    assert np.allclose(g.quat_rotate(q, (0.0, 1.0, 0.0)), (0.0, 0.0, 1.0), atol=1e-15)


def test_quadx_wrench_is_the_sign_rows_and_rotor_share_inverts_it():
    rng = np.random.default_rng(1)
    a, k = 0.19, 0.016
    for _ in range(20):
        T = rng.uniform(0.0, 8.0, 4)
        roll, pitch, yaw, thrust = g.quadx_wrench(a, k, *T)
        assert math.isclose(roll, a * float(np.dot(g.ROLL_SIGN, T)), abs_tol=1e-12)
        assert math.isclose(pitch, a * float(np.dot(g.PITCH_SIGN, T)), abs_tol=1e-12)
        assert math.isclose(yaw, k * float(np.dot(g.YAW_SIGN, T)), abs_tol=1e-12)
        r1, r2, r3, r4, cy = g.rotor_share(a, k, roll, pitch, yaw, thrust)
        assert np.allclose((r1 + cy, r2 + cy, r3 - cy, r4 - cy), T, atol=1e-12)
    rows = np.array([g.ROLL_SIGN, g.PITCH_SIGN, g.YAW_SIGN, (1.0,) * 4])
    assert np.array_equal(rows @ rows.T, 4 * np.eye(4))
    T = rng.uniform(0.0, 8.0, (4, 7))
    assert np.array_equal(np.stack(g.quadx_wrench(a, k, *T)), np.array([g.quadx_wrench(a, k, *T[:, i]) for i in
                                                                        range(7)]).T)
