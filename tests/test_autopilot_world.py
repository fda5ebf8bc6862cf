"""Mission loading, ground truth and collisions: the world the simulator flies in, checked on the wire."""

from __future__ import annotations

import numpy as np

from sim.autopilot.client import MavClient, SimProcess
from sim.autopilot.core import Autopilot, AutopilotConfig
from sim.autopilot.heartbeat_modes import FlightMode
from sim.params import SimConfig
from spgc_drone.planning.world import Sphere, World


def test_collision_is_reported_as_a_statustext_event_and_kept():
    world = World(
        np.array([-10.0, -10.0, -10.0]), np.array([10.0, 10.0, 0.0]), (Sphere(np.array([0.0, 0.0, -1.5]), 0.3),)
    )
    ap = Autopilot(SimConfig(), AutopilotConfig(), world=world)
    ap.params.set("MIS_TAKEOFF_ALT", 3.0)
    assert ap.arm()[0]
    ap.takeoff()
    texts = []
    for _ in range(4000):
        ap.step()
        texts += [e.text for e in ap.events]
        ap.events.clear()
    assert ap.mode is FlightMode.HOLD
    assert ap.quad.collisions, "the climb goes through the sphere"
    assert any(t.startswith("COLLISION") for t in texts)


def test_mission_file_sets_start_world_and_ground_truth_comes_from_compid_25():
    with (
        SimProcess("--mission", "missions/hover.yaml", "--param", "SIM_GT_RATE_HZ=50") as sim,
        MavClient(sim.client_port, sim.sim_port) as gcs,
    ):
        lpn = gcs.wait_type("LOCAL_POSITION_NED", 5.0)
        # hover.yaml starts at ENU (4, 5, 1.5): NED (5, 4), on the floor below it (the vehicle starts landed).
        assert abs(lpn.x - 5.0) < 1e-3 and abs(lpn.y - 4.0) < 1e-3 and abs(lpn.z) < 1e-3
        truth = gcs.wait_type("ODOMETRY", 3.0, lambda m: m.get_srcComponent() == 25)
        assert abs(truth.x - 5.0) < 1e-3 and truth.child_frame_id == 12  # MAV_FRAME_BODY_FRD
        home = gcs.wait_type("HOME_POSITION", 3.0)
        assert abs(home.x - 5.0) < 1e-3 and abs(home.y - 4.0) < 1e-3
