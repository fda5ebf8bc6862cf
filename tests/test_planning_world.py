"""World geometry: exact signed distances, box distances, the seeded generator."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.planning.world import WALL, Box, Cylinder, Sphere, World, random_world

W = World(
    np.array([0.0, 0.0, -6.0]),
    np.array([20.0, 20.0, 0.0]),
    (
        Box(np.array([5.0, 5.0, -3.0]), np.array([6.0, 7.0, 0.0])),
        Sphere(np.array([10.0, 10.0, -3.0]), 1.0),
        Cylinder(np.array([15.0, 5.0]), 0.5, -4.0, 0.0),
    ),
)

coord = st.floats(-2.0, 22.0, allow_nan=False)


def test_signed_distance_known_points():
    pts = np.array(
        [
            [4.0, 6.0, -1.0],  # 1 m west of the box face
            [5.5, 6.0, -1.0],  # inside the box, 0.5 m from x faces
            [10.0, 12.0, -3.0],  # 1 m outside the sphere
            [15.0, 6.5, -2.0],  # 1 m outside the cylinder side
            [15.0, 5.0, -5.0],  # 1 m above the cylinder top (z down)
            [10.0, 10.0, -5.5],
        ]
    )  # 0.5 m below the ceiling, sphere 1.5 m away
    d, j = W.nearest(pts)
    np.testing.assert_allclose(d, [1.0, -0.5, 1.0, 1.0, 1.0, 0.5], atol=1e-12)
    assert list(j[:5]) == [0, 0, 1, 2, 2] and j[5] == WALL


def test_outside_world_is_negative():
    assert W.signed_distance(np.array([[-1.0, 5.0, -3.0]]))[0] == -1.0
    assert W.signed_distance(np.array([[3.0, 5.0, 0.5]]))[0] == -0.5  # below the floor


@settings(max_examples=60, deadline=None)
@given(st.tuples(coord, coord, st.floats(-7.0, 1.0)))
def test_signed_distance_matches_nearest_point(p):
    """|sdf| equals the distance to the reported obstacle's closest point (exact geometry, no sampling)."""
    p = np.array(p)
    d, j = W.nearest(p[None])
    q = W.nearest_point(p, int(j[0]))
    if d[0] >= 0:
        assert abs(np.linalg.norm(p - q) - d[0]) < 1e-9


@settings(max_examples=40, deadline=None)
@given(st.tuples(coord, coord, st.floats(-6.0, 0.0)), st.floats(0.01, 1.0), st.floats(0.01, 1.0))
def test_box_distance_is_min_over_the_box(c, hx, hz):
    """dist(box, obstacles) <= point distances of samples in the box, and >= them minus the sample spacing."""
    c = np.array(c)
    half = np.array([hx, hx, hz])
    d, _ = W.box_distance((c - half)[None], (c + half)[None])
    g = np.stack(np.meshgrid(*[np.linspace(-1, 1, 11)] * 3, indexing="ij"), -1).reshape(-1, 3)
    sdf = W.signed_distance(c + g * half)
    spacing = np.linalg.norm(half) * 0.2
    if d[0] > 0:
        assert d[0] <= sdf.min() + 1e-9
        assert d[0] >= sdf.min() - spacing
    else:
        assert sdf.min() <= spacing


def test_signed_distance_is_one_lipschitz():
    rng = np.random.default_rng(0)
    a = rng.uniform([0, 0, -6], [20, 20, 0], (500, 3))
    b = a + rng.normal(scale=0.1, size=a.shape)
    assert np.all(
        np.abs(W.signed_distance(a) - W.signed_distance(b)) <= np.linalg.norm(a - b, axis=1) + 1e-12
    )


