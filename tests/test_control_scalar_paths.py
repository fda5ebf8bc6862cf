"""The 1 kHz loop's float paths equal, bit for bit, the same equations on numpy arrays (and the plain formulas).

The controller step runs each equation on plain floats, with shortcuts numpy cannot take (a condition that is a
bool is not asked through ops.all, products written out per axis, sums unrolled, the error quaternion in one
product). A flight's numbers must not move by one ulp, so every function is checked here against its ARRAY
evaluation (elementwise float64 numpy is IEEE arithmetic, as Python's floats) or its textbook composition,
comparing the bits, not a tolerance.
"""

import math
import struct

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.control import blf
from spgc_drone.control.attitude import QuadAllocation, indi_terms, thrust_vector_to_attitude
from spgc_drone.control.config import controller_preset
from spgc_drone.control.filters import Butterworth2, butterworth_step
from spgc_drone.control.position import SPGCController, apply_pinv, law_terms
from spgc_drone.control.quad import position_gains
from spgc_drone.geometry import ARRAY, SCALAR, quat_conj, quat_mul, quat_to_rot, rot_to_quat, rot_to_quat_batch
from spgc_drone.geometry.quaternion import quat_conj_mul

real = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
small = st.floats(-0.2, 0.2, allow_nan=False, allow_infinity=False)
bound = st.floats(0.01, 0.2)
signed_zero = st.sampled_from([0.0, -0.0])


def bits(*xs) -> bytes:
    """The IEEE bytes of a nest of floats / 1-element arrays (so -0.0 and 0.0 differ, and NaN equals NaN)."""
    flat: list[float] = []

    def walk(x):
        if isinstance(x, (tuple, list)):
            for y in x:
                walk(y)
        elif isinstance(x, np.ndarray):
            flat.extend(float(v) for v in x.ravel())
        else:
            flat.append(float(x))

    walk(xs)
    return struct.pack(f"{len(flat)}d", *flat)


def arr(x):
    return np.array([x], dtype=float)


@settings(max_examples=400, deadline=None)
@given(
    e=small, x2=real, v_d=real, a_d=real, x2dot_0=real, lo=bound, hi=bound,
    L1=st.floats(0.05, 2.0), K1=st.sampled_from([0.0, 0.5]), L2=st.floats(1.1, 20.0),
    barrier=st.booleans(), cap=st.sampled_from([None, 5.0, 1.0, "held"]), es=st.one_of(st.none(), small),
    recover=st.booleans(),
)
def test_law_terms_on_floats_is_law_terms_on_arrays(e, x2, v_d, a_d, x2dot_0, lo, hi, L1, K1, L2, barrier, cap, es,
                                                    recover):
    """(21)'s bracket and Step 1 per axis: the float path's shortcuts give the array path's bits."""
    if cap == "held":
        cap_terms = (math.inf, -math.inf, 3.0)  # the recovery's cap: holds whatever the error
    elif cap is None:
        cap_terms = None
    else:
        c_lo, c_hi = blf.cap_error(lo, hi, cap)
        cap_terms = (c_lo, c_hi, cap)
    got = law_terms(e, x2, v_d, a_d, x2dot_0, lo, hi, L1, K1, L2, barrier, cap_terms, es, SCALAR, recover)
    a_cap = None if cap_terms is None else (arr(cap_terms[0]), arr(cap_terms[1]), cap_terms[2])
    with np.errstate(all="ignore"):
        want = law_terms(arr(e), arr(x2), arr(v_d), arr(a_d), arr(x2dot_0), arr(lo), arr(hi), L1, K1, L2, barrier,
                         a_cap, None if es is None else arr(es), ARRAY, np.array([recover]))
    assert bits(*got[:5], got[6]) == bits(*want[:5], want[6])
    assert got[5] == bool(want[5][0])


def _reference_pinv(rows, w):
    out = []
    for row in rows:
        acc = 0.0
        for r, wi in zip(row, w, strict=True):
            acc = acc + r * wi
        out.append(acc)
    return out


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(real, signed_zero), min_size=9, max_size=9),
       st.lists(st.one_of(real, signed_zero), min_size=3, max_size=3))
def test_apply_pinv_unrolled_is_the_row_loop(entries, w):
    """gbar^+ w for three task axes: the unrolled sums are the loop's ((0 + r0 w0) + r1 w1) + r2 w2, signed zeros
    included (a diagonal gbar^+ has exact zeros), on floats and on arrays."""
    rows = [entries[0:3], entries[3:6], entries[6:9]]
    assert bits(apply_pinv(rows, w)) == bits(_reference_pinv(rows, w))
    assert bits(apply_pinv(rows, [arr(x) for x in w])) == bits(_reference_pinv(rows, w))
    rows2 = [entries[0:2], entries[2:4], entries[4:6]]  # a 2-axis task (the 3-DoF arm): the general loop
    assert bits(apply_pinv(rows2, w[:2])) == bits(_reference_pinv(rows2, w[:2]))


quat = st.lists(st.one_of(real, signed_zero), min_size=4, max_size=4)


@settings(max_examples=300, deadline=None)
@given(quat, quat)
def test_quat_conj_mul_is_the_product_with_the_conjugate(a, b):
    assert bits(quat_conj_mul(a, b)) == bits(quat_mul(quat_conj(a), b))
    aa, bb = np.array(a).reshape(4, 1), np.array(b).reshape(4, 1)
    assert bits(quat_conj_mul(aa, bb)) == bits(quat_mul(quat_conj(a), b))


def _unit(q):
    n = math.sqrt(sum(x * x for x in q))
    return [x / n for x in q] if n > 1e-3 else [1.0, 0.0, 0.0, 0.0]


