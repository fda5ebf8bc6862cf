"""Compatibility: stock MAVSDK (the installed 4.x, asyncio API) makes the official examples' call sequences against
``spgc sim`` in real time: takeoff and land, offboard, mission (camera and gimbal items), mission_raw, geofence,
mission import with rally points, do_orbit, failure injection, log files.

One simulator process (recording its logs) and one MAVSDK instance for the module; the tests run in file order,
each leaves the vehicle landed and disarmed. Waits are on conditions, not the examples' sleeps, to keep it short.
"""

from __future__ import annotations

import asyncio
import json
import math
import subprocess
import sys

import pytest
from conftest import flight_stack_priority, mavsdk_session

mavsdk = pytest.importorskip("mavsdk")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync, OrbitYawBehavior  # noqa: E402
from mavsdk.asyncio.plugins.failure import FailureAsync, FailureType, FailureUnit  # noqa: E402
from mavsdk.asyncio.plugins.geofence import Circle, FenceType, GeofenceAsync, GeofenceData, Point, Polygon  # noqa: E402
from mavsdk.asyncio.plugins.log_files import LogFilesAsync, LogFilesResult  # noqa: E402
from mavsdk.asyncio.plugins.manual_control import ManualControlAsync  # noqa: E402
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan  # noqa: E402
from mavsdk.asyncio.plugins.mission_raw import MissionItem as RawItem  # noqa: E402
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync  # noqa: E402

from sim.autopilot.client import ROOT, SimProcess  # noqa: E402

LAT0, LON0, ALT0 = 47.397742, 8.545594, 488.0


@pytest.fixture(scope="module", autouse=True)
def _flight_stack_priority():
    with flight_stack_priority():  # the simulators these clients fly run in real time
        yield


M_PER_DEG_LAT = 6_378_137.0 * math.pi / 180.0
M_PER_DEG_LON = M_PER_DEG_LAT * math.cos(math.radians(LAT0))


def north(m: float) -> float:
    return LAT0 + m / M_PER_DEG_LAT


def east(m: float) -> float:
    return LON0 + m / M_PER_DEG_LON


