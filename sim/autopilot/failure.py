"""INJECT_FAILURE as PX4's failure injection (behind SYS_FAILURE_EN), applied to the physics and the sensors.

Units and types are MAVLink's FAILURE_UNIT / FAILURE_TYPE. Emulated:
- SYSTEM_MOTOR (101) OFF: the motor (instance 1..4, 0 = all) produces no thrust; OK restores it;
- SENSOR_GPS (4) OFF: no fix (GPS_RAW_INT fix 0, SYS_STATUS GPS unhealthy); the horizontal position estimate
  freezes at the last fix and its velocity reads zero, so a flight that needs position falls back to Descend,
  as PX4 does without a global position;
- SENSOR_GYRO (0) / SENSOR_ACCEL (1) STUCK: the reading freezes at its value at injection; OFF reads zero.
  The autopilot's own rate loop uses the stuck gyro, as PX4's would with a single IMU.
Other units or types are answered UNSUPPORTED, as PX4's failure injector does for what it cannot do.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.physics.sensors import Measurement

GYRO, ACCEL, GPS, MOTOR = 0, 1, 4, 101
OK, OFF, STUCK = 0, 1, 2


@dataclass
class Failures:
    motors_off: set[int] = field(default_factory=set)  # 0-based, PX4 motor order
    gps_off: bool = False
    gyro: tuple[int, np.ndarray] | None = None  # (type, frozen value)
    accel: tuple[int, np.ndarray] | None = None
    _last_fix: tuple[np.ndarray, np.ndarray] | None = None

    def inject(self, unit: int, ftype: int, instance: int, meas: Measurement) -> tuple[bool, str]:
        """Apply one INJECT_FAILURE; (supported, text for the log)."""
        if unit == MOTOR and ftype in (OK, OFF):
            motors = set(range(4)) if instance == 0 else {instance - 1} if 1 <= instance <= 4 else None
            if motors is None:
                return False, f"motor instance {instance} does not exist"
            self.motors_off = self.motors_off - motors if ftype == OK else self.motors_off | motors
            return True, f"motor {instance or 'all'} {'OK' if ftype == OK else 'off'}"
        if unit == GPS and ftype in (OK, OFF):
            self.gps_off = ftype == OFF
            self._last_fix = (meas.p.copy(), meas.v.copy()) if self.gps_off else None
            return True, f"GPS {'off' if self.gps_off else 'OK'}"
        if unit in (GYRO, ACCEL) and ftype in (OK, OFF, STUCK):
            value = (meas.gyro if unit == GYRO else meas.accel).copy()
            state = None if ftype == OK else (ftype, value if ftype == STUCK else np.zeros(3))
            if unit == GYRO:
                self.gyro = state
            else:
                self.accel = state
            return True, f"{'gyro' if unit == GYRO else 'accel'} {['OK', 'off', 'stuck'][ftype]}"
        return False, f"failure unit {unit} type {ftype} not supported"

    def clear(self) -> None:
        self.motors_off.clear()
        self.gps_off = False
        self.gyro = self.accel = None
        self._last_fix = None

    @property
    def any(self) -> bool:
        return bool(self.motors_off or self.gps_off or self.gyro or self.accel)

    def apply_rotors(self, rotor_cmd: np.ndarray | tuple[float, ...]) -> np.ndarray | tuple[float, ...]:
        if not self.motors_off:
            return rotor_cmd
        out = np.array(rotor_cmd, dtype=float)
        for i in self.motors_off:
            out[i] = 0.0
        return out

    def apply_sensors(self, meas: Measurement) -> Measurement:
        if self.gyro is not None:
            meas.gyro = self.gyro[1].copy()
        if self.accel is not None:
            meas.accel = self.accel[1].copy()
        if self.gps_off and self._last_fix is not None:
            p, _ = self._last_fix
            meas.p = np.array([p[0], p[1], meas.p[2]])
            meas.v = np.array([0.0, 0.0, meas.v[2]])
        return meas