@settings(max_examples=300, deadline=None)
@given(quat)
def test_rot_to_quat_is_the_batch_on_every_branch(q):
    R = quat_to_rot(_unit(q))
    Rb = tuple(tuple(arr(x) for x in row) for row in R)
    assert bits(rot_to_quat(R)) == bits(rot_to_quat_batch(Rb))
    assert bits(rot_to_quat(R, canonical=False)) == bits(rot_to_quat_batch(Rb, canonical=False))
    assert bits(rot_to_quat(np.array(R))) == bits(rot_to_quat(R))  # the simulator's 3 x 3 array


thrust = st.lists(st.floats(-30.0, 30.0), min_size=3, max_size=3)


@settings(max_examples=300, deadline=None)
@given(u=st.one_of(thrust, st.just([0.0, 0.0, 0.0]), st.just([3.0, 0.0, 0.0])),
       yaw=st.floats(-4.0, 4.0), u_dot=st.one_of(st.none(), thrust))
def test_thrust_vector_to_attitude_on_floats_is_on_arrays(u, yaw, u_dot):
    """The attitude target and its rates, the components written out, equal the array path (including the tiny
    thrust and the thrust along the heading's horizontal, the flat case, at yaw 0)."""
    got_q, got_w = thrust_vector_to_attitude(u, yaw, u_dot)
    ua = [arr(x) for x in u]
    uda = None if u_dot is None else [arr(x) for x in u_dot]
    with np.errstate(all="ignore"):
        want_q, want_w = thrust_vector_to_attitude(ua, yaw, uda, ARRAY)
    assert bits(got_q) == bits(want_q)
    assert bits(got_w) == bits(want_w)


def test_thrust_along_the_heading_takes_the_flat_branch():
    q, _ = thrust_vector_to_attitude([3.0, 0.0, 0.0], 0.0)
    qa, _ = thrust_vector_to_attitude([arr(3.0), arr(0.0), arr(0.0)], 0.0, None, ARRAY)
    assert bits(q) == bits(qa)
    assert math.isclose(sum(x * x for x in q), 1.0)


vec3 = st.lists(real, min_size=3, max_size=3)


@settings(max_examples=300, deadline=None)
@given(qe=quat, gyro=vec3, omega_ff=vec3, tau0=vec3, alpha_f=vec3, tilt=st.one_of(st.none(), st.floats(1.0, 50.0)))
def test_indi_terms_written_out_is_on_arrays(qe, gyro, omega_ff, tau0, alpha_f, tilt):
    Kp, Kd, J = (220.0, 220.0, 40.0), (26.0, 26.0, 10.0), (0.029, 0.029, 0.055)
    got = indi_terms(qe, gyro, omega_ff, tau0, alpha_f, Kp, Kd, J, tilt)
    a = [[arr(x) for x in v] for v in (qe, gyro, omega_ff, tau0, alpha_f)]
    want = indi_terms(*a, Kp, Kd, J, tilt, ARRAY)
    assert bits(got) == bits(want)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6), st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6),
       st.sampled_from([1e-3, 4e-3, 0.2, 1e-3]))
def test_butterworth_update_is_butterworth_step(x0, x1, dt):
    """The filter's inlined loop is butterworth_step channel by channel (the batch filter's arithmetic)."""
    f = Butterworth2(25.0, 1000.0, 6)
    f.reset(x0)
    f.update(x1, 1e-3)
    y, v, u = list(f.y), list(f._v), list(f._u)
    got = f.update(x0, dt)
    c = f.coefficients(dt)
    want = [butterworth_step(c, y[i], v[i], u[i], x0[i]) for i in range(6)]
    assert bits(got) == bits([w[0] for w in want])
    assert bits(f._v) == bits([w[1] for w in want])
    assert f._u == x0 and f._u is not x0  # the filter keeps a copy of the input


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.floats(-3.0, 3.0), st.sampled_from([-1.0, 1.0, -0.0, 0.0, math.nan])), min_size=3,
                max_size=3),
       st.one_of(st.floats(-5.0, 40.0), st.sampled_from([-0.0, 0.0, 32.0, math.nan])))
def test_normalise_clips_as_clip(torque_units, thrust):
    """The normalised command is SCALAR.clip of torque and thrust over their full scales (bounds, signed zeros, NaN)."""
    alloc = QuadAllocation(controller_preset("paper").vehicle)
    s = alloc.torque_scale
    torque = [x * si for x, si in zip(torque_units, s, strict=True)]
    (r, p, y), tn = alloc.normalise(torque, thrust)
    clip = SCALAR.clip
    want = tuple(clip(t / si, -1, 1) for t, si in zip(torque, s, strict=True)) + (clip(thrust / alloc.thrust_scale,
                                                                                         0.0, 1.0),)
    assert bits(r, p, y, tn) == bits(*want)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-0.08, 0.08), min_size=3, max_size=3), st.lists(st.booleans(), min_size=3, max_size=3))
def test_recovery_fast_path_is_the_rule(e1, was):
    """From no axis recovering, recovering now is exactly outside the bound (the inside-everywhere shortcut)."""
    config = controller_preset("paper")
    law = SPGCController(position_gains(config, [0.05] * 3, [0.04, 0.05, 0.06]))
    assert law.P_recover is not None  # the paper's uncapped barrier recovers
    lo, hi = law._lo, law._hi
    got = law._recovery(e1, [None] * 3, lo, hi)
    assert got == [not (-lo[i] < e1[i] < hi[i]) for i in range(3)]
    assert law.recovering == got