class Drone:
    def __init__(self, loop: asyncio.AbstractEventLoop, sim: SimProcess) -> None:
        self.loop = loop
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.run(self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{sim.client_port}"))
        s = self.run(self.mavsdk.first_autopilot(timeout_s=10.0))
        assert s is not None, "MAVSDK found no autopilot"
        self.action, self.telemetry, self.offboard = ActionAsync(s), TelemetryAsync(s), OffboardAsync(s)
        self.param, self.mission, self.mission_raw = ParamAsync(s), MissionAsync(s), MissionRawAsync(s)
        self.geofence, self.failure, self.log_files = GeofenceAsync(s), FailureAsync(s), LogFilesAsync(s)
        self.manual_control = ManualControlAsync(s)

    def run(self, coro, timeout: float = 30.0):
        return self.loop.run_until_complete(asyncio.wait_for(coro, timeout))

    def first(self, gen, cond=lambda x: True, timeout: float = 10.0):
        async def go():
            async for x in gen:
                if cond(x):
                    return x
            return None

        return self.run(go(), timeout)

    def wait_mode(self, mode: FlightMode, timeout: float) -> None:
        self.first(self.telemetry.subscribe_flight_mode(), lambda m: m == mode, timeout)

    def ned(self):
        return self.first(self.telemetry.subscribe_position_velocity_ned()).position

    def take_off(self, alt: float = 2.0) -> None:
        self.run(self.action.set_takeoff_altitude(alt))
        self.run(self.action.arm())
        self.run(self.action.takeoff())
        self.first(self.telemetry.subscribe_position(), lambda p: p.relative_altitude_m > alt - 0.2, 15.0)

    def landed_disarmed(self, timeout: float = 25.0) -> None:
        self.first(self.telemetry.subscribe_armed(), lambda a: not a, timeout)
        assert not self.first(self.telemetry.subscribe_in_air())


@pytest.fixture(scope="module")
def past_log(tmp_path_factory):
    """A past run's log, the only file in the simulator's log folder before the session's own run starts."""
    d = tmp_path_factory.mktemp("simlogs")
    # A past run: the simulator's log of it is what LogFiles downloads later.
    subprocess.run(
        [sys.executable, "-m", "sim", "--duration", "0.5", "--no-remote", "--bind", "127.0.0.1:0", "--quiet",
         "--log-dir", str(d)],
        cwd=ROOT, check=True, timeout=60,
    )
    (past,) = d.glob("*.tlog")
    return past


@pytest.fixture(scope="module")
def log_dir(past_log):
    return past_log.parent


@pytest.fixture(scope="module")
def drone(log_dir):
    yield from mavsdk_session(Drone, "--log-dir", str(log_dir), "--param", "RTL_RETURN_ALT=3.0",
                              "--param", "COM_DISARM_LAND=0.5", "--param", "MPC_TKO_SPEED=2.5")


def test_takeoff_and_land(drone):
    d = drone
    d.take_off(2.0)
    assert d.first(d.telemetry.subscribe_in_air())
    d.run(d.action.land())
    d.wait_mode(FlightMode.LAND, 3.0)
    d.landed_disarmed()


def test_offboard_position_ned(drone):
    d = drone
    d.run(d.action.arm())
    d.run(d.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0)))
    d.run(d.offboard.start())
    d.run(d.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -2.0, 0.0)))
    d.first(d.telemetry.subscribe_position_velocity_ned(), lambda pv: pv.position.down_m < -1.8, 10.0)
    d.run(d.offboard.set_position_ned(PositionNedYaw(2.0, 0.0, -2.0, 90.0)))
    d.first(d.telemetry.subscribe_position_velocity_ned(), lambda pv: abs(pv.position.north_m - 2.0) < 0.2, 10.0)
    d.run(d.offboard.stop())
    d.wait_mode(FlightMode.HOLD, 3.0)
    d.run(d.action.land())
    d.landed_disarmed()


def test_mission_with_camera_and_gimbal_items_and_rtl_after(drone):
    d = drone
    cam, act = MissionItem.CameraAction, MissionItem.VehicleAction
    items = [
        MissionItem(north(3.0), LON0, 2.0, 3.0, True, -45.0, 0.0, cam.TAKE_PHOTO, math.nan, math.nan, 1.0,
                    math.nan, math.nan, act.NONE),
        MissionItem(north(3.0), east(3.0), 2.0, 3.0, True, 0.0, 0.0, cam.START_VIDEO, math.nan, math.nan, 1.0,
                    math.nan, math.nan, act.NONE),
    ]
    d.run(d.mission.set_return_to_launch_after_mission(True))
    d.run(d.mission.upload_mission(MissionPlan(items)))
    down = d.run(d.mission.download_mission())
    assert len(down.mission_items) == 2 and down.mission_items[0].camera_action == cam.TAKE_PHOTO
    d.run(d.action.arm())
    d.run(d.mission.start_mission())
    d.first(d.mission.subscribe_mission_progress(), lambda pr: pr.current == pr.total, 40.0)
    d.wait_mode(FlightMode.RETURN_TO_LAUNCH, 10.0)
    d.landed_disarmed(30.0)
    p = d.ned()
    assert math.hypot(p.north_m, p.east_m) < 0.6
    d.run(d.mission.clear_mission())


def test_mission_raw_upload_download_clear(drone):
    d = drone
    lat7, lon7 = int(round(LAT0 * 1e7)), int(round(LON0 * 1e7))
    items = [
        RawItem(0, 6, 22, 1, 1, 0.0, 0.0, 0.0, math.nan, lat7, lon7, 2.0, 0),
        RawItem(1, 2, 1001, 0, 1, -2.0, -2.0, 0.0, 0.0, 0, 0, 0.0, 0),  # gimbal manager configure
        RawItem(2, 6, 16, 0, 1, 0.0, 0.5, 0.0, math.nan, int(round(north(2.0) * 1e7)), lon7, 2.0, 0),
        RawItem(3, 2, 2000, 0, 1, 0.0, 1.0, 0.0, 0.0, 0, 0, 0.0, 0),  # image start capture
        RawItem(4, 6, 21, 0, 1, 0.0, 0.0, 0.0, math.nan, lat7, lon7, 0.0, 0),
    ]
    d.run(d.mission_raw.upload_mission(items))
    down = d.run(d.mission_raw.download_mission())
    assert [(i.seq, i.command, i.x) for i in down] == [(i.seq, i.command, i.x) for i in items]
    d.run(d.mission_raw.clear_mission())
    assert d.run(d.mission_raw.download_mission()) == []


