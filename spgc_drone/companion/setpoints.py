"""The three ways the companion commands an autopilot, as MAVLink setpoint messages.

- torque (the paper's scheme): SET_ACTUATOR_CONTROL_TARGET, normalised body torques and thrust, through the
  autopilot's mixer; the companion runs SP-PGC and INDI itself.
- attitude (for autopilots that run their own attitude loop, PX4 1.14+): SET_ATTITUDE_TARGET with the SP-PGC
  attitude target, the feed-forward body rates and the normalised thrust.
- baseline: SET_POSITION_TARGET_LOCAL_NED with position, velocity and acceleration of the same reference,
  flown by the autopilot's own PX4-style cascade (the comparison).
"""

from __future__ import annotations

from spgc_drone.companion.link import mavlink
from spgc_drone.control.config import ControlMode
from spgc_drone.control.quad import QuadStep, Reference

__all__ = ["ACTUATOR_TARGET", "ControlMode", "actuator_target", "actuator_target_values", "attitude_target",
           "position_target"]

# Position + velocity + acceleration used, force flag clear, yaw used, yaw rate ignored.
POS_VEL_ACC_YAW_MASK = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
# SET_ATTITUDE_TARGET: attitude, body rates and thrust all used.
ATTITUDE_ALL_MASK = 0


def actuator_target(mav, t: float, step: QuadStep, target_system: int = 1, target_component: int = 1):
    c = step.command
    controls = [c.torque[0], c.torque[1], c.torque[2], c.thrust, 0.0, 0.0, 0.0, 0.0]
    return mav.set_actuator_control_target_encode(int(t * 1e6), 0, target_system, target_component, controls)


ACTUATOR_TARGET = mavlink.MAVLink_set_actuator_control_target_message


def actuator_target_values(t: float, step: QuadStep, target_system: int = 1, target_component: int = 1) -> tuple:
    """actuator_target's payload in wire order (time_usec, controls[8], group_mlx, target ids), for
    ``MavlinkLink.send_values``: the same frame without a message object."""
    c = step.command
    torque = c.torque
    return (int(t * 1e6), torque[0], torque[1], torque[2], c.thrust, 0.0, 0.0, 0.0, 0.0, 0, target_system,
            target_component)


def attitude_target(mav, t: float, step: QuadStep, thrust_scale: float, target_system: int = 1,
                    target_component: int = 1):
    return mav.set_attitude_target_encode(
        int(t * 1e3), target_system, target_component, ATTITUDE_ALL_MASK, list(step.q_des),
        step.omega_ff[0], step.omega_ff[1], step.omega_ff[2], min(1.0, step.thrust / thrust_scale),
    )


def position_target(mav, t: float, ref: Reference, target_system: int = 1, target_component: int = 1):
    p, v, a = ref.p, ref.v, ref.a
    return mav.set_position_target_local_ned_encode(
        int(t * 1e3), target_system, target_component, mavlink.MAV_FRAME_LOCAL_NED, POS_VEL_ACC_YAW_MASK,
        p[0], p[1], p[2], v[0], v[1], v[2], a[0], a[1], a[2], ref.yaw, 0.0,
    )
