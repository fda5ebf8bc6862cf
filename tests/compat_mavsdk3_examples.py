"""The MAVSDK-Python 3.x examples' call sequences (classic ``from mavsdk import System`` API), one after another,
against a running ``spgc sim``. Run with a MAVSDK 3 interpreter: ``python compat_mavsdk3_examples.py PORT LOGDIR``.
Prints ``PASS <example>`` for each; exits non-zero on the first failure. Waits are on conditions, not sleeps."""

import asyncio
import json
import math
import pathlib
import sys
import tempfile

from mavsdk import System
from mavsdk.action import OrbitYawBehavior
from mavsdk.failure import FailureType, FailureUnit
from mavsdk.geofence import Circle, FenceType, GeofenceData, Point, Polygon
from mavsdk.mission import MissionItem, MissionPlan
from mavsdk.mission_raw import MissionItem as RawItem
from mavsdk.offboard import PositionNedYaw
from mavsdk.telemetry import FlightMode

LAT0, LON0 = 47.397742, 8.545594
M_LAT = 6_378_137.0 * math.pi / 180.0
M_LON = M_LAT * math.cos(math.radians(LAT0))


def north(m):
    return LAT0 + m / M_LAT


def east(m):
    return LON0 + m / M_LON


async def first(gen, cond, timeout):
    async def go():
        async for x in gen:
            if cond(x):
                return x

    return await asyncio.wait_for(go(), timeout)


async def take_off(drone, alt=2.0):
    await drone.action.set_takeoff_altitude(alt)
    await drone.action.arm()
    await drone.action.takeoff()
    await first(drone.telemetry.position(), lambda p: p.relative_altitude_m > alt - 0.2, 15)


async def landed(drone, timeout=30):
    await first(drone.telemetry.armed(), lambda a: not a, timeout)


async def takeoff_and_land(drone, _):
    await take_off(drone)
    await drone.action.land()
    await landed(drone)


async def offboard(drone, _):
    await drone.action.arm()
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
    await drone.offboard.start()
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -2.0, 0.0))
    await first(drone.telemetry.position_velocity_ned(), lambda pv: pv.position.down_m < -1.8, 10)
    await drone.offboard.set_position_ned(PositionNedYaw(2.0, 0.0, -2.0, 90.0))
    await first(drone.telemetry.position_velocity_ned(), lambda pv: abs(pv.position.north_m - 2.0) < 0.2, 10)
    await drone.offboard.stop()
    await drone.action.land()
    await landed(drone)


def _mission_item(lat, lon, camera_action):
    args = dict(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=2.0, speed_m_s=3.0, is_fly_through=True,
                gimbal_pitch_deg=-45.0, gimbal_yaw_deg=0.0, camera_action=camera_action, loiter_time_s=math.nan,
                camera_photo_interval_s=math.nan, acceptance_radius_m=1.0, yaw_deg=math.nan,
                camera_photo_distance_m=math.nan)
    try:
        return MissionItem(**args, vehicle_action=MissionItem.VehicleAction.NONE)
    except (TypeError, AttributeError):
        return MissionItem(**args)


async def mission(drone, _):
    items = [_mission_item(north(3), LON0, MissionItem.CameraAction.TAKE_PHOTO),
             _mission_item(north(3), east(3), MissionItem.CameraAction.NONE)]
    await drone.mission.set_return_to_launch_after_mission(True)
    await drone.mission.upload_mission(MissionPlan(items))
    await drone.action.arm()
    await drone.mission.start_mission()
    await first(drone.mission.mission_progress(), lambda p: p.current == p.total, 40)
    await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.RETURN_TO_LAUNCH, 10)
    await landed(drone)
    await drone.mission.clear_mission()


async def mission_raw(drone, _):
    lat7, lon7 = int(round(LAT0 * 1e7)), int(round(LON0 * 1e7))
    items = [RawItem(0, 6, 22, 1, 1, 0, 0, 0, math.nan, lat7, lon7, 2.0, 0),
             RawItem(1, 2, 1001, 0, 1, -2, -2, 0, 0, 0, 0, 0.0, 0),
             RawItem(2, 6, 21, 0, 1, 0, 0, 0, math.nan, lat7, lon7, 0.0, 0)]
    await drone.mission_raw.upload_mission(items)
    down = await drone.mission_raw.download_mission()
    assert [i.command for i in down] == [22, 1001, 21], down
    await drone.mission_raw.clear_mission()


