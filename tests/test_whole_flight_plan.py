"""The whole-flight plan: climb, capture, track, hold, descent as one certified C^3 reference; refusals; warps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.companion.timeline import Warp, warped
from spgc_drone.mission import load_mission
from spgc_drone.planning import PlanError, PlanFailure, plan_mission, plan_mission_flight
from spgc_drone.planning.minsnap import Limits
from spgc_drone.planning.whole_flight import descent_from, floorless, vertical
from spgc_drone.planning.world import Box, World

MISSIONS = Path(__file__).resolve().parents[1] / "missions"

BLOCKED_GOAL = """\
version: 1
name: goal_above_a_block
kind: quadrotor
frame: enu
world:
  bounds: {lo: [0.0, 0.0, 0.0], hi: [10.0, 10.0, 4.0]}
  obstacles:
    - {type: box, lo: [5.5, 4.5, 0.0], hi: [6.5, 5.5, 1.0]}
start: [3.0, 5.0, 1.5]
goal: [6.0, 5.0, 2.0]
eps: 0.05
d_q: 0.27
limits: {v_max: 1.0, a_max: 1.0, j_max: 3.0}
"""


def test_the_whole_flight_is_one_c3_reference_from_ground_to_ground():
    mission = load_mission(MISSIONS / "hover.yaml")
    fp = plan_mission_flight(mission)
    ground = float(mission.world.bounds_hi[2])
    p, v, a, j = fp.reference.evaluate(np.array([0.0, fp.duration]))
    np.testing.assert_allclose(p[0], [mission.start[0], mission.start[1], ground], atol=1e-12)
    np.testing.assert_allclose(p[1], [mission.goal[0], mission.goal[1], ground], atol=1e-12)
    for d in (v, a, j):
        np.testing.assert_allclose(d, 0.0, atol=1e-9)  # at rest on the ground at both ends
    # Continuity of p, v, a, j across every junction (climb|capture|track|hold|descent).
    for t in fp.times[1:5]:
        before = fp.reference.evaluate(np.array([t - 1e-7]))
        after = fp.reference.evaluate(np.array([t + 1e-7]))
        for r in range(4):
            np.testing.assert_allclose(before[r], after[r], atol=1e-4)
    assert [fp.phase_at(t + 1e-3) for t in fp.times[:5]] == ["takeoff", "capture", "track", "hold", "land"]
    assert fp.climb_certificate.ok and fp.descent_certificate.ok


def test_a_goal_above_a_block_is_refused_with_where_and_why(tmp_path):
    path = tmp_path / "blocked.yaml"
    path.write_text(BLOCKED_GOAL)
    mission = load_mission(path)
    plan_mission(mission)  # the track alone is fine: the goal is 1 m above the block
    with pytest.raises(PlanError) as info:
        plan_mission_flight(mission)
    assert info.value.failure is PlanFailure.LANDING and info.value.key == "goal"
    text = str(info.value)
    assert "landing spot" in text and "obstacle 0 (Box)" in text and "mission refused" in text
    assert str(path) in text


def test_a_blocked_take_off_column_is_refused(tmp_path):
    path = tmp_path / "blocked_start.yaml"
    path.write_text(BLOCKED_GOAL.replace("start: [3.0, 5.0, 1.5]", "start: [6.0, 5.0, 1.5]")
                    .replace("goal: [6.0, 5.0, 2.0]", "goal: [3.0, 5.0, 2.0]"))
    with pytest.raises(PlanError) as info:
        plan_mission_flight(load_mission(path))
    assert info.value.failure is PlanFailure.TAKEOFF and "take-off column" in str(info.value)


def test_the_descent_from_anywhere_is_certified_only_over_free_ground():
    world = World(np.zeros(3) - [0, 0, 4], np.array([10.0, 10.0, 0.0]),
                  (Box(np.array([4.0, 4.0, -1.0]), np.array([6.0, 6.0, 0.0])),))
    _, free = descent_from([2.0, 2.0, -2.0], 0.0, world, 0.05, 0.05, 0.27)
    _, over = descent_from([5.0, 5.0, -2.0], 0.0, world, 0.05, 0.05, 0.27)
    assert free.ok and not over.ok and over.obstacle == 0
    assert floorless(world).bounds_hi[2] > 1e3 and world.bounds_hi[2] == 0.0


@settings(max_examples=25, deadline=None)
@given(st.floats(0.5, 6.0), st.floats(0.3, 3.0))
def test_a_vertical_leg_is_rest_to_rest_within_its_limits(length, v_max):
    lim = Limits(v_max, 1.5, 4.0)
    ref = vertical([1.0, 2.0, 0.0], [1.0, 2.0, -length], lim)
    t = np.linspace(0.0, ref.duration, 2001)
    p, v, a, j = ref.evaluate(t)
    assert np.all(np.diff(p[:, 2]) <= 1e-12)  # monotone: never below the ground, never above the top
    assert np.abs(v).max() <= lim.v_max * 1.001 and np.abs(a).max() <= lim.a_max * 1.001
    assert np.abs(j).max() <= lim.j_max * 1.001
    np.testing.assert_allclose(p[:, :2], [[1.0, 2.0]] * len(t))


@settings(max_examples=20, deadline=None)
@given(st.floats(0.0, 10.0), st.floats(0.5, 4.0), st.booleans(), st.floats(0.05, 0.95))
def test_a_warp_gives_the_derivatives_of_the_warped_reference(sigma0, duration, braking, frac):
    """Finite differences of p_d(sigma(t)) against warped()'s v, a, j."""
    ref = plan_mission_flight(load_mission(MISSIONS / "hover.yaml")).reference
    w = Warp(sigma0, 0.0, duration, braking)
    t, h = frac * duration, 1e-4

    def pvaj(tt):
        return [np.array(x) for x in warped(ref, *w.at(tt))]

    p_m, p_0, p_p = pvaj(t - h), pvaj(t), pvaj(t + h)
    for r in range(3):
        fd = (p_p[r] - p_m[r]) / (2 * h)
        np.testing.assert_allclose(fd, p_0[r + 1], atol=2e-3 * max(1.0, np.abs(p_0[r + 1]).max()))


def test_a_brake_stops_on_the_path_and_a_resume_rejoins_the_plan_clock():
    brake = Warp(3.0, 10.0, 2.0, braking=True)
    assert brake.at(10.0)[:2] == (3.0, 1.0)
    sigma, r, r_dot, r_ddot = brake.at(12.0)
    assert sigma == pytest.approx(4.0) and r == 0.0 and r_dot == 0.0 and r_ddot == 0.0
    assert brake.at(20.0)[0] == pytest.approx(4.0)  # stays stopped
    resume = Warp(4.0, 20.0, 2.0, braking=False)
    assert resume.at(22.0)[1] == 1.0 and resume.at(25.0)[0] == pytest.approx(4.0 + 5.0 - 1.0)


def test_the_generator_keeps_the_take_off_and_landing_columns_free():
    for k in range(1, 7):
        mission = load_mission(MISSIONS / f"paper_world_{k}.yaml")
        fp = plan_mission_flight(mission)
        assert fp.climb_certificate.ok and fp.descent_certificate.ok, k
