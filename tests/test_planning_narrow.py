"""Narrow passages: grid lines through every gap narrower than the grid find slots a few cm wider than needed.

The vehicle needs eps_lo + eps_hi + 2 (d_q + margin) = 0.1 + 2 (0.27 + 0.03) = 0.70 m per axis. Planning time
for these cases is a bench row (spgc bench planner), not asserted here.
"""

import numpy as np
import pytest

from spgc_drone.planning import Box, PlanError, PlannerSettings, World, plan
from spgc_drone.planning.frontend import gap_lines

EPS, D_Q = 0.05, 0.27
NEED = 2 * EPS + 2 * (D_Q + 0.03)
START, GOAL = [2.0, 3.0, -2.0], [14.0, -3.0, -1.5]


def slot_world(width: float, center: float = 0.3) -> World:
    """A 1 m thick wall across the world (x in [7, 8]) with one floor-to-ceiling slot of ``width``."""
    return World(np.array([0.0, -5.0, -4.0]), np.array([16.0, 5.0, 0.0]), (
        Box(np.array([7.0, -5.0, -4.0]), np.array([8.0, center - width / 2, 0.0])),
        Box(np.array([7.0, center + width / 2, -4.0]), np.array([8.0, 5.0, 0.0])),
    ))


def window_world(width: float) -> World:
    """The same wall with a square window of side ``width`` around (y, z) = (0.3, -2.1)."""
    y, z, h = 0.3, -2.1, width / 2
    return World(np.array([0.0, -5.0, -4.0]), np.array([16.0, 5.0, 0.0]), (
        Box(np.array([7.0, -5.0, -4.0]), np.array([8.0, y - h, 0.0])),
        Box(np.array([7.0, y + h, -4.0]), np.array([8.0, 5.0, 0.0])),
        Box(np.array([7.0, y - h, z + h]), np.array([8.0, y + h, 0.0])),
        Box(np.array([7.0, y - h, -4.0]), np.array([8.0, y + h, z - h])),
    ))


def _through(p, world: World) -> None:
    """The certified reference really goes through the opening (not around a wall that spans the world)."""
    assert p.certificate.ok and np.all(p.min_tube_margin > 0)
    t = np.linspace(0.0, p.duration, 4000)
    x = p.evaluate(t)[0]
    inside = (x[:, 0] > 7.0) & (x[:, 0] < 8.0)
    assert inside.any()
    d = world.signed_distance(x[inside])
    assert d.min() >= D_Q + EPS - 1e-9


@pytest.mark.parametrize("width", [1.05 * NEED, 0.74, 0.80], ids=["5% wider", "0.74 m", "0.80 m"])
def test_slot_a_little_wider_than_needed_plans(width):
    world = slot_world(width)
    _through(plan(world, START, GOAL, EPS, EPS, D_Q), world)


def test_window_a_little_wider_than_needed_plans():
    world = window_world(1.05 * NEED)
    _through(plan(world, START, GOAL, EPS, EPS, D_Q), world)


def test_too_narrow_slot_is_refused_with_the_width_needed():
    with pytest.raises(PlanError, match="unreachable") as exc:
        plan(slot_world(0.98 * NEED), START, GOAL, EPS, EPS, D_Q)
    assert "a passage must be at least 0.700 x 0.700 x 0.700 m wide" in str(exc.value)


def test_gap_lines_sit_in_the_middle_of_narrow_gaps_only():
    lo = np.array([[0.0, -5.0, -4.0], [0.0, 0.04, -4.0], [3.0, -5.0, -4.0]])
    hi = np.array([[1.0, 0.0, 0.0], [1.0, 5.0, 0.0], [4.0, 0.5, 0.0]])
    wlo, whi = np.array([-2.0, -6.0, -5.0]), np.array([6.0, 6.0, 1.0])
    y = gap_lines(lo, hi, wlo, whi, 0.25)[1]
    # the 4 cm slot between boxes 0 and 1 gets one line in its middle half; box 2 faces box 1 across 3 m in x
    assert y.size == 1 and 0.01 <= y[0] <= 0.03
    # a regular grid line through the anchor already crosses it: no line needed
    assert gap_lines(lo, hi, wlo, whi, 0.25, anchor=np.array([0.0, 0.02, 0.0]))[1].size == 0
    # two overlapping narrow gaps share one line
    lo2 = np.vstack([lo, [[5.0, -5.0, -4.0], [5.0, 0.05, -4.0]]])
    hi2 = np.vstack([hi, [[6.0, 0.015, 0.0], [6.0, 5.0, 0.0]]])
    y2 = gap_lines(lo2, hi2, wlo, whi, 0.25)[1]
    assert y2.size == 1 and 0.01 <= y2[0] <= 0.03 and 0.02375 <= y2[0] <= 0.04125


def test_too_fine_grid_is_refused_not_built():
    settings = PlannerSettings(grid=1e-4, fine_grid=1e-4)
    with pytest.raises(PlanError, match="search grid over this world needs"):
        plan(slot_world(2.0), START, GOAL, EPS, EPS, D_Q, settings=settings)


def test_non_finite_input_never_reaches_the_solver():
    with pytest.raises(ValueError, match="start, waypoints, goal: expected finite numbers"):
        plan(slot_world(2.0), [2.0, np.nan, -2.0], GOAL, EPS, EPS, D_Q)
    with pytest.raises(ValueError, match="d_q: expected finite numbers"):
        plan(slot_world(2.0), START, GOAL, EPS, EPS, np.nan)
