"""`runner: lockstep`: campaign cases flown through the whole MAVLink stack (in-memory autopilot)."""

from pathlib import Path

import numpy as np

from spgc_drone.evaluation.campaign import read_rows, run_campaign, world_of
from spgc_drone.evaluation.lockstep import mission_text
from spgc_drone.evaluation.spec import Runner, load_campaign, scenarios
from spgc_drone.mission import load_mission

CAMPAIGN = Path(__file__).resolve().parents[1] / "missions" / "campaigns" / "lockstep_smoke.yaml"


def test_a_scenario_becomes_a_mission_with_the_same_world(tmp_path):
    spec = load_campaign(CAMPAIGN)
    sc = scenarios(spec)[0]
    path = tmp_path / "m.yaml"
    path.write_text(mission_text(spec, sc))
    mission = load_mission(path)
    world = world_of(spec, sc)
    probe = np.random.default_rng(0).uniform(world.bounds_lo, world.bounds_hi, (500, 3))
    np.testing.assert_allclose(mission.world.signed_distance(probe), world.signed_distance(probe), atol=1e-9)
    assert mission.sim.seed == sc.sensor_seed
    assert mission.sim.disturbances.mass_scale == sc.mass_scale


def test_lockstep_campaign_flies_every_case_over_mavlink(tmp_path):
    text = CAMPAIGN.read_text().replace("cases: 2", "cases: 1").replace("[spgc, px4]", "[spgc]")
    small = tmp_path / "one.yaml"
    small.write_text(text)
    spec = load_campaign(small)
    assert spec.runner is Runner.LOCKSTEP
    run_campaign(spec, tmp_path / "out", progress=None)
    rows = read_rows(tmp_path / "out" / "rows.csv")
    assert [r.status for r in rows] == ["flown"]
    assert rows[0].inside and rows[0].samples > 1000 and "lockstep" in rows[0].message
