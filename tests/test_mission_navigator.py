"""The mission navigator on its own: it reads a NavContext and returns a NavIntent; the autopilot applies it."""

from __future__ import annotations

import math

import numpy as np

from sim.autopilot.geo import GeoOrigin
from sim.autopilot.heartbeat_modes import FlightMode
from sim.autopilot.mission import (
    DO_CHANGE_SPEED,
    DO_SET_HOME,
    NAV_DELAY,
    NAV_RTL,
    NAV_WAYPOINT,
    MissionItem,
    MissionStore,
    NavContext,
)
from sim.autopilot.transport import mavlink

PARAMS = {"NAV_ACC_RAD": 2.0, "NAV_MC_ALT_RAD": 0.8, "MPC_LAND_SPEED": 0.7}


def _item(seq: int, command: int, frame: int = mavlink.MAV_FRAME_MISSION, p1: float = 0.0, p2: float = 0.0,
          x: int = 0, y: int = 0, z: float = 0.0) -> MissionItem:
    return MissionItem(seq, frame, command, 0, 1, p1, p2, 0.0, math.nan, x, y, z)


def _store(*items: MissionItem) -> MissionStore:
    store = MissionStore()
    store.lists[0] = list(items)
    store.start()
    return store


def _nav(t: float = 0.0, p=(0.0, 0.0, -5.0)) -> NavContext:
    return NavContext(t=t, p=np.array(p, dtype=float), home=np.zeros(3), origin=GeoOrigin(), hold_yaw=0.25,
                      in_air=True, has_flown=True, param=PARAMS.__getitem__)


def test_speed_change_and_return_are_asked_for_not_done() -> None:
    store = _store(_item(0, DO_CHANGE_SPEED, p2=3.5), _item(1, NAV_RTL))
    want = store.setpoint(_nav())
    assert want.mode is FlightMode.RTL and want.cruise == 3.5 and want.setpoint is None and not want.ended
    assert store.reached == [0, 1] and store.current == 2


def test_waypoint_setpoint_then_hold_then_end() -> None:
    wp = _item(0, NAV_WAYPOINT, mavlink.MAV_FRAME_LOCAL_NED, p1=1.0, x=10_000, y=-20_000, z=-5.0)  # x, y in 1e-4 m
    store = _store(wp)
    far = store.setpoint(_nav(p=(0.0, 0.0, -5.0)))
    assert far.setpoint is not None and far.setpoint.position == (1.0, -2.0, -5.0) and far.setpoint.yaw == 0.25
    assert far.cruise is None and far.home is None
    at = store.setpoint(_nav(t=10.0, p=(1.0, -2.0, -5.0)))  # reached: hold 1 s from now
    assert at.setpoint is not None and store.current == 0
    done = store.setpoint(_nav(t=11.0, p=(1.0, -2.0, -5.0)))
    assert done.ended and store.finished and store.reached == [0]


def test_new_home_applies_to_the_items_after_it_in_the_same_call() -> None:
    # A waypoint relative to home after DO_SET_HOME: its altitude counts from the new home.
    rel = _item(1, NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, z=2.0)
    store = _store(_item(0, DO_SET_HOME, p1=1.0), rel)
    want = store.setpoint(_nav(p=(3.0, 4.0, -10.0)))
    assert want.home is not None and want.home.tolist() == [3.0, 4.0, -10.0]
    assert want.setpoint is not None and want.setpoint.position == (3.0, 4.0, -12.0)


def test_delay_holds_where_it_is() -> None:
    store = _store(_item(0, NAV_DELAY, p1=2.0))
    hold = store.setpoint(_nav(t=1.0, p=(5.0, 6.0, -7.0)))
    assert hold.setpoint is not None and hold.setpoint.position == (5.0, 6.0, -7.0)
    assert store.setpoint(_nav(t=3.0)).ended
