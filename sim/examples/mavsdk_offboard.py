"""A plain MAVSDK script, as a PX4 user already has it: connect, arm, take off, fly offboard, land.

It flies ``spgc sim`` unchanged, exactly as it would fly PX4 SITL:

    spgc sim &                                    # or: python -m sim   (PX4 SITL's ports: sends to :14540)
    python sim/examples/mavsdk_offboard.py        # MAVSDK listens on udpin://0.0.0.0:14540

Uses the ``mavsdk`` package (4.x, the native binding; asyncio API).
"""

from __future__ import annotations

import argparse
import asyncio

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync


async def fly(url: str, altitude: float, leg: float) -> None:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(url)
        print("waiting for the vehicle ...")
        drone = await mavsdk.first_autopilot(timeout_s=30.0)
        if drone is None:
            raise SystemExit("no autopilot found")
        action, offboard, telemetry = ActionAsync(drone), OffboardAsync(drone), TelemetryAsync(drone)
        await take_off(action, telemetry, altitude)
        await fly_square(offboard, telemetry, altitude, leg)
        await land(action, telemetry)


async def take_off(action: ActionAsync, telemetry: TelemetryAsync, altitude: float) -> None:
    async for health in telemetry.subscribe_health():
        if health.is_global_position_ok and health.is_home_position_ok:
            break
    print("-- arming")
    await action.set_takeoff_altitude(altitude)
    await action.arm()
    print("-- taking off")
    await action.takeoff()
    async for position in telemetry.subscribe_position():
        if position.relative_altitude_m > altitude - 0.2:
            break


async def fly_square(offboard: OffboardAsync, telemetry: TelemetryAsync, altitude: float, leg: float) -> None:
    print("-- starting offboard")
    await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -altitude, 0.0))
    await offboard.start()
    for north, east in ((leg, 0.0), (leg, leg), (0.0, 0.0)):
        print(f"-- going to {north:.1f} N {east:.1f} E")
        await offboard.set_position_ned(PositionNedYaw(north, east, -altitude, 0.0))
        async for pv in telemetry.subscribe_position_velocity_ned():
            p = pv.position
            if abs(p.north_m - north) < 0.2 and abs(p.east_m - east) < 0.2:
                break
    print("-- stopping offboard")
    await offboard.stop()


async def land(action: ActionAsync, telemetry: TelemetryAsync) -> None:
    print("-- landing")
    await action.land()
    async for in_air in telemetry.subscribe_in_air():
        if not in_air:
            break
    async for armed in telemetry.subscribe_armed():
        if not armed:
            break
    print("-- landed and disarmed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="udpin://0.0.0.0:14540", help="MAVSDK connection URL")
    parser.add_argument("--altitude", type=float, default=2.5, help="take-off height (m)")
    parser.add_argument("--leg", type=float, default=2.0, help="side of the offboard square (m)")
    args = parser.parse_args()
    asyncio.run(fly(args.url, args.altitude, args.leg))


if __name__ == "__main__":
    main()
