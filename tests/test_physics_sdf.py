"""Scalar per-obstacle distances agree with the planning World; the per-obstacle monitor misses nothing."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.physics import CollisionMonitor
from sim.physics.collision import without_floor
from sim.physics.sdf import compile_world

world_mod = pytest.importorskip("spgc_drone.planning.world")
LO, HI = np.array([-10.0, -10.0, -8.0]), np.array([10.0, 10.0, 0.0])
WORLD = world_mod.random_world(3, LO, HI, 6, 6, n_spheres=4, keep_clear=np.array([[-9.0, 0.0, -2.0]]))
FLOORLESS = without_floor(WORLD)
ITEMS = compile_world(WORLD)


def test_every_obstacle_kind_is_compiled():
    kinds = {type(o).__name__ for o in WORLD.obstacles}
    assert kinds == {"Box", "Sphere", "Cylinder"}
    assert ITEMS is not None and len(ITEMS) == len(WORLD.obstacles) + 1


@settings(max_examples=300, deadline=None)
@given(st.tuples(st.floats(-11, 11), st.floats(-11, 11), st.floats(-9, 1)))
def test_scalar_distances_equal_the_world_signed_distance_without_floor(p):
    expected = float(FLOORLESS.signed_distance(np.array([p]))[0])
    assert min(f(*p) for f in ITEMS) == pytest.approx(expected, abs=1e-9)


def test_per_obstacle_monitor_matches_brute_force_through_the_forest():
    rng = np.random.default_rng(0)
    # a wiggly path through the world at about 2 m/s, 1 kHz
    t = np.arange(0.0, 9.0, 1e-3)
    path = np.stack([-9.0 + 2.0 * t, 3.0 * np.sin(0.7 * t + rng.uniform()), -2.0 - 1.0 * np.sin(0.3 * t)], 1)
    mon = CollisionMonitor(WORLD, radius=0.27)
    assert mon.per_obstacle
    starts = []
    contact = False
    brute = FLOORLESS.signed_distance(path) - 0.27
    for k, p in enumerate(path):
        mon.update(t[k], *p)
        if brute[k] < 0.0 and not contact:
            starts.append(t[k])
        contact = brute[k] < 0.0 or (contact and brute[k] < mon.hysteresis)
    assert starts, "the path should hit something for this test to mean anything"
    assert [e.t for e in mon.events] == pytest.approx(starts)
    true_min = brute.min()
    assert mon.min_distance == pytest.approx(true_min, abs=1e-9)  # exact: contacts are evaluated every step
    assert mon.min_distance_bound <= true_min + 1e-12
    assert mon.n_checks < 0.2 * len(path) * len(ITEMS)


def test_opaque_worlds_fall_back_to_signed_distance():
    class Ball:
        def signed_distance(self, pts):
            return np.linalg.norm(np.atleast_2d(pts), axis=1) - 1.0

    mon = CollisionMonitor(Ball(), radius=0.27)
    assert not mon.per_obstacle
    mon.update(0.0, 1.2, 0.0, 0.0)
    assert mon.in_contact and mon.events[0].distance == pytest.approx(1.2 - 1.27)
