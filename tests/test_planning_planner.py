"""Tube planner: certified on 100 random worlds, checked independently, C^3, limits, refusals."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.planning import (
    Box,
    Limits,
    PiecewiseBezier,
    PlanError,
    PlanFailure,
    Sphere,
    World,
    certify,
    plan,
    random_world,
)

LO, HI = np.array([-10.0, 0.0, -6.0]), np.array([10.0, 20.0, 0.0])
START, GOAL = np.array([0.0, 1.0, -5.0]), np.array([5.0, 16.0, -2.0])
EPS, D_Q = 0.05, 0.27
LIMITS = Limits(2.0, 2.0, 5.0)


def forest(seed: int) -> World:
    return random_world(seed, LO, HI, 12, 12, n_spheres=6, keep_clear=np.array([START, GOAL]))


@pytest.fixture(scope="module")
def plans():
    out = []
    for seed in range(100):
        try:
            out.append((seed, plan(forest(seed), START, GOAL, EPS, EPS, D_Q, LIMITS)))
        except PlanError as exc:  # reported, never silently resampled; must stay rare
            out.append((seed, exc))
    return out


def test_certificate_holds_on_100_random_worlds(plans):
    failures = [(s, str(p)) for s, p in plans if isinstance(p, PlanError)]
    assert len(failures) <= 2, failures
    for _, p in plans:
        if not isinstance(p, PlanError):
            assert p.certificate.ok and p.certificate.min_margin >= 0.0


def test_independent_dense_exact_distance(plans):
    """Exact SDF from p_d(t) to every obstacle (and wall) >= d_q + eps at 4000 samples per plan."""
    for seed, p in plans[:40]:
        if isinstance(p, PlanError):
            continue
        t = np.linspace(0.0, p.duration, 4000)
        d = p.world.signed_distance(p.evaluate(t)[0])
        assert d.min() >= D_Q + EPS, (seed, d.min())


def test_tube_is_at_least_eps_and_matches_definition(plans):
    for _, p in plans[:20]:
        if isinstance(p, PlanError):
            continue
        t = np.linspace(0.0, p.duration, 3000)
        k_lo, k_hi = p.tube(t)
        b_lo, b_hi = p.bounds(t)
        pd = p.evaluate(t)[0]
        assert k_lo.min() >= EPS and k_hi.min() >= EPS
        np.testing.assert_allclose(k_hi, b_hi - pd - D_Q)
        np.testing.assert_allclose(k_lo, pd - b_lo - D_Q)
        # the reachable-set boxes (vehicle body included) at most touch the real obstacles
        d, _ = p.world.box_distance(p.tube_lo, p.tube_hi)
        assert d.min() >= -1e-9
        assert np.all(p.tube_margin_lo >= 0.0) and np.all(p.tube_margin_hi >= 0.0)


def test_rest_to_rest_and_c3_at_junctions(plans):
    for _, p in plans[:20]:
        if isinstance(p, PlanError):
            continue
        r = p.reference
        pos, v, a, j = r.evaluate(np.array([0.0, r.duration]))
        np.testing.assert_allclose(pos, [START, GOAL], atol=1e-6)
        np.testing.assert_allclose(np.vstack([v, a, j]), 0.0, atol=1e-6)
        knots = r.knots[1:-1]
        for h in (1e-7,):
            before = r.evaluate(knots - h)
            after = r.evaluate(knots + h)
            for k, (x0, x1) in enumerate(zip(before, after, strict=True)):
                scale = max(1.0, np.abs(x0).max())
                assert np.abs(x1 - x0).max() <= 1e-4 * scale, (k, np.abs(x1 - x0).max())


def test_limits_are_met(plans):
    for _, p in plans[:20]:
        if isinstance(p, PlanError):
            continue
        t = np.linspace(0.0, p.duration, 6000)
        _, v, a, j = p.evaluate(t)
        for x, lim in ((v, LIMITS.v_max), (a, LIMITS.a_max), (j, LIMITS.j_max)):
            assert np.linalg.norm(x, axis=1).max() <= lim * 1.01


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 4))
def test_bezier_derivatives_match_finite_differences(seed, segments):
    rng = np.random.default_rng(seed)
    knots = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 2.0, segments))])
    ref = PiecewiseBezier(knots, rng.normal(size=(segments, 8, 3)))
    t = rng.uniform(0.05, knots[-1] - 0.05, 20)
    t = t[np.min(np.abs(t[:, None] - knots[None]), axis=1) > 1e-3]  # FD straddling a knot is not a derivative
    h = 1e-5
    vals = ref.evaluate(t)
    for r in range(3):
        fd = (ref.evaluate(t + h)[r] - ref.evaluate(t - h)[r]) / (2 * h)
        np.testing.assert_allclose(
            fd, vals[r + 1], rtol=1e-4, atol=1e-4 * max(1.0, np.abs(vals[r + 1]).max())
        )


def _line(a, b, T=5.0) -> PiecewiseBezier:
    a, b = np.asarray(a, float), np.asarray(b, float)
    ctrl = a + np.linspace(0, 1, 8)[:, None] * (b - a)  # constant speed straight line
    return PiecewiseBezier(np.array([0.0, T]), ctrl[None])


def test_reference_pushed_into_an_obstacle_is_caught_with_where_and_how_much():
    world = World(
        np.array([0.0, -5.0, -5.0]), np.array([10.0, 5.0, 0.0]), (Sphere(np.array([5.0, 0.0, -2.5]), 0.5),)
    )
    # straight line passing 0.72 m from the sphere centre: box distance 0.72 - eps - r = 0.17 < d_q by 0.10
    ref = _line([1.0, 0.72, -2.5], [9.0, 0.72, -2.5], T=4.0)
    cert = certify(ref, world, EPS, EPS, D_Q)
    assert not cert.ok
    assert cert.min_margin == pytest.approx(-0.10, abs=2e-3)
    # The eps box's flat face makes the minimum a plateau |x - 5| <= eps (|t - 2| <= eps / 2 m/s): any sample on
    # it is the worst one, up to one sample spacing.
    assert cert.t_worst == pytest.approx(2.0, abs=EPS / 2.0 + 0.01)
    np.testing.assert_allclose(cert.p_worst, [5.0, 0.72, -2.5], atol=EPS + 0.02)
    assert cert.axis == 1 and cert.obstacle == 0
    assert f"t = {cert.t_worst:.3f}" in cert.message and "by 0.1000 m" in cert.message and "Sphere" in cert.message
    # the same line moved 0.3 m further out is certified, with the expected margin
    ok = certify(ref.translated([0.0, 0.3, 0.0]), world, EPS, EPS, D_Q)
    assert ok.ok and ok.min_margin == pytest.approx(0.20, abs=2e-3)


def test_planned_reference_pushed_into_obstacle_fails():
    world = forest(7)
    p = plan(world, START, GOAL, EPS, EPS, D_Q, LIMITS)
    # move the whole reference so that its mid-point sits on the closest obstacle's surface
    t = np.linspace(0, p.duration, 2000)
    pd = p.evaluate(t)[0]
    d, j = world.nearest(pd)
    k = int(np.argmin(np.where(j >= 0, d, np.inf)))
    q = world.nearest_point(pd[k], int(j[k]))
    cert = certify(p.reference.translated(q - pd[k]), world, EPS, EPS, D_Q)
    assert not cert.ok and cert.min_margin < -D_Q + 1e-6


def test_sampled_certificate_for_generic_reference_needs_speed_bound():
    class Circle:
        duration = 10.0

        def evaluate(self, t):
            t = np.atleast_1d(t)
            p = np.stack([5 + 2 * np.cos(t), 2 * np.sin(t), -2.5 + 0 * t], -1)
            return p, p, p, p

    world = World(
        np.array([0.0, -5.0, -5.0]), np.array([10.0, 5.0, 0.0]), (Sphere(np.array([5.0, 0.0, -2.5]), 1.0),)
    )
    with pytest.raises(TypeError):
        certify(Circle(), world, EPS, EPS, D_Q)
    cert = certify(Circle(), world, EPS, EPS, D_Q, speed_bound=2.0)
    # the circle keeps 2 - 1 = 1 m from the sphere centre's surface; the eps box corner is the limit
    assert cert.ok and 0.55 < cert.min_margin < 0.68


def test_coarse_sampling_refines_instead_of_failing():
    world = World(
        np.array([0.0, -5.0, -5.0]), np.array([10.0, 5.0, 0.0]), (Sphere(np.array([5.0, 0.0, -2.5]), 0.5),)
    )
    ref = _line([1.0, 0.9, -2.5], [9.0, 0.9, -2.5], T=4.0)  # margin 0.9 - 0.05 - 0.5 - 0.27 = 0.08
    cert = certify(ref, world, EPS, EPS, D_Q, speed_bound=2.0, resolution=1.0)
    assert cert.ok and 0.0 <= cert.min_margin <= 0.08 + 1e-9


def test_narrow_gap_fits_small_eps_but_not_large():
    walls = (
        Box(np.array([7.0, -5.0, -4.0]), np.array([8.0, -0.55, 0.0])),
        Box(np.array([7.0, 0.55, -4.0]), np.array([8.0, 5.0, 0.0])),
    )
    world = World(np.array([0.0, -5.0, -4.0]), np.array([16.0, 5.0, 0.0]), walls)
    a, b = np.array([2.0, 3.0, -2.0]), np.array([14.0, -3.0, -1.5])
    p = plan(world, a, b, 0.05, 0.05, D_Q, LIMITS)
    assert p.certificate.ok
    with pytest.raises(PlanError) as exc:
        plan(world, a, b, 0.3, 0.3, D_Q, LIMITS)
    assert exc.value.failure is PlanFailure.UNREACHABLE and "unreachable" in str(exc.value)


def test_asymmetric_eps_and_waypoints():
    world = forest(3)
    wp = np.array([[6.0, 8.0, -3.0]])
    if world.signed_distance(wp)[0] < 1.0:
        pytest.skip("waypoint landed in an obstacle for this seed")
    p = plan(
        world,
        START,
        GOAL,
        np.array([0.05, 0.1, 0.02]),
        np.array([0.15, 0.05, 0.08]),
        D_Q,
        LIMITS,
        waypoints=wp,
    )
    assert p.certificate.ok
    d = np.linalg.norm(p.evaluate(p.reference.knots)[0] - wp, axis=1)
    assert d.min() < 1e-6  # passes through the waypoint at a junction
    k_lo, k_hi = p.tube(np.linspace(0, p.duration, 2000))
    assert np.all(k_lo >= [0.05, 0.1, 0.02]) and np.all(k_hi >= [0.15, 0.05, 0.08])


def test_blocked_start_is_refused_with_distance():
    world = World(LO, HI, (Box(np.array([-1.0, 0.0, -6.0]), np.array([1.0, 0.8, 0.0])),))
    with pytest.raises(PlanError) as exc:
        plan(world, START, GOAL, EPS, EPS, D_Q, LIMITS)
    assert exc.value.failure is PlanFailure.START_BLOCKED and exc.value.key == "start"
    assert "needs 0.300 m" in str(exc.value) and "has 0.150 m" in str(exc.value)  # 0.2 m minus eps


def test_planar_world_for_the_arm():
    world = World(np.array([1.5, -0.6]), np.array([2.7, 0.6]), (Sphere(np.array([2.1, 0.0]), 0.15),))
    p = plan(world, [1.6, -0.5], [2.6, 0.5], 0.02, 0.02, 0.0, Limits(0.5, 1.0, 3.0))
    assert p.certificate.ok and p.reference.dim == 2
    t = np.linspace(0, p.duration, 2000)
    assert world.signed_distance(p.evaluate(t)[0]).min() >= 0.02