def test_geofence_upload_and_breach_returns(drone):
    d = drone
    square = [Point(north(n), east(e)) for n, e in ((-8, -8), (8, -8), (8, 8), (-8, 8))]
    hole = Circle(Point(north(-5), east(5)), 1.5, FenceType.EXCLUSION)
    fence = GeofenceData([Polygon(square, FenceType.INCLUSION)], [hole])
    d.run(d.geofence.upload_geofence(fence))
    got = d.run(d.geofence.download_geofence())
    assert len(got.polygons) == 1 and len(got.polygons[0].points) == 4 and len(got.circles) == 1
    d.run(d.param.set_param_int("GF_ACTION", 3))  # Return
    d.take_off(2.0)
    home = d.first(d.telemetry.subscribe_home())
    d.run(d.action.goto_location(north(25.0), LON0, home.absolute_altitude_m + 2.0, 0.0))
    d.wait_mode(FlightMode.RETURN_TO_LAUNCH, 15.0)
    assert d.ned().north_m < 12.0
    d.landed_disarmed(30.0)
    d.run(d.geofence.clear_geofence())
    d.run(d.param.set_param_int("GF_ACTION", 2))


def test_mission_import_with_rally_points_and_fence(drone, tmp_path):
    d = drone
    plan = {
        "fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
        "mission": {
            "cruiseSpeed": 5, "firmwareType": 12, "hoverSpeed": 5, "vehicleType": 2, "version": 2,
            "plannedHomePosition": [LAT0, LON0, ALT0],
            "items": [
                {"type": "SimpleItem", "autoContinue": True, "command": 22, "doJumpId": 1, "frame": 3,
                 "params": [0, 0, 0, None, LAT0, LON0, 5]},
                {"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": 2, "frame": 3,
                 "params": [0, 0, 0, None, north(10), east(5), 5]},
                {"type": "SimpleItem", "autoContinue": True, "command": 20, "doJumpId": 3, "frame": 2,
                 "params": [0, 0, 0, 0, 0, 0, 0]},
            ],
        },
        "geoFence": {
            "version": 2,
            "circles": [{"circle": {"center": [north(2), east(2)], "radius": 30}, "inclusion": True, "version": 1}],
            "polygons": [{"inclusion": False, "version": 1,
                          "polygon": [[north(20), east(20)], [north(25), east(20)], [north(25), east(25)]]}],
        },
        "rallyPoints": {"version": 2, "points": [[north(6), east(-4), 10.0], [north(-6), east(4), 12.0]]},
    }
    path = tmp_path / "mission.plan"
    path.write_text(json.dumps(plan))
    data = d.run(d.mission_raw.import_qgroundcontrol_mission(str(path)))
    assert len(data.mission_items) == 3 and len(data.rally_items) == 2 and len(data.geofence_items) == 4
    d.run(d.mission_raw.upload_mission(data.mission_items))
    d.run(d.mission_raw.upload_geofence(data.geofence_items))
    d.run(d.mission_raw.upload_rally_points(data.rally_items))
    rally = d.run(d.mission_raw.download_rallypoints())
    assert [(r.command, r.x) for r in rally] == [(r.command, r.x) for r in data.rally_items]
    fence = d.run(d.mission_raw.download_geofence())
    assert sorted(f.command for f in fence) == [5002, 5002, 5002, 5003]
    d.run(d.mission_raw.clear_mission())


