"""PX4 behaviour of the simulator's autopilot, through its real protocol code in-process (sim time, no sockets).

Each test builds the Server as ``python -m sim`` does and talks pymavlink to it through in-memory queues.
"""

from __future__ import annotations

import math

import pytest

from sim.autopilot.heartbeat_modes import FlightMode
from sim.autopilot.inprocess_peer import InProcessPeer
from sim.autopilot.transport import mavlink

M = mavlink
NAN = math.nan
OFFBOARD_CUSTOM = 6 << 16


def _pos_sp(x: float, y: float, z: float) -> M.MAVLink_message:
    return M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, 2552, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0
    )


def _takeoff(peer: InProcessPeer, alt: float = 3.0) -> None:
    peer.ap.params.set("MIS_TAKEOFF_ALT", alt)
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(22) == M.MAV_RESULT_ACCEPTED
    assert peer.run(15.0, lambda: peer.ap.mode is FlightMode.HOLD and -peer.ap.state.p[2] > alt - 0.3)


def test_set_mode_message_is_do_set_mode_and_a_mavros_offboard_takeoff_climbs():
    peer = InProcessPeer()
    peer.stream = _pos_sp(0.0, 0.0, -2.0)
    peer.run(1.0)  # MAVROS's tutorial streams setpoints before asking for OFFBOARD
    peer.send(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD_CUSTOM))
    acks = peer.take("COMMAND_ACK")
    assert [(a.command, a.result) for a in acks] == [(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_ACCEPTED)]
    assert acks[0].target_system == 255 and acks[0].target_component == 190
    assert peer.ap.mode is FlightMode.OFFBOARD
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.run(8.0, lambda: -peer.ap.state.p[2] > 1.9)
    hb = peer.take("HEARTBEAT")[-1]
    assert hb.custom_mode == OFFBOARD_CUSTOM and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_set_mode_refusals_are_acked_like_do_set_mode():
    peer = InProcessPeer()
    _takeoff(peer, 2.0)
    # Armed, no setpoints: PX4 refuses OFFBOARD with TEMPORARILY_REJECTED and says why.
    peer.send(M.MAVLink_set_mode_message(1, 1 | 128, OFFBOARD_CUSTOM))
    ack = peer.take("COMMAND_ACK")[-1]
    assert ack.command == M.MAV_CMD_DO_SET_MODE and ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
    peer.run(0.1)
    assert any("offboard" in t for t in peer.texts())
    # RTL through SET_MODE (main 4, sub 5).
    peer.send(M.MAVLink_set_mode_message(1, 1 | 128, (4 << 16) | (5 << 24)))
    assert peer.take("COMMAND_ACK")[-1].result == M.MAV_RESULT_ACCEPTED and peer.ap.mode is FlightMode.RTL
    # A SET_MODE for another vehicle is not ours.
    peer.send(M.MAVLink_set_mode_message(7, 1, (4 << 16) | (3 << 24)))
    assert not peer.take("COMMAND_ACK") and peer.ap.mode is FlightMode.RTL


@pytest.mark.parametrize("base", [0, 1])
def test_set_mode_without_custom_bit_is_unsupported_as_px4(base):
    peer = InProcessPeer()
    peer.send(M.MAVLink_set_mode_message(1, base, (4 << 16) | (3 << 24) if base else 0))
    ack = peer.take("COMMAND_ACK")[-1]
    assert ack.result == (M.MAV_RESULT_ACCEPTED if base else M.MAV_RESULT_UNSUPPORTED)


# -- mission protocol: all three types ---------------------------------------------------------------------------

LAT0, LON0 = 47.397742, 8.545594


def _item(seq, command, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, p1=0.0, p2=0.0, p3=0.0, p4=0.0,
          lat=LAT0, lon=LON0, z=5.0, mtype=0):
    return M.MAVLink_mission_item_int_message(
        1, 1, seq, frame, command, 0, 1, p1, p2, p3, p4, int(round(lat * 1e7)), int(round(lon * 1e7)), z, mtype
    )


def _upload(peer: InProcessPeer, items, mtype=0) -> int:
    """Upload as MAVSDK does; the final MISSION_ACK type."""
    peer.send(M.MAVLink_mission_count_message(1, 1, len(items), mtype))
    for _ in range(len(items) + 1):
        reqs = peer.take("MISSION_REQUEST_INT")
        acks = peer.take("MISSION_ACK")
        if acks:
            return int(acks[-1].type)
        assert reqs, "no MISSION_REQUEST_INT"
        peer.send(items[reqs[-1].seq])
    raise AssertionError("upload did not finish")


