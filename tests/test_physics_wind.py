"""Wind and gust shapes."""

import math

import pytest

from sim.params import Gust
from sim.physics.wind import GustShape, Wind, gust_factor


def test_step_gust_switches_on_at_t_start_and_stays():
    w = Wind((1.0, 0.0, 0.0), [Gust(t_start=2.0, velocity=(0.0, 5.0, 0.0), shape="step")])
    assert w.at(1.999) == (1.0, 0.0, 0.0)
    assert w.at(2.0) == (1.0, 5.0, 0.0)
    assert w.at(100.0) == (1.0, 5.0, 0.0)


def test_one_minus_cos_gust_ramps_smoothly_to_full():
    g = Gust(t_start=1.0, velocity=(4.0, 0.0, 0.0), shape="one_minus_cos", duration=0.5)
    w = Wind((0.0, 0.0, 0.0), [g])
    assert w.at(0.99)[0] == 0.0
    assert w.at(1.25)[0] == pytest.approx(2.0)  # half-way: half the gust
    assert w.at(1.125)[0] == pytest.approx(4.0 * 0.5 * (1 - math.cos(math.pi / 4)))
    assert w.at(1.5)[0] == 4.0 and w.at(9.0)[0] == 4.0
    # continuous with zero slope at both ends
    eps = 1e-6
    assert (w.at(1.0 + eps)[0] - w.at(1.0)[0]) / eps < 1e-4
    assert (w.at(1.5)[0] - w.at(1.5 - eps)[0]) / eps < 1e-4


def test_gusts_add_up():
    w = Wind((0.0, 0.0, 1.0), [Gust(t_start=0.0, velocity=(1.0, 0.0, 0.0)),
                               Gust(t_start=1.0, velocity=(1.0, 2.0, 0.0))])
    assert w.at(2.0) == (2.0, 2.0, 1.0)
    assert not w.is_constant and Wind((0, 0, 0)).is_constant


def test_gust_factor_bounds():
    for t in [0.0, 0.3, 0.7, 1.2, 5.0]:
        assert 0.0 <= gust_factor(GustShape.ONE_MINUS_COS, 0.5, 0.5, t) <= 1.0


def test_zero_duration_one_minus_cos_is_refused():
    with pytest.raises(ValueError, match="duration"):
        Wind((0, 0, 0), [Gust(shape="one_minus_cos", duration=0.0)])


def test_ramp_gust_rises_linearly_at_the_stated_rate():
    w = Wind((0.0, 0.0, 0.0), [Gust(t_start=1.0, velocity=(0.0, -3.0, 0.0), shape="ramp", duration=0.5)])
    assert w.at(1.0)[1] == 0.0
    assert w.at(1.25)[1] == pytest.approx(-1.5)
    assert w.at(1.5)[1] == -3.0 and w.at(4.0)[1] == -3.0
    rate = (w.at(1.3)[1] - w.at(1.2)[1]) / 0.1
    assert rate == pytest.approx(-6.0)
