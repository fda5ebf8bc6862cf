"""PX4's flight modes and MAVLink's command results, as the companion reads and requests them.

custom_mode = main << 16 | sub << 24 (PX4's px4_custom_mode.h: {uint16 reserved; uint8 main; uint8 sub}). The
bundled simulator encodes the same numbers on its side (sim/autopilot/heartbeat_modes.py); the companion keeps
its own copy, as MAVSDK does, because it must speak to any PX4 without importing a simulator, and
tests/test_companion_px4.py pins the two equal.
"""

from __future__ import annotations

from enum import Enum, IntEnum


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
    def main_sub(self) -> tuple[MainMode, AutoSubMode]:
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
        if main == MainMode.AUTO:
            return _BY_AUTO_SUB.get(sub, cls.UNKNOWN)
        return _BY_MAIN.get(main, cls.UNKNOWN)


_MAIN_SUB: dict[FlightMode, tuple[MainMode, AutoSubMode]] = {
    FlightMode.MANUAL: (MainMode.MANUAL, AutoSubMode.NONE),
    FlightMode.ALTCTL: (MainMode.ALTCTL, AutoSubMode.NONE),
    FlightMode.POSCTL: (MainMode.POSCTL, AutoSubMode.NONE),
    FlightMode.ACRO: (MainMode.ACRO, AutoSubMode.NONE),
    FlightMode.STABILIZED: (MainMode.STABILIZED, AutoSubMode.NONE),
    FlightMode.RATTITUDE: (MainMode.RATTITUDE, AutoSubMode.NONE),
    FlightMode.OFFBOARD: (MainMode.OFFBOARD, AutoSubMode.NONE),
    FlightMode.READY: (MainMode.AUTO, AutoSubMode.READY),
    FlightMode.TAKEOFF: (MainMode.AUTO, AutoSubMode.TAKEOFF),
    FlightMode.HOLD: (MainMode.AUTO, AutoSubMode.LOITER),
    FlightMode.MISSION: (MainMode.AUTO, AutoSubMode.MISSION),
    FlightMode.RTL: (MainMode.AUTO, AutoSubMode.RTL),
    FlightMode.LAND: (MainMode.AUTO, AutoSubMode.LAND),
    FlightMode.FOLLOW_TARGET: (MainMode.AUTO, AutoSubMode.FOLLOW_TARGET),
}
_BY_AUTO_SUB = {int(sub): mode for mode, (main, sub) in _MAIN_SUB.items() if main == MainMode.AUTO}
_BY_MAIN = {int(main): mode for mode, (main, _) in _MAIN_SUB.items() if main != MainMode.AUTO}


def px4_mode_name(custom_mode: int) -> str:
    """The mode's name for messages: a known mode's name, else the raw numbers (AUTO.9, MODE12)."""
    mode = FlightMode.from_custom_mode(custom_mode)
    if mode is not FlightMode.UNKNOWN:
        return mode.value
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    return f"AUTO.{sub}" if main == MainMode.AUTO else f"MODE{main}"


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
