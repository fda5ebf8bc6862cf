"""The fly bench's helpers: the machine-speed probe taken before each flight, and how flights are summarised."""

from __future__ import annotations

import math
from types import SimpleNamespace

from hypothesis import given
from hypothesis import strategies as st

from spgc_drone.bench.control import controller_step_ns
from spgc_drone.bench.fly import _median, _rates, machine_step_us


def test_the_machine_speed_probe_times_every_controller_step() -> None:
    samples = controller_step_ns(300)
    assert samples.shape == (300,)
    assert all(math.isfinite(x) and x > 0 for x in samples)
    assert 0.0 < machine_step_us() < 10_000.0  # a controller step, in us: far under 10 ms on any machine


def _flight(rate: float, step_us: float = 20.0) -> SimpleNamespace:
    return SimpleNamespace(sim_time=30.0, stats={"wall_s": 30.0 / rate, "machine_step_us": step_us})


@given(st.lists(st.floats(0.1, 50.0), min_size=1, max_size=7))
def test_the_median_flight_is_the_lower_middle_by_rate(rates: list[float]) -> None:
    runs = [(_flight(r), None) for r in rates]
    f, _ = _median(runs)
    got = f.sim_time / f.stats["wall_s"]
    assert math.isclose(got, sorted(rates)[(len(rates) - 1) // 2], rel_tol=1e-12)


def test_a_note_gives_each_rate_with_the_machine_speed_before_it() -> None:
    note = _rates([(_flight(3.861, 18.94), None), (_flight(2.5, 26.5), None)])
    assert note == "3.86x (18.9 us), 2.50x (26.5 us)"
