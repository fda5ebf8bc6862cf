"""Arm missions: loading through the mission loader, clear errors, the region certificate, the reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spgc_drone.arm.case import ArmCaseError, ArmControllerKind, Differentiation, load_arm_case
from spgc_drone.arm.reference import CircleReference
from spgc_drone.arm.region import certify_region
from spgc_drone.arm.runner import build_reference
from spgc_drone.mission import MissionError

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
ALL = sorted(MISSIONS.glob("arm_*.yaml"))


def test_every_bundled_arm_mission_loads_and_is_certified():
    assert len(ALL) >= 14
    for path in ALL:
        mf = load_arm_case(path)
        cert = certify_region(build_reference(mf.case), mf.world, mf.case.gains.eps_lo, mf.case.gains.eps_hi,
                              mf.case.duration)
        assert cert.ok, (path.name, cert.message)
        assert cert.min_margin > 0.0


def test_paper_settings_are_the_ones_loaded():
    t2 = load_arm_case(MISSIONS / "arm_task2.yaml").case
    assert t2.reference.center == (2.3, 0.1) and t2.reference.radius == 0.2
    assert t2.tool.length0 == 0.4 and np.isclose(t2.tool.angle0, np.pi / 4)
    assert t2.tool.length_rate == -0.002 and t2.tool.angle_rate == -0.002
    assert t2.gains.gbar == ((10.0, 0.0), (0.0, 10.0)) and t2.gains.L2 == (2.0, 2.0)
    weld = load_arm_case(MISSIONS / "arm_weld_960g.yaml").case
    assert weld.gains.gbar == ((120.0, 0.0, 0.0), (0.0, 120.0, 80.0))
    assert weld.payload_mass == 0.96 and weld.gains.eps_hi == (0.01, 0.01)
    noisy = load_arm_case(MISSIONS / "arm_weld_960g_noise_push2.yaml").case
    assert noisy.sensing.differentiator is Differentiation.SVF and noisy.sensing.position_noise == 1e-4
    assert load_arm_case(MISSIONS / "arm_task1_jtpd.yaml").case.controller is ArmControllerKind.JT_PD


def _write(tmp_path, arm_body: str, world: str = "world:\n  bounds: {lo: [1.55, -0.55], hi: [2.65, 0.55]}\n"):
    text = (MISSIONS / "arm_task1.yaml").read_text()
    head = text[: text.index("world:")]
    path = tmp_path / "bad.yaml"
    path.write_text(head + world + "arm:\n" + arm_body)
    return path


GOOD = """  preset: vertical_2dof_115
  reference: {center: [2.1, 0.0], radius: 0.2}
  gains: {gbar: [[10.0, 0.0], [0.0, 10.0]], L1: [1.0, 1.0], L2: [2.0, 2.0], eps_lo: [0.3, 0.3],
          eps_hi: [0.3, 0.3]}
"""


def test_unknown_key_names_file_line_and_key(tmp_path):
    path = _write(tmp_path, GOOD + "  gbarr: 3\n")
    with pytest.raises(MissionError) as err:
        load_arm_case(path)
    assert str(path) in str(err.value) and "arm.gbarr" in str(err.value)
    assert err.value.line == 17


def test_wrong_type_and_wrong_gbar_shape_are_refused(tmp_path):
    with pytest.raises(MissionError, match="arm.duration"):
        load_arm_case(_write(tmp_path, GOOD + "  duration: long\n"))
    bad = GOOD.replace("[[10.0, 0.0], [0.0, 10.0]]", "[[10.0, 0.0, 1.0], [0.0, 10.0, 1.0]]")
    with pytest.raises(ArmCaseError, match="arm.gains.gbar") as err:
        load_arm_case(_write(tmp_path, bad))
    assert err.value.line == 15
    with pytest.raises(ArmCaseError, match="arm.preset: expected one of"):
        load_arm_case(_write(tmp_path, GOOD.replace("vertical_2dof_115", "nope")))


def test_certificate_refuses_a_region_too_tight_for_eps(tmp_path):
    mf = load_arm_case(_write(tmp_path, GOOD, "world:\n  bounds: {lo: [1.7, -0.45], hi: [2.5, 0.45]}\n"))
    cert = certify_region(build_reference(mf.case), mf.world, (0.3, 0.3), (0.3, 0.3), 20.0)
    assert not cert.ok and cert.min_margin < 0


@settings(max_examples=30, deadline=None)
@given(st.floats(0.01, 19.0), st.floats(0.05, 1.0), st.floats(-2.0, 2.0), st.floats(-3.0, 3.0))
def test_circle_reference_derivatives_match_finite_differences(t, r, w, phase):
    ref = CircleReference((2.0, 0.5), r, w, phase, 20.0)
    h = 1e-5
    p, v, a, j = (x[0] for x in ref.evaluate(t))
    pp, vp, ap, _ = (x[0] for x in ref.evaluate(t + h))
    pm, vm, am, _ = (x[0] for x in ref.evaluate(t - h))
    assert np.allclose(v, (pp - pm) / (2 * h), atol=1e-6)
    assert np.allclose(a, (vp - vm) / (2 * h), atol=1e-5)
    assert np.allclose(j, (ap - am) / (2 * h), atol=1e-4)
    assert np.isclose(np.linalg.norm(p - (2.0, 0.5)), r)