def test_random_world_reproducible_and_keeps_clear():
    lo, hi = np.array([0.0, -10.0, -6.0]), np.array([20.0, 10.0, 0.0])
    keep = np.array([[1.0, 0.0, -5.0], [16.0, 5.0, -2.0]])
    a = random_world(3, lo, hi, 12, 12, n_spheres=6, keep_clear=keep)
    b = random_world(3, lo, hi, 12, 12, n_spheres=6, keep_clear=keep)
    c = random_world(4, lo, hi, 12, 12, n_spheres=6, keep_clear=keep)
    assert len(a.obstacles) == 30
    np.testing.assert_array_equal(a.aabbs[0], b.aabbs[0])
    assert not np.array_equal(a.aabbs[0], c.aabbs[0])
    obstacles_only = World(lo - 100, hi + 100, a.obstacles)
    assert obstacles_only.signed_distance(keep).min() >= 1.5
    # everything stands on the floor (NED z = 0) or floats inside the world
    assert np.all(a.aabbs[1][:, 2] <= 0.0 + 1e-12) and np.all(a.aabbs[0][:, 2] >= -6.0 - 1e-12)


def test_world_rejects_bad_shapes():
    for bad in (
        lambda: Box(np.array([1.0, 0, 0]), np.array([0.0, 1, 1])),
        lambda: Sphere(np.array([0.0, 0, 0]), -1.0),
        lambda: Cylinder(np.array([0.0, 0]), 0.5, 1.0, 0.0),
        lambda: World(np.zeros(3), np.ones(3), (Box(np.zeros(2), np.ones(2)),)),
    ):
        try:
            bad()
        except ValueError as exc:
            assert "expected" in str(exc) or "dimension" in str(exc)
        else:
            raise AssertionError("accepted a bad shape")


def test_two_dimensional_world():
    w = World(
        np.array([0.0, 0.0]),
        np.array([4.0, 4.0]),
        (Sphere(np.array([2.0, 2.0]), 0.5), Box(np.array([0.0, 3.0]), np.array([1.0, 4.0]))),
    )
    d = w.signed_distance(np.array([[2.0, 1.0], [0.5, 2.5], [2.0, 2.0]]))
    np.testing.assert_allclose(d, [0.5, 0.5, -0.5])


FOREST = random_world(3, [0.0, 0.0, -6.0], [20.0, 20.0, 0.0], n_cylinders=10, n_boxes=10, n_spheres=6)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(1e-4, 3.0), st.integers(2, 250), st.sampled_from([FOREST, W]))
def test_the_local_signed_distance_is_the_signed_distance_bit_for_bit(seed, spread, n, world):
    """A cluster of points (a flight's consecutive samples, some inside obstacles or outside the world box):
    leaving out the obstacles the Lipschitz bound proves never nearest changes no distance, not even a bit,
    so a collision (a negative distance) is never missed."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform([-1.0, -1.0, -7.0], [21.0, 21.0, 1.0])
    walk = np.cumsum(rng.normal(0.0, spread / np.sqrt(n), (n, 3)), axis=0)
    pts = centre + walk
    want = world.signed_distance(pts)
    got = world.signed_distance_local(pts)
    assert got.tobytes() == want.tobytes()


def test_the_local_signed_distance_leaves_out_far_obstacles_and_finds_contacts():
    """Near one obstacle of the forest, most are left out (the point of it), and a path into an obstacle
    still reads negative inside it, exactly where signed_distance does."""
    box = next(o for o in FOREST.obstacles if isinstance(o, Box))
    centre = (box.lo + box.hi) / 2
    pts = centre + np.linspace(-1.0, 0.0, 50)[:, None] * np.array([box.hi[0] - box.lo[0] + 1.0, 0.0, 0.0])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    at_c = FOREST._point_sdf(((lo + hi) / 2)[None])[0]
    kept = at_c[:-1] <= at_c.min() + np.linalg.norm(hi - lo) + 1e-6
    assert kept.sum() < len(FOREST.obstacles) / 2
    d = FOREST.signed_distance_local(pts)
    assert (d < 0).any() and (d > 0).any()
    assert np.array_equal(d, FOREST.signed_distance(pts))
