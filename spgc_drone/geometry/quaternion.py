"""Quaternions and rotations (Hamilton, scalar first (w, x, y, z), body-to-world), written once for floats
and arrays.

A quaternion is any 4-sequence of floats or of equal-shape arrays: a tuple of floats, a (4,) array (its
components are taken as floats), or a (4, N) array (N quaternions; pass ``q.T`` for an (N, 4) one). Results
are tuples of the same kind of component; ``np.stack(result)`` gives a (4, N) array back. Scalar code on
floats because the 1 kHz loop calls these on single vehicles, where numpy's per-call overhead costs more than
the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from spgc_drone.geometry.elementwise import ARRAY, SCALAR, Elementwise

Quat = tuple[float, float, float, float]
Mat3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


_PLAIN = (tuple, list)  # sequences of floats unpack as they are (the 1 kHz path's fast case)


def components(q: Any) -> tuple:
    """The components of q as a tuple: floats for a 1-D array (fast scalar arithmetic), rows for a 2-D one."""
    if type(q) is tuple:
        return q
    if isinstance(q, np.ndarray) and q.ndim == 1:
        return tuple(q.tolist())
    return tuple(q)


def quat_mul(a: Sequence, b: Sequence) -> tuple:
    """Hamilton product a * b."""
    aw, ax, ay, az = a if type(a) in _PLAIN else components(a)
    bw, bx, by, bz = b if type(b) in _PLAIN else components(b)
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_conj_mul(a: Sequence, b: Sequence) -> tuple:
    """conj(a) * b (a^-1 b for a unit a: the rotation from a to b), in one pass: quat_mul(quat_conj(a), b) term
    for term, bit for bit (a negated factor negates its product exactly, and x - (-y) is x + y)."""
    aw, ax, ay, az = a if type(a) in _PLAIN else components(a)
    bw, bx, by, bz = b if type(b) in _PLAIN else components(b)
    return (
        aw * bw + ax * bx + ay * by + az * bz,
        aw * bx - ax * bw - ay * bz + az * by,
        aw * by + ax * bz - ay * bw - az * bx,
        aw * bz - ax * by + ay * bx - az * bw,
    )


def quat_conj(q: Sequence) -> tuple:
    """The conjugate (the inverse of a unit quaternion)."""
    w, x, y, z = q if type(q) in _PLAIN else components(q)
    return (w, -x, -y, -z)


def quat_normalise(q: Sequence, ops: Elementwise = SCALAR) -> tuple:
    """q / |q|."""
    w, x, y, z = q if type(q) in _PLAIN else components(q)
    n = 1.0 / ops.sqrt(w * w + x * x + y * y + z * z)
    return (w * n, x * n, y * n, z * n)


def quat_to_rot(q: Sequence) -> Mat3:
    """Rotation matrix R (body-to-world) of a unit quaternion, as nested 3 x 3 tuples of components."""
    w, x, y, z = q if type(q) in _PLAIN else components(q)
    # Float literals: the same values as 1 and 2, and float-float arithmetic is the interpreter's fast path.
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


def quat_rotate(q: Sequence, v: Sequence) -> tuple:
    """R(q) v without building R: v + 2 w (u x v) + 2 u x (u x v), u the vector part of q."""
    w, x, y, z = q if type(q) in _PLAIN else components(q)
    vx, vy, vz = v if type(v) in _PLAIN else components(v)
    cx = 2.0 * (y * vz - z * vy)
    cy = 2.0 * (z * vx - x * vz)
    cz = 2.0 * (x * vy - y * vx)
    return (vx + w * cx + (y * cz - z * cy), vy + w * cy + (z * cx - x * cz), vz + w * cz + (x * cy - y * cx))


def quat_rotate_inverse(q: Sequence, v: Sequence) -> tuple:
    """R(q)^T v (world to body): the rotation by q's conjugate (sign flips are exact, so no rounding is added),
    written out here rather than through quat_conj: the simulator's sensors call this every physics step."""
    w, x, y, z = q if type(q) in _PLAIN else components(q)
    return quat_rotate((w, -x, -y, -z), v)


def quat_from_axis_angle(axis: Sequence, angle: Any, ops: Elementwise = SCALAR) -> tuple:
    """Rotation by ``angle`` (rad) about the unit ``axis``."""
    ax, ay, az = components(axis)
    s = ops.sin(0.5 * angle)
    return (ops.cos(0.5 * angle), ax * s, ay * s, az * s)


def quat_from_yaw(yaw: Any, ops: Elementwise = SCALAR) -> tuple:
    """The level attitude (roll = pitch = 0) with heading ``yaw`` (rad)."""
    zero = 0.0 if isinstance(yaw, (float, int)) else np.zeros_like(yaw)
    return (ops.cos(0.5 * yaw), zero, zero, ops.sin(0.5 * yaw))


def yaw_of(q: Sequence, ops: Elementwise = SCALAR) -> Any:
    """Yaw (rad) of a body-to-world quaternion, ZYX convention."""
    w, x, y, z = components(q)
    return ops.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _shepperd(branch: int, R: Sequence[Sequence], sqrt: Any) -> tuple:
    """Shepperd's method, one branch: 0 from the trace, 1, 2, 3 from the dominant diagonal entry x, y, z."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R  # once, not an index pair per use
    if branch == 0:
        s = 2.0 * sqrt(1.0 + (r00 + r11 + r22))
        return (0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s)
    if branch == 1:
        s = 2.0 * sqrt(1.0 + r00 - r11 - r22)
        return ((r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s)
    if branch == 2:
        s = 2.0 * sqrt(1.0 + r11 - r00 - r22)
        return ((r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s)
    s = 2.0 * sqrt(1.0 + r22 - r00 - r11)
    return ((r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s)


def rot_to_quat(R: Sequence[Sequence[float]], canonical: bool = True) -> Quat:
    """Unit quaternion of a rotation matrix (Shepperd's method, stable for every rotation); w >= 0 when
    ``canonical``."""
    r00, r11, r22 = R[0][0], R[1][1], R[2][2]
    tr = r00 + r11 + r22
    if tr > 0.0:
        branch = 0
    elif r00 > r11 and r00 > r22:
        branch = 1
    elif r11 > r22:
        branch = 2
    else:
        branch = 3
    q = _shepperd(branch, R, math.sqrt)
    if canonical and q[0] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return q


def rot_to_quat_batch(R: Sequence[Sequence[np.ndarray]], canonical: bool = True) -> np.ndarray:
    """rot_to_quat for R given as nested 3 x 3 of (N,) arrays; returns (4, N)."""
    tr = R[0][0] + R[1][1] + R[2][2]
    with np.errstate(invalid="ignore", divide="ignore"):  # every branch is computed, one is kept
        cand = [np.stack(_shepperd(b, R, ARRAY.sqrt)) for b in range(4)]
    c0 = tr > 0
    c1 = ~c0 & (R[0][0] > R[1][1]) & (R[0][0] > R[2][2])
    c2 = ~c0 & ~c1 & (R[1][1] > R[2][2])
    q = np.select([c0, c1, c2], cand[:3], cand[3])
    return np.where(q[0] < 0, -q, q) if canonical else q
