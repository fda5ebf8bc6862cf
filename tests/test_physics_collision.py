"""Collision checks: contact episodes, lazy checking that misses nothing, floor handling."""

import math

import numpy as np
import pytest

from sim.params import QuadParams, SimConfig
from sim.physics import CollisionMonitor, Quadrotor
from sim.physics.collision import without_floor


class SphereBoxWorld:
    """Tiny stand-in with the World duck type: one sphere and one axis-aligned box, no walls."""

    def __init__(self, center=(5.0, 0.0, -2.0), radius=1.0, box_lo=(0.0, 4.0, -3.0), box_hi=(1.0, 5.0, -1.0)):
        self.c, self.r = np.array(center), radius
        self.lo, self.hi = np.array(box_lo), np.array(box_hi)
        self.calls = 0

    def signed_distance(self, pts):
        self.calls += 1
        pts = np.atleast_2d(pts)
        ds = np.linalg.norm(pts - self.c, axis=1) - self.r
        d = np.maximum(self.lo - pts, pts - self.hi)
        db = np.linalg.norm(np.maximum(d, 0.0), axis=1) + np.minimum(d.max(axis=1), 0.0)
        return np.minimum(ds, db)


def fly_line(world, p0, v, duration, dt=1e-3):
    """Drive a monitor along a straight line; return it and the brute-force per-step clearances."""
    mon = CollisionMonitor(world, radius=0.27)
    brute = []
    n = int(round(duration / dt))
    for k in range(n + 1):
        p = np.asarray(p0) + np.asarray(v) * k * dt
        mon.update(k * dt, *p)
        brute.append(float(world.signed_distance(p[None])[0]) - 0.27)
    return mon, np.array(brute)


def test_lazy_checks_detect_contact_on_the_first_step_it_exists():
    w = SphereBoxWorld()
    # passes the sphere at 1.2 m from its centre: clearance 1.2 - 1.0 - 0.27 < 0
    mon, brute = fly_line(w, (0.0, 1.2, -2.0), (2.0, 0.0, 0.0), 5.0)
    first = int(np.argmax(brute < 0.0))
    assert len(mon.events) == 1
    assert mon.events[0].t == pytest.approx(first * 1e-3)
    assert mon.events[0].distance < 0.0
    assert mon.min_distance == pytest.approx(brute.min(), abs=1e-12)  # exact while in contact
    assert mon.n_checks < len(brute)


def test_lazy_min_distance_is_within_the_documented_fraction_and_cheap():
    w = SphereBoxWorld()
    mon, brute = fly_line(w, (0.0, 1.6, -2.0), (2.0, 0.0, 0.0), 5.0)  # near miss, clearance 0.33 m
    assert mon.events == []
    true_min = brute.min()
    assert true_min > 0.0
    assert true_min <= mon.min_distance <= true_min / (1.0 - mon.recheck_fraction) + 1e-12
    assert (1.0 - mon.recheck_fraction) * true_min - 2e-3 <= mon.min_distance_bound <= true_min
    assert mon.n_checks < 0.25 * len(brute)


def test_two_separate_contacts_are_two_episodes():
    w = SphereBoxWorld()
    mon = CollisionMonitor(w, radius=0.27)
    for k, x in enumerate(np.r_[np.linspace(0, 5, 500), np.linspace(5, 0, 500), np.linspace(0, 5, 500)]):
        mon.update(k * 1e-3, x, 0.0, -2.0)
    assert len(mon.events) == 2


def test_box_contact_and_inside_distance_negative():
    w = SphereBoxWorld()
    mon = CollisionMonitor(w, radius=0.27)
    mon.update(0.0, 0.5, 4.5, -2.0)  # centre inside the box
    assert mon.in_contact and mon.events[0].distance == pytest.approx(-0.5 - 0.27)


def test_quadrotor_records_a_collision_flying_into_a_sphere():
    w = SphereBoxWorld(center=(0.0, 0.0, -5.0), radius=0.5)
    cfg = SimConfig(vehicle=QuadParams(drag_coeff=0.0))
    q = Quadrotor(cfg, start=(0.0, 0.0, -8.0), world=w, on_ground=False)
    q.set_state(p=[0.0, 0.0, -8.0], rotor_thrust=[0.0] * 4)
    q.run([0.0] * 4, 1.0)  # drop onto the sphere below
    assert len(q.collisions) == 1
    ev = q.collisions[0]
    # first contact when the centre reaches z = -5 - 0.5 - 0.27, after about sqrt(2 h / g) of free fall
    assert -0.01 < ev.distance < 0.0
    assert ev.p[2] == pytest.approx(-5.77, abs=0.01)
    assert ev.t == pytest.approx(math.sqrt(2 * 2.23 / 9.81), abs=0.01)
    assert q.min_distance < 0.0


def test_floor_is_ground_not_collision_but_walls_count():
    world_mod = pytest.importorskip("spgc_drone.planning.world")
    world = world_mod.World(np.array([-10.0, -10.0, -20.0]), np.array([10.0, 10.0, 0.0]),
                            (world_mod.Sphere(np.array([5.0, 0.0, -3.0]), 1.0),))
    q = Quadrotor(SimConfig(), start=(0.0, 0.0, 0.0), world=world, on_ground=True)
    q.run([0.0] * 4, 0.1)
    assert q.collisions == [] and q.on_ground
    assert q.min_distance == pytest.approx(math.sqrt(34.0) - 1.0 - 0.27)  # the sphere, not the floor under it
    q.set_state(p=[9.9, 0.0, -5.0])  # next to the x wall
    assert len(q.collisions) == 1
    floorless = without_floor(world)
    assert floorless.signed_distance(np.array([[0.0, -9.0, -0.01]]))[0] == pytest.approx(1.0)


def test_bad_world_is_refused():
    with pytest.raises(TypeError, match="signed_distance"):
        CollisionMonitor(object(), 0.27)
    with pytest.raises(ValueError, match="recheck_fraction"):
        CollisionMonitor(SphereBoxWorld(), 0.27, recheck_fraction=1.5)


def test_clearance_bound_is_a_lower_bound():
    w = SphereBoxWorld()
    mon = CollisionMonitor(w, radius=0.27)
    mon.update(0.0, 0.0, 0.0, -2.0)
    for x in np.linspace(0.0, 0.3, 7):
        exact = mon.distance(x, 0.0, -2.0)
        assert mon.clearance_bound(x, 0.0, -2.0) <= exact + 1e-12
    assert math.isinf(CollisionMonitor(w, 0.27).clearance_bound(0, 0, 0))


def test_quadrotor_clearance_bound_never_exceeds_the_exact_clearance():
    w = SphereBoxWorld(center=(3.0, 0.0, -5.0), radius=0.5)
    q = Quadrotor(SimConfig(), start=(0.0, 0.0, -5.0), world=w, on_ground=False)
    q.set_state(p=[0.0, 0.0, -5.0], v=[3.0, 0.0, 0.0], rotor_thrust=[q.hover_thrust()] * 4)
    for _ in range(60):  # reaches the sphere after about 0.8 s
        q.run([q.hover_thrust()] * 4, 0.02)
        assert q.clearance_bound() <= q.clearance() + 1e-12
    assert q.collisions and q.clearance_bound() < 0.0