async def geofence(drone, _):
    square = [Point(north(n), east(e)) for n, e in ((-8, -8), (8, -8), (8, 8), (-8, 8))]
    data = GeofenceData([Polygon(square, FenceType.INCLUSION)], [Circle(Point(north(-5), east(5)), 1.5,
                                                                        FenceType.EXCLUSION)])
    await drone.geofence.upload_geofence(data)
    await drone.param.set_param_int("GF_ACTION", 3)
    await take_off(drone)
    home = await first(drone.telemetry.home(), lambda h: True, 5)
    await drone.action.goto_location(north(25), LON0, home.absolute_altitude_m + 2.0, 0.0)
    await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.RETURN_TO_LAUNCH, 15)
    await landed(drone)
    await drone.geofence.clear_geofence()
    await drone.param.set_param_int("GF_ACTION", 2)


async def mission_import(drone, _):
    plan = {"fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
            "mission": {"cruiseSpeed": 5, "firmwareType": 12, "hoverSpeed": 5, "vehicleType": 2, "version": 2,
                        "plannedHomePosition": [LAT0, LON0, 488.0],
                        "items": [{"type": "SimpleItem", "autoContinue": True, "command": 22, "doJumpId": 1,
                                   "frame": 3, "params": [0, 0, 0, None, LAT0, LON0, 5]},
                                  {"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": 2,
                                   "frame": 3, "params": [0, 0, 0, None, north(10), east(5), 5]}]},
            "geoFence": {"version": 2, "circles": [], "polygons": []},
            "rallyPoints": {"version": 2, "points": [[north(6), east(-4), 10.0]]}}
    path = pathlib.Path(tempfile.mkdtemp()) / "mission.plan"
    path.write_text(json.dumps(plan))
    data = await drone.mission_raw.import_qgroundcontrol_mission(str(path))
    assert len(data.mission_items) == 2 and len(data.rally_items) == 1
    await drone.mission_raw.upload_mission(data.mission_items)
    await drone.mission_raw.upload_rally_points(data.rally_items)
    await drone.mission_raw.clear_mission()


async def do_orbit(drone, _):
    await take_off(drone, 3.0)
    await drone.action.do_orbit(4.0, 2.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, north(-4), LON0, math.nan)
    await asyncio.sleep(3.0)
    p = (await first(drone.telemetry.position_velocity_ned(), lambda pv: True, 5)).position
    assert abs(math.hypot(p.north_m + 4.0, p.east_m) - 4.0) < 0.8, p
    await drone.action.return_to_launch()
    await landed(drone)


async def failure_injection(drone, _):
    await drone.param.set_param_int("SYS_FAILURE_EN", 1)
    await take_off(drone, 3.0)
    await drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, instance=0)
    await first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.LAND, 5)
    await landed(drone)
    await drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, instance=0)
    await drone.param.set_param_int("SYS_FAILURE_EN", 0)


async def logfile_download(drone, log_dir):
    entries = await drone.log_files.get_entries()
    assert len(entries) >= 2, entries
    past = min(pathlib.Path(log_dir).glob("*.tlog"), key=lambda p: p.stat().st_mtime)  # ended before this run
    target = pathlib.Path(tempfile.mkdtemp()) / "log.tlog"
    async for _progress in drone.log_files.download_log_file(entries[0], str(target)):
        pass
    assert target.read_bytes() == past.read_bytes()


EXAMPLES = [takeoff_and_land, offboard, mission, mission_raw, geofence, mission_import, do_orbit, failure_injection,
            logfile_download]


async def main(port, log_dir):
    drone = System()
    await drone.connect(system_address=f"udpin://127.0.0.1:{port}")
    await first(drone.core.connection_state(), lambda s: s.is_connected, 20)
    await first(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok, 20)
    for example in EXAMPLES:
        await asyncio.wait_for(example(drone, log_dir), 90)
        print("PASS", example.__name__, flush=True)


if __name__ == "__main__":
    asyncio.run(main(int(sys.argv[1]), sys.argv[2]))
