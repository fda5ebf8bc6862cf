"""PX4 flight modes, their custom_mode encoding, landed states and the HEARTBEAT PX4 builds from them.

custom_mode = main << 16 | sub << 24 (the little-endian union {uint16 reserved; uint8 main; uint8 sub} of
PX4's px4_custom_mode.h). The main and sub mode numbers are PX4's as pymavlink publishes them (mavutil's
PX4_CUSTOM_MAIN_MODE_* and PX4_CUSTOM_SUB_MODE_AUTO_*), the one source the companion reads them from too.
base_mode and system_status follow PX4's mavlink HEARTBEAT stream.
"""

from __future__ import annotations

from enum import Enum, IntEnum

from pymavlink import mavutil as px4

MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_AUTO_ENABLED = 4
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_SAFETY_ARMED = 128
AUTO = px4.PX4_CUSTOM_MAIN_MODE_AUTO
NO_SUB = 0
POSCTL_ORBIT = 1  # PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT (pymavlink names no POSCTL sub mode)


class FlightMode(Enum):
    """The modes this autopilot flies, as (main, sub)."""

    MANUAL = (px4.PX4_CUSTOM_MAIN_MODE_MANUAL, NO_SUB)
    ALTCTL = (px4.PX4_CUSTOM_MAIN_MODE_ALTCTL, NO_SUB)
    POSCTL = (px4.PX4_CUSTOM_MAIN_MODE_POSCTL, NO_SUB)
    TAKEOFF = (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_TAKEOFF)
    HOLD = (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_LOITER)
    MISSION = (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_MISSION)
    RTL = (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_RTL)
    LAND = (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_LAND)
    OFFBOARD = (px4.PX4_CUSTOM_MAIN_MODE_OFFBOARD, NO_SUB)
    ORBIT = (px4.PX4_CUSTOM_MAIN_MODE_POSCTL, POSCTL_ORBIT)
    STABILIZED = (px4.PX4_CUSTOM_MAIN_MODE_STABILIZED, NO_SUB)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (int(main) << 16) | (int(sub) << 24)

    @property
    def is_auto(self) -> bool:
        return bool(self.value[0] == AUTO)

    @classmethod
    def from_px4(cls, main: int, sub: int) -> FlightMode | None:
        """The mode for a DO_SET_MODE (main, sub) pair, or None if this autopilot does not fly it."""
        if main == AUTO and sub == NO_SUB:
            sub = px4.PX4_CUSTOM_SUB_MODE_AUTO_LOITER  # PX4 treats a bare AUTO request as Hold
        for mode in cls:
            if mode.value == (main, sub):
                return mode
        return None


class LandedState(IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class SystemStatus(IntEnum):
    """MAV_STATE subset PX4 reports."""

    STANDBY = 3
    ACTIVE = 4
    CRITICAL = 5
    EMERGENCY = 6
    FLIGHT_TERMINATION = 8


def base_mode(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT base_mode as PX4's HEARTBEAT stream sets it."""
    bits = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED
    if armed:
        bits |= MAV_MODE_FLAG_SAFETY_ARMED
    if mode.is_auto or mode is FlightMode.OFFBOARD:
        bits |= MAV_MODE_FLAG_AUTO_ENABLED | MAV_MODE_FLAG_GUIDED_ENABLED
    return bits


def system_status(armed: bool, failsafe: bool, terminated: bool) -> SystemStatus:
    if terminated:
        return SystemStatus.FLIGHT_TERMINATION
    if not armed:
        return SystemStatus.STANDBY
    return SystemStatus.CRITICAL if failsafe else SystemStatus.ACTIVE
