"""PX4's flight modes and MAVLink's command results, as the companion reads and requests them.

custom_mode = main << 16 | sub << 24 (PX4's px4_custom_mode.h: {uint16 reserved; uint8 main; uint8 sub}). The
main and sub mode numbers are PX4's as pymavlink publishes them (mavutil's PX4_CUSTOM_MAIN_MODE_* and
PX4_CUSTOM_SUB_MODE_AUTO_*): the companion speaks to any PX4 without importing a simulator, and the bundled one
takes its numbers from the same place.
"""

from __future__ import annotations

from enum import Enum, IntEnum

from pymavlink import mavutil as px4

AUTO = px4.PX4_CUSTOM_MAIN_MODE_AUTO
NO_SUB = 0


class FlightMode(str, Enum):
    """A PX4 flight mode by the name QGroundControl and MAVSDK show (a str: ``mode == "OFFBOARD"`` reads)."""

    MANUAL = "MANUAL"
    ALTCTL = "ALTCTL"
    POSCTL = "POSCTL"
    ACRO = "ACRO"
    STABILIZED = "STABILIZED"
    RATTITUDE = "RATTITUDE"
    OFFBOARD = "OFFBOARD"
    READY = "READY"
    TAKEOFF = "TAKEOFF"
    HOLD = "HOLD"
    MISSION = "MISSION"
    RTL = "RTL"
    LAND = "LAND"
    FOLLOW_TARGET = "FOLLOW_TARGET"
    UNKNOWN = "UNKNOWN"

    @property
    def main_sub(self) -> tuple[int, int]:
        """The (main, sub) pair a DO_SET_MODE asks for (UNKNOWN has none)."""
        return _MAIN_SUB[self]

    @property
    def custom_mode(self) -> int:
        main, sub = self.main_sub
        return (int(main) << 16) | (int(sub) << 24)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> FlightMode:
        """The mode a heartbeat's custom_mode names; UNKNOWN for a pair PX4 does not define."""
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        if main == AUTO:
            return _BY_AUTO_SUB.get(sub, cls.UNKNOWN)
        return _BY_MAIN.get(main, cls.UNKNOWN)


_MAIN_SUB: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (px4.PX4_CUSTOM_MAIN_MODE_MANUAL, NO_SUB),
    FlightMode.ALTCTL: (px4.PX4_CUSTOM_MAIN_MODE_ALTCTL, NO_SUB),
    FlightMode.POSCTL: (px4.PX4_CUSTOM_MAIN_MODE_POSCTL, NO_SUB),
    FlightMode.ACRO: (px4.PX4_CUSTOM_MAIN_MODE_ACRO, NO_SUB),
    FlightMode.STABILIZED: (px4.PX4_CUSTOM_MAIN_MODE_STABILIZED, NO_SUB),
    FlightMode.RATTITUDE: (px4.PX4_CUSTOM_MAIN_MODE_RATTITUDE, NO_SUB),
    FlightMode.OFFBOARD: (px4.PX4_CUSTOM_MAIN_MODE_OFFBOARD, NO_SUB),
    FlightMode.READY: (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_READY),
    FlightMode.TAKEOFF: (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_TAKEOFF),
    FlightMode.HOLD: (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_LOITER),
    FlightMode.MISSION: (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_MISSION),
    FlightMode.RTL: (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_RTL),
    FlightMode.LAND: (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_LAND),
    FlightMode.FOLLOW_TARGET: (AUTO, px4.PX4_CUSTOM_SUB_MODE_AUTO_FOLLOW_TARGET),
}
_BY_AUTO_SUB = {sub: mode for mode, (main, sub) in _MAIN_SUB.items() if main == AUTO}
_BY_MAIN = {main: mode for mode, (main, _) in _MAIN_SUB.items() if main != AUTO}


def px4_mode_name(custom_mode: int) -> str:
    """The mode's name for messages: a known mode's name, else the raw numbers (AUTO.9, MODE12)."""
    mode = FlightMode.from_custom_mode(custom_mode)
    if mode is not FlightMode.UNKNOWN:
        return mode.value
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    return f"AUTO.{sub}" if main == AUTO else f"MODE{main}"


class MavResult(IntEnum):
    """MAV_RESULT: a COMMAND_ACK's verdict."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    CANCELLED = 6
    COMMAND_LONG_ONLY = 7
    COMMAND_INT_ONLY = 8
    COMMAND_UNSUPPORTED_MAV_FRAME = 9

    @classmethod
    def of(cls, value: int) -> MavResult | int:
        """The enum member, or the raw number for a result newer than this list."""
        try:
            return cls(value)
        except ValueError:
            return value
