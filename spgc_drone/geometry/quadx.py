"""The quad-X rotor layout (PX4 motor order) and its wrench, for floats and arrays alike.

Rotor positions in body FRD at 45 degrees with lever a = arm_length / sqrt(2): motor 1 front-right (+a, +a)
CCW, motor 2 rear-left (-a, -a) CCW, motor 3 front-left (+a, -a) CW, motor 4 rear-right (-a, +a) CW. Each
thrust T_i acts along -z_body, so

    roll   = sum(-y_i T_i) = a (-T1 + T2 + T3 - T4)
    pitch  = sum( x_i T_i) = a ( T1 - T2 + T3 - T4)
    yaw    = k_yaw (T1 + T2 - T3 - T4)      (CCW props push the body clockwise seen from above: +yaw in FRD)
    thrust = T1 + T2 + T3 + T4

The four sign rows are mutually orthogonal with norm^2 = 4, so the inverse is the transpose over 4
(``rotor_share``). Normalisation of MAVLink's SET_ACTUATOR_CONTROL_TARGET: roll/pitch 1.0 = 2 a T_max,
yaw 1.0 = 2 k_yaw T_max, thrust 1.0 = 4 T_max.
"""

from __future__ import annotations

import math
from typing import Any

# Sign of each rotor's contribution, PX4 order (motor 1..4): the rows of quadx_wrench.
ROLL_SIGN = (-1.0, 1.0, 1.0, -1.0)
PITCH_SIGN = (1.0, -1.0, 1.0, -1.0)
YAW_SIGN = (1.0, 1.0, -1.0, -1.0)


def lever(arm_length: Any) -> Any:
    """The roll and pitch lever a = arm_length / sqrt(2) of a rotor at 45 degrees."""
    return arm_length / math.sqrt(2.0)


def quadx_wrench(a: Any, k_yaw: Any, t1: Any, t2: Any, t3: Any, t4: Any) -> tuple:
    """(roll, pitch, yaw torque N m, collective thrust N) of the four rotor thrusts (the sign rows above)."""
    return (
        a * (-t1 + t2 + t3 - t4),
        a * (t1 - t2 + t3 - t4),
        k_yaw * (t1 + t2 - t3 - t4),
        t1 + t2 + t3 + t4,
    )


def rotor_share(a: Any, k_yaw: Any, roll: Any, pitch: Any, yaw: Any, thrust: Any) -> tuple:
    """The inverse of quadx_wrench split as the mixer needs it: the four rotors' roll/pitch/thrust part
    (r1, r2, r3, r4) and the yaw part cy, which rotors 1, 2 take with + and 3, 4 with - (YAW_SIGN)."""
    base = 0.25 * thrust
    cr = 0.25 * roll / a
    cp = 0.25 * pitch / a
    return base - cr + cp, base + cr - cp, base + cr + cp, base - cr - cp, 0.25 * yaw / k_yaw


def normalisation_scales(a: Any, k_yaw: Any, thrust_max: Any) -> tuple:
    """Full scale of the normalised inputs: (roll/pitch 2 a T_max, yaw 2 k_yaw T_max, thrust 4 T_max)."""
    return 2.0 * a * thrust_max, 2.0 * k_yaw * thrust_max, 4.0 * thrust_max
