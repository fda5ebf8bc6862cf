"""A stock MAVSDK 4.1 client (the ``mavsdk`` package, asyncio API) flies ``spgc sim`` in real time.

One simulator process and one MAVSDK instance for the module (each real-time scenario costs seconds); the tests
run in file order and each leaves the vehicle landed and disarmed.
"""

from __future__ import annotations

import asyncio
import math
import time

import pytest
from conftest import flight_stack_priority, mavsdk_session

mavsdk = pytest.importorskip("mavsdk")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import Attitude, OffboardAsync, PositionNedYaw  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError, ParamResult  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync  # noqa: E402

from sim.autopilot.client import SimProcess  # noqa: E402


class Drone:
    def __init__(self, loop: asyncio.AbstractEventLoop, sim: SimProcess) -> None:
        self.loop = loop
        self.sim = sim
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.handle = self.run(self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{sim.client_port}"))
        self.system = self.run(self.mavsdk.first_autopilot(timeout_s=10.0))
        assert self.system is not None, "MAVSDK found no autopilot"
        self.attach()

    def attach(self) -> None:
        s = self.system
        self.action, self.telemetry, self.offboard = ActionAsync(s), TelemetryAsync(s), OffboardAsync(s)
        self.param, self.mission = ParamAsync(s), MissionRawAsync(s)

    def run(self, coro, timeout: float = 30.0):
        return self.loop.run_until_complete(asyncio.wait_for(coro, timeout))


async def first(gen, cond=lambda x: True):
    async for x in gen:
        if cond(x):
            return x
    return None


@pytest.fixture(scope="module", autouse=True)
def _flight_stack_priority():
    with flight_stack_priority():  # the simulator this client flies runs in real time
        yield


@pytest.fixture(scope="module")
def drone(_flight_stack_priority):
    yield from mavsdk_session(Drone, "--param", "RTL_RETURN_ALT=3.0", "--param", "COM_DISARM_LAND=0.5")


def _mode(d: Drone) -> FlightMode:
    return d.run(first(d.telemetry.subscribe_flight_mode()), 5.0)


def _wait_mode(d: Drone, mode: FlightMode, timeout: float) -> None:
    d.run(first(d.telemetry.subscribe_flight_mode(), lambda m: m == mode), timeout)


def _wait_landed_disarmed(d: Drone, timeout: float) -> None:
    d.run(first(d.telemetry.subscribe_armed(), lambda a: not a), timeout)
    assert not d.run(first(d.telemetry.subscribe_in_air()), 5.0)


def _position_ned(d: Drone):
    return d.run(first(d.telemetry.subscribe_position_velocity_ned()), 5.0).position


def test_connects_and_reports_telemetry(drone):
    d = drone
    pos = d.run(first(d.telemetry.subscribe_position()), 5.0)
    assert pos.latitude_deg == pytest.approx(47.397742, abs=1e-5) and abs(pos.relative_altitude_m) < 0.1
    q = d.run(first(d.telemetry.subscribe_attitude_quaternion()), 5.0)
    assert math.isclose(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z, 1.0, abs_tol=1e-5)
    assert _mode(d) == FlightMode.HOLD
    assert d.run(first(d.telemetry.subscribe_armed()), 5.0) is False
    assert d.run(first(d.telemetry.subscribe_in_air()), 5.0) is False
    bat = d.run(first(d.telemetry.subscribe_battery()), 5.0)
    assert bat.remaining_percent == pytest.approx(100.0) and bat.voltage_v > 14
    assert d.run(first(d.telemetry.subscribe_health_all_ok(), lambda ok: ok), 8.0)
    health = d.run(first(d.telemetry.subscribe_health()), 5.0)
    assert health.is_armable and health.is_home_position_ok
    home = d.run(first(d.telemetry.subscribe_home()), 5.0)
    assert home.relative_altitude_m == pytest.approx(0.0, abs=0.05)


def test_params_get_set_and_unknown(drone):
    d = drone
    d.run(d.action.set_takeoff_altitude(2.0))
    assert d.run(d.action.get_takeoff_altitude()) == pytest.approx(2.0)
    assert d.run(d.param.get_param_float("COM_OF_LOSS_T")) == pytest.approx(1.0)
    d.run(d.param.set_param_int("COM_OBL_RC_ACT", 5))  # Hold, explicitly
    assert d.run(d.param.get_param_int("COM_OBL_RC_ACT")) == 5
    with pytest.raises(ParamError) as err:
        d.run(d.param.get_param_float("NO_SUCH_PARAM"))
    assert err.value.result == ParamResult.DOES_NOT_EXIST
    with pytest.raises(ParamError) as err:
        d.run(d.param.get_param_int("COM_OF_LOSS_T"))
    assert err.value.result == ParamResult.WRONG_TYPE


def test_arm_takeoff_hold_goto_offboard_position_attitude_and_loss_fallback(drone):
    d = drone
    d.run(d.action.arm())
    assert d.run(first(d.telemetry.subscribe_armed(), lambda a: a), 3.0)
    d.run(d.action.takeoff())
    d.run(first(d.telemetry.subscribe_position(), lambda p: p.relative_altitude_m > 1.85), 10.0)
    assert d.run(first(d.telemetry.subscribe_in_air()), 3.0)
    _wait_mode(d, FlightMode.HOLD, 4.0)
    d.run(d.action.hold())
    home = d.run(first(d.telemetry.subscribe_home()), 5.0)
    north = home.latitude_deg + 3.0 / 111_195
    d.run(d.action.goto_location(north, home.longitude_deg, home.absolute_altitude_m + 2.5, 0.0))
    d.run(
        first(
            d.telemetry.subscribe_position_velocity_ned(),
            lambda pv: abs(pv.position.north_m - 3.0) < 0.3 and abs(pv.position.down_m + 2.5) < 0.3,
        ),
        10.0,
    )
    # Offboard with position setpoints.
    d.run(d.offboard.set_position_ned(PositionNedYaw(3.0, 2.0, -2.0, 0.0)))
    d.run(d.offboard.start())
    _wait_mode(d, FlightMode.OFFBOARD, 3.0)
    d.run(
        first(
            d.telemetry.subscribe_position_velocity_ned(),
            lambda pv: abs(pv.position.east_m - 2.0) < 0.15 and abs(pv.position.down_m + 2.0) < 0.15,
        ),
        8.0,
    )
    # Attitude setpoints: level at above-hover thrust climbs.
    z0 = _position_ned(d).down_m
    d.run(d.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.55)))
    d.run(first(d.telemetry.subscribe_position_velocity_ned(), lambda pv: pv.position.down_m < z0 - 0.5), 5.0)
    d.run(d.offboard.set_position_ned(PositionNedYaw(3.0, 2.0, -3.0, 0.0)))
    assert d.run(d.offboard.is_active())
    # Offboard loss: the link drops (MAVSDK's stream stops); after COM_OF_LOSS_T the vehicle holds.
    d.run(d.mavsdk.remove_connection(d.handle))
    time.sleep(2.0)
    d.handle = d.run(d.mavsdk.add_any_connection(f"udpin://127.0.0.1:{d.sim.client_port}"))
    d.system = d.run(d.mavsdk.first_autopilot(timeout_s=10.0))
    d.attach()
    _wait_mode(d, FlightMode.HOLD, 5.0)
    p = _position_ned(d)
    assert abs(p.east_m - 2.0) < 1.0 and p.down_m < -1.0  # it stopped and hovers, it did not fall or wander