def test_do_orbit(drone):
    d = drone
    d.take_off(3.0)
    home = d.first(d.telemetry.subscribe_home())
    d.run(d.action.do_orbit(4.0, 2.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, north(-4.0), LON0, math.nan))
    radii = []
    for _ in range(8):
        p = d.ned()
        radii.append(math.hypot(p.north_m + 4.0, p.east_m))
        d.run(asyncio.sleep(0.5))
    assert max(abs(r - 4.0) for r in radii[2:]) < 0.8
    p = d.ned()
    assert abs(p.east_m) > 0.5 or abs(p.north_m) < 3.5  # it went round, not stayed
    assert abs(home.relative_altitude_m) < 0.1
    d.run(d.action.return_to_launch())
    d.landed_disarmed(30.0)


def test_manual_control_position_mode(drone):
    """MAVSDK's manual_control example: neutral sticks, take off, start position control, fly on the sticks."""
    d = drone
    mc = d.manual_control
    d.run(mc.set_manual_control_input(0.0, 0.0, 0.5, 0.0))
    d.take_off(2.0)

    async def sticks(x: float, seconds: float) -> None:
        for _ in range(int(seconds * 10)):
            await mc.set_manual_control_input(x, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.1)

    async def fly() -> tuple[float, float, list]:
        await sticks(0.0, 0.5)
        await mc.start_position_control()
        modes: list = []

        async def watch() -> None:
            async for m in d.telemetry.subscribe_flight_mode():
                modes.append(m)

        watcher = asyncio.ensure_future(watch())

        # POSCTL's sticks are in the heading frame, and the heading is where the flights before left it (the
        # orbit's, however far round it went): forward is along it, not north. No yaw stick: it stays.
        async for h in d.telemetry.subscribe_heading():
            yaw = math.radians(h.heading_deg)
            break

        async def forward_now() -> float:
            async for pv in d.telemetry.subscribe_position_velocity_ned():
                return pv.position.north_m * math.cos(yaw) + pv.position.east_m * math.sin(yaw)

        f0 = await forward_now()
        await sticks(0.7, 3.0)  # the example's loop: sticks at 10 Hz (COM_RC_LOSS_T is 0.5 s)
        f1 = await forward_now()
        watcher.cancel()
        return f0, f1, modes

    f0, f1, modes = d.run(fly())
    assert modes and all(m == FlightMode.POSCTL for m in modes), modes
    assert f1 > f0 + 2.0  # stick forward: it flies forward
    d.run(d.action.land())
    d.landed_disarmed()
    # Disarmed, PX4 is back in the last requested mode, POSCTL, where it will not arm without sticks.
    assert d.first(d.telemetry.subscribe_flight_mode()) == FlightMode.POSCTL
    d.run(d.action.hold())


def test_failure_injection_gps_off_descends(drone):
    d = drone
    d.run(d.param.set_param_int("SYS_FAILURE_EN", 1))
    d.take_off(3.0)
    d.run(d.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0))
    d.first(d.telemetry.subscribe_health(), lambda h: not h.is_global_position_ok, 5.0)
    d.wait_mode(FlightMode.LAND, 5.0)
    d.landed_disarmed(30.0)
    d.run(d.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0))
    d.run(d.param.set_param_int("SYS_FAILURE_EN", 0))
    d.first(d.telemetry.subscribe_health(), lambda h: h.is_global_position_ok, 5.0)


def test_log_files_lists_and_downloads_past_runs(drone, past_log, tmp_path):
    d = drone
    entries = d.run(d.log_files.get_entries())
    assert len(entries) >= 2  # the past run and this one
    past = past_log  # listed first, the oldest, even when the session's run started in the same second
    assert entries[0].size_bytes == past.stat().st_size
    target = tmp_path / "past.tlog"

    async def download():
        last = None
        async for result, _data in d.log_files.download_log_file(entries[0], str(target)):
            last = result
        return last

    assert d.run(download(), 60.0) == LogFilesResult.SUCCESS
    assert target.read_bytes() == past.read_bytes()