def _north(m: float) -> float:
    return LAT0 + math.degrees(m / 6_378_137.0)


def _east(m: float) -> float:
    return LON0 + math.degrees(m / (6_378_137.0 * math.cos(math.radians(LAT0))))


def _square(half: float, command=M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, count=4):
    corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
    return [
        _item(i, command, p1=count, lat=_north(n), lon=_east(e), z=0.0, mtype=1) for i, (n, e) in enumerate(corners)
    ]


def test_fence_polygons_and_circles_upload_with_px4_vertex_rules_and_download_back():
    peer = InProcessPeer()
    assert _upload(peer, _square(20.0), 1) == M.MAV_MISSION_ACCEPTED
    assert len(peer.ap.geofence.fence.areas) == 0  # built on the next step
    peer.run(0.01)
    assert len(peer.ap.geofence.fence.areas) == 1
    # Too few vertices, a count that disagrees with the polygon, a zero-radius circle: MAV_MISSION_ERROR.
    assert _upload(peer, _square(20.0, count=2)[:2], 1) == M.MAV_MISSION_ERROR
    assert _upload(peer, _square(20.0, count=5), 1) == M.MAV_MISSION_ERROR
    bad_circle = [_item(0, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, p1=0.0, mtype=1)]
    assert _upload(peer, bad_circle, 1) == M.MAV_MISSION_ERROR
    # A waypoint is no fence item.
    assert _upload(peer, [_item(0, 16, mtype=1)], 1) == M.MAV_MISSION_UNSUPPORTED
    mixed = _square(30.0) + [
        _item(4, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, p1=5.0, lat=_north(10), lon=_east(10), z=0, mtype=1),
        *[_item(5 + i, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, p1=3, lat=_north(n), lon=_east(e), z=0,
                mtype=1) for i, (n, e) in enumerate([(-20, -20), (-20, -10), (-10, -15)])],
    ]
    assert _upload(peer, mixed, 1) == M.MAV_MISSION_ACCEPTED
    peer.run(0.01)
    fence = peer.ap.geofence.fence
    assert len(fence.areas) == 3
    import numpy as np

    assert fence.inside(np.array([0.0, 0.0])) and not fence.inside(np.array([10.0, 10.0]))
    assert not fence.inside(np.array([-17.0, -15.0])) and not fence.inside(np.array([40.0, 0.0]))
    peer.send(M.MAVLink_mission_request_list_message(1, 1, 1))
    assert peer.take("MISSION_COUNT")[-1].count == len(mixed)
    peer.send(M.MAVLink_mission_request_int_message(1, 1, 4, 1))
    item = peer.take("MISSION_ITEM_INT")[-1]
    assert item.command == M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION and item.param1 == 5.0 and item.mission_type == 1


def test_mission_accepts_what_px4_accepts_camera_gimbal_and_rejects_the_rest():
    peer = InProcessPeer()
    mf = M.MAV_FRAME_MISSION
    items = [
        _item(0, 22, z=5.0),
        _item(1, 1001, mf, p1=-2, p2=-2, lat=0, lon=0, z=0),  # DO_GIMBAL_MANAGER_CONFIGURE (MAVSDK 4's mission)
        _item(2, 1000, mf, p1=-45, p2=0, lat=0, lon=0, z=0),  # DO_GIMBAL_MANAGER_PITCHYAW
        _item(3, 2000, mf, lat=0, lon=0, z=0),  # IMAGE_START_CAPTURE
        _item(4, 206, mf, p1=10, lat=0, lon=0, z=0),  # DO_SET_CAM_TRIGG_DIST
        _item(5, 16, lat=_north(5), lon=_east(0), z=5.0),
        _item(6, 178, mf, p1=1, p2=3, lat=0, lon=0, z=0),
        _item(7, 93, mf, p1=0.5, lat=0, lon=0, z=0),  # NAV_DELAY
        _item(8, 177, mf, p1=5, p2=1, lat=0, lon=0, z=0),  # DO_JUMP to item 5, once
        _item(9, 21, lat=_north(5), lon=_east(0), z=0.0),
    ]
    assert _upload(peer, items) == M.MAV_MISSION_ACCEPTED
    assert _upload(peer, [_item(0, 16, M.MAV_FRAME_BODY_FRD)]) == M.MAV_MISSION_UNSUPPORTED_FRAME
    assert _upload(peer, [_item(0, 2000)]) == M.MAV_MISSION_UNSUPPORTED  # a camera item needs MAV_FRAME_MISSION
    assert _upload(peer, [_item(0, 31000, mf)]) == M.MAV_MISSION_UNSUPPORTED
    assert _upload(peer, [_item(0, 201, p1=2)]) == M.MAV_MISSION_INVALID_PARAM1  # ROI_WPINDEX needs frame MISSION
    assert _upload(peer, [_item(0, M.MAV_CMD_NAV_RALLY_POINT)]) == M.MAV_MISSION_UNSUPPORTED  # rally in a mission
    assert _upload(peer, items) == M.MAV_MISSION_ACCEPTED
    peer.ap.params.set("COM_DISARM_LAND", 0.5)
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    assert peer.run(60.0, lambda: not peer.ap.armed)
    reached = [m.seq for m in peer.take("MISSION_ITEM_REACHED")]
    assert reached.count(5) == 2 and reached.count(8) == 2 and reached[-1] == 9  # the jump was taken once
    assert abs(peer.ap.state.p[0] - 5.0) < 0.6