def test_rtl_lands_and_disarms(drone):
    d = drone
    d.run(d.action.return_to_launch())
    _wait_mode(d, FlightMode.RETURN_TO_LAUNCH, 3.0)
    _wait_landed_disarmed(d, 25.0)
    p = _position_ned(d)
    assert math.hypot(p.north_m, p.east_m) < 0.6


def test_mission_upload_download_and_flight(drone):
    d = drone
    home = d.run(first(d.telemetry.subscribe_home()), 5.0)
    lat7, lon7 = int(round(home.latitude_deg * 1e7)), int(round(home.longitude_deg * 1e7))
    east7 = lon7 + int(round(2.0 / (111_195 * math.cos(math.radians(home.latitude_deg))) * 1e7))
    frame = 6  # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [
        MissionItem(0, frame, 22, 1, 1, 0.0, 0.0, 0.0, math.nan, lat7, lon7, 2.0, 0),
        MissionItem(1, frame, 16, 0, 1, 0.0, 0.5, 0.0, math.nan, lat7, east7, 2.0, 0),
        MissionItem(2, frame, 21, 0, 1, 0.0, 0.0, 0.0, math.nan, lat7, east7, 0.0, 0),
    ]
    d.run(d.mission.upload_mission(items))
    down = d.run(d.mission.download_mission())
    assert [(i.seq, i.command, i.y) for i in down] == [(i.seq, i.command, i.y) for i in items]
    # The last mode asked for before the RTL was Offboard (the loss fallback is a failsafe, not a request):
    # PX4 returns to it on disarm and will not arm there without setpoints, so a user picks Hold first.
    assert _mode(d) == FlightMode.OFFBOARD
    d.run(d.action.hold())
    d.run(d.action.arm())
    d.run(d.mission.start_mission())
    _wait_mode(d, FlightMode.MISSION, 3.0)
    d.run(first(d.mission.subscribe_mission_progress(), lambda pr: pr.current >= 2), 20.0)
    _wait_landed_disarmed(d, 15.0)
    p = _position_ned(d)
    assert abs(p.east_m - 2.0) < 0.5
    d.run(d.mission.clear_mission())
    assert d.run(d.mission.download_mission()) == []
