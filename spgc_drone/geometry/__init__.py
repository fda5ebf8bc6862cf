"""Plain geometry shared by the simulator and the controller: quaternions, rotations and the quad-X layout.

Nothing here knows about either side: both import it so that a quaternion product, a rotation matrix or the
quad-X sign rows are written once. Every function takes floats or arrays alike (see ``elementwise``): a
quaternion is any 4-sequence (w, x, y, z) of floats or of equal-shape arrays, so a (4, N) array, or the
transpose of an (N, 4) one, is N quaternions at once.
"""

from spgc_drone.geometry.elementwise import ARRAY, SCALAR, Elementwise
from spgc_drone.geometry.quadx import (
    PITCH_SIGN,
    ROLL_SIGN,
    YAW_SIGN,
    lever,
    normalisation_scales,
    quadx_wrench,
    rotor_share,
)
from spgc_drone.geometry.quaternion import (
    Mat3,
    Quat,
    quat_conj,
    quat_from_axis_angle,
    quat_from_yaw,
    quat_mul,
    quat_normalise,
    quat_rotate,
    quat_rotate_inverse,
    quat_to_rot,
    rot_to_quat,
    rot_to_quat_batch,
    yaw_of,
)

__all__ = [
    "ARRAY", "PITCH_SIGN", "ROLL_SIGN", "SCALAR", "YAW_SIGN", "Elementwise", "Mat3", "Quat", "lever",
    "normalisation_scales", "quadx_wrench", "quat_conj", "quat_from_axis_angle", "quat_from_yaw", "quat_mul",
    "quat_normalise", "quat_rotate", "quat_rotate_inverse", "quat_to_rot", "rot_to_quat", "rot_to_quat_batch",
    "rotor_share", "yaw_of",
]
