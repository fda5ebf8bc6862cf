"""One simulator factory: a typed SimSetup becomes a Server in one place, for the CLI, the launcher (as flags of a
child process), the in-process link and campaigns (a Mission object, no file)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.autopilot.memory_transport import MemoryTransport
from sim.cli import setup_from_argv
from sim.setup import SimSetup, build_server, problem, sim_argv
from spgc_drone.companion.launcher import start_sim
from spgc_drone.companion.link import MavlinkLink
from spgc_drone.companion.run import FlyRequest, fly_mission
from spgc_drone.mission import load_mission, mission_from_text

HOVER = Path(__file__).resolve().parents[1] / "missions" / "hover.yaml"


def test_flags_round_trip_through_the_setup() -> None:
    setup = SimSetup(
        mission=str(HOVER), lockstep=False, sysid=7, bind=("127.0.0.1", 15000), remote=None, rate_hz=500.0,
        seed=11, start=(1.0, -2.0, -0.5), yaw_deg=30.0, wind=(0.5, 0.25, 0.0), mass_scale=1.1,
        accel_noise=0.02, gyro_noise=0.003, origin=(47.0, 8.0, 400.0), params=(("COM_OF_LOSS_T", 0.5),),
        signing_key=bytes(range(32)), duration=2.5, speed=2.0, unix_epoch_us=1_700_000_000_000_000,
        telemetry_rate=200.0, telemetry_jitter=0.002, latency=0.01, log_dir="/tmp/x", parent_pid=1, quiet=True,
    )
    assert setup_from_argv(sim_argv(setup)) == setup
    assert setup_from_argv(sim_argv(SimSetup())) == SimSetup()
    lockstep = SimSetup(lockstep=True, lockstep_timeout=3.0, remote=("127.0.0.1", 14999))
    assert setup_from_argv(sim_argv(lockstep)) == lockstep


def test_refused_setups_say_why() -> None:
    assert problem(SimSetup()) is None
    assert "--speed" in problem(SimSetup(speed=1000.0))
    assert "--sysid" in problem(SimSetup(sysid=0))
    assert "not with --lockstep" in problem(SimSetup(lockstep=True, latency=0.01))
    with pytest.raises(SystemExit, match="unknown parameter 'NOPE'"):
        build_server(SimSetup(params=(("NOPE", 1.0),)), MemoryTransport(1, 1))


def test_a_mission_object_builds_the_vehicle_its_file_builds() -> None:
    text = HOVER.read_text()
    from_file = build_server(SimSetup(mission=str(HOVER), lockstep=True), MemoryTransport(1, 1))
    from_text = build_server(SimSetup(mission=mission_from_text(text, "hover case"), lockstep=True),
                             MemoryTransport(1, 1))
    for server in (from_file, from_text):
        assert isinstance(server.transport, MemoryTransport)  # no socket was opened
    a, b = from_file.ap, from_text.ap
    assert a.sim_config == b.sim_config == load_mission(HOVER).sim
    assert np.array_equal(a.state.p, b.state.p)
    assert [type(o) for o in a.world.obstacles] == [type(o) for o in b.world.obstacles]
    override = build_server(SimSetup(mission=str(HOVER), seed=99, wind=(1.0, 0.0, 0.0)), MemoryTransport(1, 1))
    assert override.ap.sim_config.seed == 99 and override.ap.params.get("SIM_WIND_N") == 1.0


def test_attach_moves_the_server_onto_a_transport_and_sends_step_zero() -> None:
    server = build_server(SimSetup(lockstep=True, bind=("127.0.0.1", 0), remote=None))
    udp = server.transport
    assert udp.sock is not None and not server.running
    memory = MemoryTransport(server.sysid, 1)
    server.attach(memory)
    assert server.transport is memory and server.running
    assert udp.sock.fileno() == -1  # the socket it was built with is closed
    assert memory.outbox  # step 0's telemetry, what a lockstep peer waits for


def test_a_mission_without_a_file_reaches_a_simulator_process_on_stdin() -> None:
    mission = mission_from_text(HOVER.read_text(), "hover case")
    assert sim_argv(SimSetup(mission=mission))[:2] == ["--mission", "-"]
    sim = start_sim(mission, lockstep=True)
    link = None
    try:
        link = MavlinkLink(sim.url)
        got = sim.wait_ready(link, timeout=60.0)
        assert any(m.get_type() == "HEARTBEAT" for m in got) and sim.alive()
    finally:
        if link is not None:
            link.close()
        sim.stop()


def test_inprocess_flight_of_a_mission_object_passes(tmp_path: Path) -> None:
    mission = mission_from_text(HOVER.read_text(), "hover case")
    out = fly_mission(FlyRequest(mission=mission, inprocess=True, quiet=True, log_dir=str(tmp_path)))
    assert out.exit_code == 0, out.error
    assert out.report is not None and out.report.verdict == "PASS"
    assert out.log_path is not None and out.log_path.parent == tmp_path
