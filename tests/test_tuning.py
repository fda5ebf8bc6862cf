"""The INDI peer (Tal and Karaman) and the equal-budget tuner of the baselines, in-process and short."""

from dataclasses import replace

import numpy as np
import pytest

from sim.params import Disturbances, Gust, SimConfig
from spgc_drone.cases import acceptance_cases
from spgc_drone.control.config import NominalVehicle
from spgc_drone.evaluation import tuning
from spgc_drone.evaluation.indi_peer import INDIPeerGains, INDIPositionPeer, indi_gains_from_dict
from spgc_drone.evaluation.registry import make_controller
from spgc_drone.evaluation.spec import load_campaign
from spgc_drone.harness import run_closed_loop
from spgc_drone.planning.circle import CircleReference

EPS = np.full(3, 0.05)
CIRCLE = acceptance_cases()[0].reference
WINDY = SimConfig(disturbances=Disturbances(wind=(2.0, -1.0, 0.0), mass_scale=1.1,
                                            gusts=(Gust(1.0, (0.0, 2.0, 0.0), "one_minus_cos", 0.5),)))

TRAINING = """\
version: 1
name: tiny_training
seed: 5
cases: 1
controllers: [se3]
duration: 2.5
world: {seed_offset: 20000}
uncertainty:
  wind_speed: 2.0
  gust_speed: 1.5
  gust_t: 1.5
"""


def test_indi_peer_holds_a_hover_in_wind_with_a_gust_and_a_heavier_vehicle():
    hover = CircleReference(t_hover=100.0)
    run = run_closed_loop(WINDY, INDIPositionPeer(NominalVehicle(), EPS, EPS, 1000.0), hover, 3.0, EPS, EPS)
    assert not run.diverged
    # 10 mm, a fifth of eps: the wind starts as a step at t = 0 (measured 5.5 mm)
    assert float(np.max(run.max_abs_e)) < 0.01, run.max_abs_e


def test_indi_peer_tracks_the_circle_in_wind():
    run = run_closed_loop(WINDY, INDIPositionPeer(NominalVehicle(), EPS, EPS, 1000.0), CIRCLE, 6.0, EPS, EPS)
    assert not run.diverged and run.inside
    assert float(np.max(run.max_abs_e)) < 0.01, run.max_abs_e  # 10 mm through the ramp onto 2 m/s


def test_indi_peer_with_the_linearised_gains_is_the_no_barrier_ablation():
    """Kx = 1 + L2 (L1 + K1) = 37, Kv = L1 + K1 + L2 = 12, no jerk feedback: the same law as SP-PGC with P = I."""
    a = run_closed_loop(WINDY, make_controller("indi", EPS, EPS, 1000.0), CIRCLE, 3.0, EPS, EPS)
    b = run_closed_loop(WINDY, make_controller("spgc-no-barrier", EPS, EPS, 1000.0), CIRCLE, 3.0, EPS, EPS)
    assert np.max(np.abs(a.p - b.p)) < 1e-9
    c = run_closed_loop(WINDY, INDIPositionPeer(NominalVehicle(), EPS, EPS, 1000.0,
                                                replace(INDIPeerGains(), kj=1.0)), CIRCLE, 3.0, EPS, EPS)
    assert np.max(np.abs(c.p - b.p)) > 1e-6  # the jerk feedback is a different law


def test_indi_gains_from_a_flat_mapping():
    g = indi_gains_from_dict({"kx": 50, "kv": 14.0, "ki": 2.0, "kj": 0.5, "att_kp": 400, "att_kd": 30,
                              "filter_hz": 20})
    assert g.kx == (50.0,) * 3 and g.kv == (14.0,) * 3 and g.ki == (2.0,) * 3 and g.kj == 0.5
    assert g.attitude.Kp[:2] == (400.0, 400.0) and g.attitude.Kp[2] == INDIPeerGains().attitude.Kp[2]
    assert g.accel_filter_hz == 20.0 and g.attitude.gyro_filter_hz == 20.0
    with pytest.raises(ValueError, match="kx"):
        INDIPositionPeer(NominalVehicle(), EPS, EPS, 1000.0, replace(INDIPeerGains(), kx=(0.0, 1.0, 1.0)))


def test_tuner_improves_its_objective_over_the_default_within_a_tiny_budget(tmp_path):
    path = tmp_path / "train.yaml"
    path.write_text(TRAINING)
    cases = tuning.training_cases(load_campaign(path))
    assert len(cases) == 1
    res = tuning.tune("se3", cases, budget=10, seed=2, population=5)
    assert res.evaluations == 10 == len(res.history)
    assert res.initial == tuning.defaults("se3")
    assert res.initial_objective == pytest.approx(tuning.objective("se3", res.initial, cases))
    assert res.best_objective == min(res.history)
    assert res.best_objective < 0.7 * res.initial_objective, (res.initial_objective, res.best_objective)
    assert tuning.objective("se3", res.best, cases) == pytest.approx(res.best_objective)
    out = tmp_path / "se3.yaml"
    tuning.write_result(res, out, str(path), "digest", len(cases))
    name, gains = tuning.load_gains(out)
    assert name == "se3" and gains == pytest.approx(res.best, rel=1e-5)


def test_tuner_refuses_a_budget_that_is_not_whole_generations():
    with pytest.raises(ValueError, match="multiple of the population"):
        tuning.tune("se3", [object()], budget=12, seed=0, population=5)
    with pytest.raises(ValueError, match="cannot tune"):
        tuning.tunables("spgc")


class _JumpReference:
    """Hover, then the reference jumps 3 m: the error passes the harness's 1 m at once (lost control)."""

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        p = np.zeros((len(t), 3))
        p[:, 2] = -5.0
        p[t >= 0.5, 0] = 3.0
        return p, np.zeros_like(p), np.zeros_like(p), np.zeros_like(p)


def test_loss_of_control_scores_the_penalty_plus_the_part_not_flown():
    lost = tuning.TrainingCase(0, None, _JumpReference(), 2.0, SimConfig(), 0.05, 1000.0)
    score = tuning.case_score("se3", tuning.defaults("se3"), lost)
    assert tuning.LOSS_OF_CONTROL + 0.7 < score <= tuning.LOSS_OF_CONTROL + 0.75  # lost at 0.5 s of 2 s
    flown = tuning.TrainingCase(0, None, CIRCLE, 2.0, SimConfig(), 0.05, 1000.0)
    assert tuning.case_score("se3", tuning.defaults("se3"), flown) < 0.05
    assert tuning.objective("se3", tuning.defaults("se3"), [flown, lost, flown]) == score


def test_a_bad_gains_file_names_itself(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller: se3\ngains: {kx: 3.0, Kp: 2.0}\n")
    with pytest.raises(ValueError, match=r"bad\.yaml.*Kp"):
        tuning.load_gains(bad)
    with pytest.raises(ValueError, match="spgc tune"):
        tuning.load_gains(tmp_path / "missing.yaml")


@pytest.mark.parametrize("name", ["px4-tuned", "se3-tuned", "indi-tuned"])
def test_shipped_tuned_gains_load_and_fly_the_circle(name):
    base = name.removesuffix("-tuned")
    controller, gains = tuning.load_gains(tuning.tuned_file(base))
    assert controller == base and set(gains) == {t.name for t in tuning.tunables(base)}
    run = run_closed_loop(SimConfig(), make_controller(name, EPS, EPS, 1000.0), CIRCLE, 3.0, EPS, EPS)
    assert not run.diverged
    assert float(np.max(run.max_abs_e)) < 0.2, run.max_abs_e
