"""PX4 flight modes, their custom_mode encoding, landed states and the HEARTBEAT PX4 builds from them.

custom_mode = main << 16 | sub << 24 (the little-endian union {uint16 reserved; uint8 main; uint8 sub} of
PX4's px4_custom_mode.h). base_mode and system_status follow PX4's mavlink HEARTBEAT stream.
"""

from __future__ import annotations

from enum import Enum, IntEnum

MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_AUTO_ENABLED = 4
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_SAFETY_ARMED = 128


class MainMode(IntEnum):
    """PX4_CUSTOM_MAIN_MODE_*."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7
    RATTITUDE = 8


class AutoSubMode(IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO_*."""

    NONE = 0
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6
    FOLLOW_TARGET = 8


class FlightMode(Enum):
    """The modes this autopilot flies, as (main, sub)."""

    MANUAL = (MainMode.MANUAL, AutoSubMode.NONE)
    ALTCTL = (MainMode.ALTCTL, AutoSubMode.NONE)
    POSCTL = (MainMode.POSCTL, AutoSubMode.NONE)
    TAKEOFF = (MainMode.AUTO, AutoSubMode.TAKEOFF)
    HOLD = (MainMode.AUTO, AutoSubMode.LOITER)
    MISSION = (MainMode.AUTO, AutoSubMode.MISSION)
    RTL = (MainMode.AUTO, AutoSubMode.RTL)
    LAND = (MainMode.AUTO, AutoSubMode.LAND)
    OFFBOARD = (MainMode.OFFBOARD, AutoSubMode.NONE)
    ORBIT = (MainMode.POSCTL, 1)  # PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT
    STABILIZED = (MainMode.STABILIZED, AutoSubMode.NONE)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (int(main) << 16) | (int(sub) << 24)

    @property
    def is_auto(self) -> bool:
        return self.value[0] == MainMode.AUTO

    @classmethod
    def from_px4(cls, main: int, sub: int) -> FlightMode | None:
        """The mode for a DO_SET_MODE (main, sub) pair, or None if this autopilot does not fly it."""
        if main == MainMode.AUTO and sub == AutoSubMode.NONE:
            sub = AutoSubMode.LOITER  # PX4 treats a bare AUTO request as Hold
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
