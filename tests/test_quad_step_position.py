"""The drone step's law output, built on its first read, is exactly what the law's own update gives."""

import copy

import numpy as np
import pytest

from spgc_drone.control.config import controller_preset
from spgc_drone.control.quad import Reference, SPGCQuadController, VehicleMeasurement

FIELDS = ("u", "du", "e1", "e2", "z", "z_dot", "P", "margin")


def _samples(rng, k, err_scale):
    q = np.array([1.0, 0.05, -0.03, 0.2])
    for i in range(k):
        q = q + 0.01 * rng.standard_normal(4)
        p_d = rng.uniform(-2, 2, 3)
        meas = VehicleMeasurement(t=i * 1e-3, p=tuple(p_d + err_scale * rng.uniform(-1, 1, 3)),
                                  v=tuple(rng.standard_normal(3)), q=tuple(q / np.linalg.norm(q)),
                                  gyro=tuple(0.5 * rng.standard_normal(3)),
                                  accel=tuple(np.array([0.0, 0.0, -9.81]) + rng.standard_normal(3)),
                                  rotor_speed=tuple(rng.uniform(500.0, 900.0, 4)))
        yield meas, Reference(p=tuple(p_d), v=tuple(rng.standard_normal(3)), a=tuple(rng.standard_normal(3)),
                              j=tuple(rng.standard_normal(3)), yaw=float(rng.uniform(-3, 3)))


@pytest.mark.parametrize("preset", ["default", "paper", "no-barrier"])
def test_step_position_equals_the_law_update_bit_for_bit(preset):
    """Samples inside and outside the bound (the recovery law too): every signal identical, as float64 bits."""
    rng = np.random.default_rng(5)
    ctrl = SPGCQuadController(controller_preset(preset), (0.06, 0.05, 0.07), (0.05, 0.08, 0.06), 1000.0)
    seen_violation = False
    for meas, ref in _samples(rng, 60, err_scale=0.08):
        law = copy.deepcopy(ctrl.position)  # the law's state (recovering) before this sample
        step = ctrl.update(meas, ref)
        assert step._position is None  # nothing built before the first read
        want = law.update(meas.p, meas.v, step.x2dot_0, step.u_0, ref.p, ref.v, ref.a,
                          ctrl._e_sched if ctrl._sched_wc is not None else None)
        got = step.position
        assert step.position is got  # built once
        for name in FIELDS:
            a, b = getattr(got, name), getattr(want, name)
            assert a.dtype == b.dtype == np.float64 and a.shape == b.shape == (3,), name
            assert a.tobytes() == b.tobytes(), name
        assert got.violation is want.violation
        assert law.recovering == ctrl.position.recovering
        seen_violation |= got.violation
    assert seen_violation  # the samples reached outside the bound