def test_rally_points_upload_and_rtl_goes_to_the_closest_safe_point():
    peer = InProcessPeer("--param", "RTL_RETURN_ALT=4", "--param", "RTL_DESCEND_ALT=3")
    rally = [_item(0, M.MAV_CMD_NAV_RALLY_POINT, lat=_north(8), lon=_east(0), z=0.0, mtype=2)]
    assert _upload(peer, [_item(0, 16, mtype=2)], 2) == M.MAV_MISSION_UNSUPPORTED
    assert _upload(peer, rally, 2) == M.MAV_MISSION_ACCEPTED
    _takeoff(peer, 3.0)
    peer.ap.reposition(np.array([10.0, 0.0, -3.0]), NAN, NAN)
    assert peer.run(15.0, lambda: abs(peer.ap.state.p[0] - 10.0) < 0.3)
    assert peer.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    assert peer.run(40.0, lambda: not peer.ap.in_air())
    assert abs(peer.ap.state.p[0] - 8.0) < 0.6 and abs(peer.ap.state.p[1]) < 0.6


import numpy as np  # noqa: E402

# -- geofence enforcement: fly out over MAVLink ------------------------------------------------------------------

@pytest.mark.parametrize(
    ("action", "mode"),
    [(1, FlightMode.HOLD), (2, FlightMode.HOLD), (3, FlightMode.RTL), (5, FlightMode.LAND), (4, None), (0, None)],
)
def test_flying_out_of_the_fence_triggers_gf_action(action, mode):
    peer = InProcessPeer("--param", f"GF_ACTION={action}")
    assert _upload(peer, _square(6.0), 1) == M.MAV_MISSION_ACCEPTED
    _takeoff(peer, 2.0)
    # Fly north through the fence with DO_REPOSITION, as MAVSDK's goto_location does.
    peer.command(M.MAV_CMD_DO_REPOSITION, [NAN, 1, NAN, NAN, _north(30.0), _east(0.0), 488.0 + 2.0], use_int=True,
                 frame=M.MAV_FRAME_GLOBAL_INT)
    peer.run(6.0, lambda: peer.ap.geofence.breaches > 0)
    texts = peer.texts()
    if action == 0:
        assert peer.ap.mode is FlightMode.HOLD and peer.ap.state.p[0] > 6.0  # none: it just flies on
        assert not any("Geofence" in t for t in texts)
        return
    assert peer.ap.geofence.breaches == 1 and any("Geofence violated" in t for t in texts)
    if action == 4:
        assert peer.ap.terminated and not peer.ap.armed
        return
    if action == 1:
        peer.run(3.0)
        assert peer.ap.state.p[0] > 12.0  # warning only: the reposition goes on
        return
    assert peer.ap.mode is mode
    if action == 2:
        peer.run(3.0)
        assert peer.ap.state.p[0] < 9.0  # stopped near the boundary


