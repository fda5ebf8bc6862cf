"""run_batch against spgc_drone.harness.run_closed_loop, case by case (same plants, same noise seeds)."""

from dataclasses import replace

import numpy as np
import pytest

from sim.params import Disturbances, Gust, Payload, Push, SimConfig
from spgc_drone.cases import PAPER_NOISE
from spgc_drone.control.config import controller_preset
from spgc_drone.control.quad import SPGCQuadController
from spgc_drone.evaluation.batch import BatchCase, run_batch
from spgc_drone.harness import run_closed_loop
from spgc_drone.planning.circle import CircleReference
from spgc_drone.planning.world import Cylinder, World

# A circle that starts turning early, so a short run exercises the whole loop.
CIRCLE = CircleReference(t_hover=0.2, t_ramp=0.8)
WORLD = World(
    np.array([-10.0, -10.0, -10.0]),
    np.array([10.0, 10.0, 0.0]),
    (Cylinder(np.array([4.0, 2.0]), 0.5, -10.0, 0.0),),
)
EPS = np.full(3, 0.05)
DURATION = 1.5


def _sim(seed=0, sensors=None, **dist):
    s = SimConfig(disturbances=Disturbances(**dist), seed=seed)
    return s if sensors is None else replace(s, sensors=sensors)


CASES = [
    BatchCase(_sim(), CIRCLE, DURATION, EPS, EPS),
    BatchCase(_sim(mass_scale=1.3, wind=(3.0, 0.0, 0.0)), CIRCLE, DURATION, EPS, EPS, world=WORLD),
    BatchCase(
        _sim(payload=Payload(0.3, 0.5), gusts=(Gust(0.6, (2.0, 0.0, 0.0), "one_minus_cos", 0.3),)),
        CIRCLE,
        DURATION,
        EPS,
        0.8 * EPS,
    ),
    BatchCase(_sim(seed=1, sensors=PAPER_NOISE, motor_tau=0.06), CIRCLE, DURATION, EPS, EPS),
    BatchCase(
        _sim(seed=2, sensors=PAPER_NOISE, pushes=(Push(0.4, 0.2, (4.0, 0.0, 0.0)),)), CIRCLE, 1.0, EPS, EPS
    ),
    BatchCase(_sim(mass_scale=3.0), CIRCLE, DURATION, EPS, EPS),  # cannot hover: falls and diverges
    BatchCase(_sim(gusts=(Gust(0.3, (5.0, 0.0, 0.0), "step"),)), CIRCLE, DURATION, 0.2 * EPS, 0.2 * EPS),
]


@pytest.mark.parametrize("preset,rate", [("default", None), ("paper", 500.0)])
def test_batch_gives_the_same_summary_as_each_case_alone(preset, rate):
    cfg = controller_preset(preset)
    got = run_batch(CASES, cfg, control_rate_hz=rate, batch_size=4, chunk=300)  # several batches and chunks
    for i, c in enumerate(CASES):
        ctrl = SPGCQuadController(cfg, c.eps_lo, c.eps_hi, rate or c.sim.rate_hz)
        want = run_closed_loop(
            c.sim, ctrl, c.reference, c.duration, c.eps_lo, c.eps_hi, world=c.world, control_rate_hz=rate
        )
        r = got[i]
        assert r.samples == len(want.t), i
        assert r.diverged == want.diverged, i
        np.testing.assert_allclose(r.max_abs_e, want.max_abs_e, rtol=1e-9, atol=1e-12, err_msg=str(i))
        np.testing.assert_allclose(r.rms_e, want.rms_e, rtol=1e-9, atol=1e-12, err_msg=str(i))
        np.testing.assert_allclose(r.margin, want.margin, rtol=1e-9, atol=1e-12, err_msg=str(i))
        assert r.violations == want.violations and r.saturated == want.saturated, i
        assert r.collided == want.collided and r.inside == want.inside, i
        assert r.min_distance == pytest.approx(want.min_distance, rel=1e-9), i
        outside = np.any((want.e >= want.eps_hi) | (want.e <= -want.eps_lo), axis=1).sum()
        assert r.violation_samples == outside, i
    assert got[5].diverged and np.isfinite(got[1].min_distance)
    if preset == "default":
        assert not got[0].diverged and got[0].inside and not got[6].inside  # every verdict occurs


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError, match="case 0: eps_lo must be positive"):
        run_batch([BatchCase(SimConfig(), CIRCLE, 0.1, -EPS, EPS)])


def test_campaign_rows_match_run_scenario(tmp_path):
    from test_campaign import TINY, rows_close

    from spgc_drone.evaluation.batch import campaign_rows
    from spgc_drone.evaluation.campaign import run_scenario
    from spgc_drone.evaluation.spec import load_campaign, scenarios

    path = tmp_path / "tiny.yaml"
    controllers = "[spgc, spgc-paper, px4, se3, indi, indi-tuned]"
    path.write_text(TINY.format(cases=4, duration=0.6).replace("[spgc, px4]", controllers))
    spec = load_campaign(path)
    scs = scenarios(spec)
    got = campaign_rows(spec, scs)
    want = sorted((r for sc in scs for r in run_scenario(spec, sc, spec.controllers)), key=lambda r: r.case)
    assert [r.case for r in got] == [r.case for r in want]
    flown = [r for r in got if r.status == "flown" and r.controller == "spgc"]
    assert len({r.control_rate_hz for r in flown}) == 2 and any(r.noise_scale > 0 for r in flown)
    for a, b in zip(got, want, strict=True):
        rows_close(a, b)
