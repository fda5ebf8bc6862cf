"""The autopilot's vehicle logic in-process (no sockets): arming rules, failsafes, kill, auto-disarm, commands."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.autopilot import commands
from sim.autopilot.commands import Command
from sim.autopilot.core import Autopilot
from sim.autopilot.heartbeat_modes import FlightMode, LandedState
from sim.autopilot.offboard import OffboardState
from sim.autopilot.px4_control import TrajectorySetpoint
from sim.autopilot.transport import mavlink
from sim.params import SimConfig

M = mavlink
NAN = math.nan


def _cmd(command: int, *params: float, frame: int = 0, is_int: bool = False) -> Command:
    p = tuple(params) + (NAN,) * (7 - len(params))
    return Command(command, p, frame, is_int)


def _run(ap: Autopilot, seconds: float, stream: TrajectorySetpoint | None = None) -> None:
    for _ in range(int(seconds / ap.dt)):
        if stream is not None:
            ap.offboard.accept(stream, ap.t)
        ap.step()


def _airborne(alt: float = 2.0) -> Autopilot:
    ap = Autopilot(SimConfig())
    ap.params.set("MIS_TAKEOFF_ALT", alt)
    assert commands.handle(ap, _cmd(400, 1)).result == M.MAV_RESULT_ACCEPTED
    assert commands.handle(ap, _cmd(22)).result == M.MAV_RESULT_ACCEPTED
    _run(ap, 3.0)
    assert ap.mode is FlightMode.HOLD and ap.landed_state is LandedState.IN_AIR
    return ap


def test_disarm_in_air_is_denied_but_kill_stops_the_motors():
    ap = _airborne()
    assert commands.handle(ap, _cmd(400, 0)).result == M.MAV_RESULT_DENIED and ap.armed
    assert commands.handle(ap, _cmd(400, 0, 21196)).result == M.MAV_RESULT_ACCEPTED and not ap.armed
    _run(ap, 1.0)
    assert np.all(ap.rotor_cmd == 0) and ap.quad.landed  # it fell: a kill is a kill


def test_armed_without_takeoff_disarms_after_com_disarm_prflt():
    ap = Autopilot(SimConfig())
    ap.params.set("COM_DISARM_PRFLT", 1.0)
    assert ap.arm()[0]
    _run(ap, 0.9)
    assert ap.armed
    _run(ap, 0.2)
    assert not ap.armed


@pytest.mark.parametrize(
    ("action", "mode"), [(3, FlightMode.RTL), (4, FlightMode.LAND), (5, FlightMode.HOLD), (0, FlightMode.HOLD)]
)
def test_offboard_loss_runs_com_obl_rc_act(action, mode):
    ap = _airborne()
    ap.params.set("COM_OBL_RC_ACT", action)
    sp = TrajectorySetpoint(position=(0.0, 0.0, -2.0))
    ap.offboard.accept(sp, ap.t)
    assert ap.set_mode(FlightMode.OFFBOARD)[0]
    _run(ap, 0.5, stream=sp)
    assert ap.mode is FlightMode.OFFBOARD
    _run(ap, 0.99)
    assert ap.mode is FlightMode.OFFBOARD  # within COM_OF_LOSS_T
    _run(ap, 0.05)
    assert ap.mode is mode


def test_offboard_switch_needs_recent_setpoints_when_armed():
    ap = _airborne()
    ok, reason = ap.set_mode(FlightMode.OFFBOARD)
    assert not ok and "setpoints" in reason
    assert commands.handle(ap, _cmd(176, 129, 6, 0)).result == M.MAV_RESULT_TEMPORARILY_REJECTED


def test_manual_modes_are_refused_without_rc_and_unknown_modes_unsupported():
    ap = _airborne()
    assert commands.handle(ap, _cmd(176, 129, 3, 0)).result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert commands.handle(ap, _cmd(176, 129, 4, 9)).result == M.MAV_RESULT_UNSUPPORTED
    assert commands.handle(ap, _cmd(176, 0, 4, 3)).result == M.MAV_RESULT_UNSUPPORTED  # no custom-mode bit
    ground = Autopilot(SimConfig())
    assert ground.set_mode(FlightMode.POSCTL)[0]  # allowed while disarmed, as PX4 ...
    assert not ground.arm()[0]  # ... but it will not arm there


def test_nan_and_garbage_params_never_raise():
    ap = _airborne()
    for command in (400, 22, 21, 176, 192, 178, 511, 512, 179, 20, 17, 300, 31337):
        for p in ((NAN,) * 7, (math.inf,) * 7, (-1e30,) * 7, (1e30,) * 7):
            commands.handle(ap, Command(command, p, 0, False))
    assert ap.armed  # none of those is a valid disarm
    commands.handle(ap, _cmd(185, NAN))  # flight termination needs a finite param1 > 0.5
    commands.handle(ap, _cmd(185, math.inf))
    assert ap.armed and not ap.terminated
    commands.handle(ap, _cmd(185, 1.0))
    assert ap.terminated and not ap.armed


def test_reposition_flies_to_the_target_and_land_disarms_after_com_disarm_land():
    ap = _airborne()
    lat, lon, _ = ap.config.origin.to_global(np.array([2.0, -1.0, 0.0]))
    msg = M.MAVLink_command_int_message(
        1, 1, 0, 192, 0, 0, NAN, 1, NAN, 0.5, int(round(lat * 1e7)), int(round(lon * 1e7)), ap.config.origin.alt_m + 3.0
    )
    msg = M.MAVLink(None).decode(bytearray(msg.pack(M.MAVLink(None, 255, 190))))
    res = commands.handle(ap, commands.from_message(msg))
    assert res.result == M.MAV_RESULT_ACCEPTED
    _run(ap, 5.0)
    assert np.allclose(ap.quad.state.p, [2.0, -1.0, -3.0], atol=0.15)
    assert abs(_yaw(ap) - 0.5) < 0.25  # yaw from param4 in radians (PX4's convention); PX4 yaw gains are slow
    ap.params.set("COM_DISARM_LAND", 1.0)
    assert commands.handle(ap, _cmd(21)).result == M.MAV_RESULT_ACCEPTED
    _run(ap, 6.0)
    assert ap.landed_state is LandedState.ON_GROUND and not ap.armed


def _yaw(ap: Autopilot) -> float:
    w, x, y, z = ap.quad.state.q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_global_position_setpoint_is_converted_to_local_ned():
    ap = Autopilot(SimConfig())
    lat, lon, _ = ap.config.origin.to_global(np.array([3.0, 4.0, 0.0]))
    msg = M.MAVLink_set_position_target_global_int_message(
        0,
        1,
        1,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        2552,
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        5.0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    msg = M.MAVLink(None).decode(bytearray(msg.pack(M.MAVLink(None, 255, 190))))
    off = OffboardState()
    assert off.handle(msg, 0.0, ap.attitude, ap.global_to_local)
    assert np.allclose(off.setpoint.position, (3.0, 4.0, -5.0), atol=0.02)


def test_sim_wind_params_are_live_and_hold_fights_the_wind():
    import struct

    ap = _airborne()
    p0 = ap.quad.state.p.copy()
    assert ap.params.try_set_raw("SIM_WIND_E", M.MAV_PARAM_TYPE_REAL32, struct.pack("<f", 4.0))
    assert ap.quad.wind.steady == (0.0, 4.0, 0.0)
    _run(ap, 6.0)
    p = ap.quad.state.p
    roll = math.atan2(
        2 * (ap.quad.state.q[0] * ap.quad.state.q[1] + ap.quad.state.q[2] * ap.quad.state.q[3]),
        1 - 2 * (ap.quad.state.q[1] ** 2 + ap.quad.state.q[2] ** 2),
    )
    assert np.linalg.norm(p - p0) < 0.5 and roll < -0.02  # it leans into the wind (roll left, into +E wind)


def _circle_error(feed_forward: bool) -> float:
    """Max position error flying a 1 m circle at 1 m/s in OFFBOARD from SET_POSITION_TARGET_LOCAL_NED."""
    ap = _airborne()
    enc, dec = M.MAVLink(None, 255, 190), M.MAVLink(None)
    r, w, z = 1.0, 1.0, -2.0

    def setpoint(t: float):
        p = (r * math.cos(w * t) - r, r * math.sin(w * t), z)
        v = (-r * w * math.sin(w * t), r * w * math.cos(w * t), 0.0)
        a = (-r * w * w * math.cos(w * t), -r * w * w * math.sin(w * t), 0.0)
        mask = 0b110000000000 if feed_forward else 0b110111111000  # ignore yaw, yaw rate (+ vel, acc)
        msg = M.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, mask, *p, *v, *a, 0.0, 0.0)
        return dec.decode(bytearray(msg.pack(enc))), p

    msg, _ = setpoint(0.0)
    ap.offboard.handle(msg, ap.t, ap.attitude)
    assert ap.set_mode(FlightMode.OFFBOARD)[0]
    lap = 2 * math.pi / w
    worst = 0.0
    for k in range(int(1.5 * lap / ap.dt)):
        msg, p = setpoint(k * ap.dt)
        ap.offboard.handle(msg, ap.t, ap.attitude)
        ap.step()
        if k * ap.dt > lap:  # past the start-up transient
            worst = max(worst, float(np.linalg.norm(ap.quad.state.p - p)))
    return worst


def test_offboard_velocity_and_acceleration_feed_forward_are_honoured():
    with_ff, without = _circle_error(True), _circle_error(False)
    assert with_ff < 0.5 * without  # PX4's cascade tracks far better with the feed-forward it is given
    assert with_ff < 0.2  # PX4 defaults: ~0.15 m here
