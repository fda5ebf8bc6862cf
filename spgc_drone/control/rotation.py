"""Quaternion and rotation helpers of the controller: the shared ones of spgc_drone.geometry (Hamilton, scalar
first, body-to-world), which the simulator uses too."""

from spgc_drone.geometry.quaternion import Mat3, Quat, quat_conj, quat_mul, quat_to_rot, rot_to_quat, yaw_of

__all__ = ["Mat3", "Quat", "quat_conj", "quat_mul", "quat_to_rot", "rot_to_quat", "yaw_of"]