def test_gf_max_hor_and_ver_dist_from_home():
    peer = InProcessPeer("--param", "GF_MAX_VER_DIST=4", "--param", "GF_MAX_HOR_DIST=5", "--param", "GF_ACTION=3")
    _takeoff(peer, 3.0)
    assert peer.ap.geofence.breaches == 0
    peer.ap.reposition(np.array([0.0, 0.0, -8.0]), NAN, NAN)
    assert peer.run(6.0, lambda: peer.ap.geofence.breaches == 1)
    assert peer.ap.mode is FlightMode.RTL and -peer.ap.state.p[2] < 5.0
    peer2 = InProcessPeer("--param", "GF_MAX_HOR_DIST=5", "--param", "GF_ACTION=5")
    _takeoff(peer2, 2.0)
    peer2.ap.reposition(np.array([0.0, 20.0, -2.0]), NAN, NAN)
    assert peer2.run(8.0, lambda: peer2.ap.geofence.breaches == 1)
    assert peer2.ap.mode is FlightMode.LAND and peer2.ap.state.p[1] < 7.0


def test_mission_outside_the_fence_is_infeasible():
    peer = InProcessPeer()
    assert _upload(peer, _square(10.0), 1) == M.MAV_MISSION_ACCEPTED
    peer.run(0.01)
    assert _upload(peer, [_item(0, 22, z=3.0), _item(1, 16, lat=_north(30), lon=_east(0), z=3.0)]) == 0
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_DENIED
    peer.run(0.01)
    assert any("geofence violation for waypoint 2" in t for t in peer.texts())


# -- RTL, mission end and takeoff as PX4 -------------------------------------------------------------------------

def test_rtl_descends_fast_to_rtl_descend_alt_then_slows_to_land_speed():
    peer = InProcessPeer("--param", "RTL_RETURN_ALT=8", "--param", "RTL_DESCEND_ALT=6", "--param",
                         "MPC_LAND_ALT1=4", "--param", "MPC_LAND_ALT2=2", "--param", "MPC_Z_VEL_MAX_UP=5",
                         "--param", "MPC_TKO_SPEED=5")
    _takeoff(peer, 11.0)
    assert peer.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    samples = []
    for _ in range(300):
        peer.run(0.1)
        samples.append((-peer.ap.state.p[2], peer.ap.state.v[2]))
        if not peer.ap.in_air():
            break
    assert not peer.ap.in_air()
    fast = [vz for h, vz in samples if 6.5 < h < 10.0]
    slow = [vz for h, vz in samples if 0.4 < h < 1.8]
    assert max(fast) > 1.3  # MPC_Z_V_AUTO_DN (1.5 m/s) down to RTL_DESCEND_ALT, not the 0.7 m/s land speed
    assert max(slow) < 0.85  # MPC_LAND_SPEED below MPC_LAND_ALT2
    assert any(abs(h - 6.0) < 0.3 for h, _ in samples)  # passed RTL_DESCEND_ALT


def test_takeoff_while_flying_is_answered_as_px4():
    peer = InProcessPeer()
    _takeoff(peer, 3.0)
    peer.ap.params.set("MIS_TAKEOFF_ALT", 6.0)
    assert peer.command(22) == M.MAV_RESULT_ACCEPTED and peer.ap.mode is FlightMode.TAKEOFF
    assert peer.run(10.0, lambda: peer.ap.mode is FlightMode.HOLD)
    assert abs(peer.ap.state.p[2] + 6.0) < 0.4
    peer.ap.params.set("MIS_TAKEOFF_ALT", 2.0)
    peer.texts()
    assert peer.command(22) == M.MAV_RESULT_ACCEPTED
    peer.run(3.0)
    assert any("Already higher than takeoff altitude" in t for t in peer.texts())
    assert abs(peer.ap.state.p[2] + 6.0) < 0.4 and peer.ap.mode is FlightMode.HOLD


def test_end_of_mission_loiters_in_mission_mode():
    peer = InProcessPeer()
    assert _upload(peer, [_item(0, 22, z=3.0), _item(1, 16, lat=_north(4.0), lon=LON0, z=3.0)]) == 0
    assert peer.command(400, [1]) == M.MAV_RESULT_ACCEPTED
    assert peer.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    assert peer.run(20.0, lambda: peer.ap.mission.finished)
    peer.run(3.0)
    assert peer.ap.mode is FlightMode.MISSION and peer.ap.in_air()
    assert abs(peer.ap.state.p[0] - 4.0) < 0.6 and abs(peer.ap.state.p[2] + 3.0) < 0.4
    assert peer.take("MISSION_CURRENT")[-1].mission_state == M.MISSION_STATE_COMPLETE
