"""Mission YAML: bundled missions load and plan, frames convert once, bad input names file and line."""

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from sim.params import Gust, Payload
from spgc_drone.mission import MissionError, from_node, load_mission
from spgc_drone.planning import PlanError, plan_mission

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
QUAD = sorted(p for p in MISSIONS.glob("*.yaml") if not p.name.startswith("arm_"))

GOOD = """\
version: 1
name: t
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: cylinder, center: [8, 2], radius: 0.3, z: [0, 3]}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
"""


def write(tmp_path, text: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text(text)
    return p


def error(tmp_path, text: str) -> MissionError:
    with pytest.raises(MissionError) as exc:
        load_mission(write(tmp_path, text))
    return exc.value


@pytest.mark.parametrize("path", QUAD, ids=lambda p: p.name)
def test_bundled_quadrotor_missions_load_and_plan(path):
    m = load_mission(path)
    if m.eps_auto:  # the search sets eps (tests/test_envelope.py); plan at the bound its first round starts from
        e = np.full(3, m.envelope.search.eps_start)
        m = replace(m, eps_lo=e, eps_hi=e)
    p = plan_mission(m)
    assert p.certificate.ok and np.all(p.min_tube_margin > 0)
    assert 3.0 < p.duration < 40.0


def test_bundled_arm_missions_load_with_raw_arm_node():
    for path in MISSIONS.glob("arm_*.yaml"):
        m = load_mission(path)
        assert m.kind == "arm" and isinstance(m.arm, yaml.MappingNode)


def test_paper_worlds_match_the_paper_setup():
    for k in range(1, 7):
        m = load_mission(MISSIONS / f"paper_world_{k}.yaml")
        np.testing.assert_allclose(m.start, [0.0, 1.0, -5.0])  # ENU (1, 0, 5) in NED
        assert len(m.world.obstacles) == 30 and m.d_q == 0.27
        np.testing.assert_allclose(m.eps_lo, 0.05)
        assert 10.0 <= np.linalg.norm(m.goal - m.start) <= 18.0
        assert m.controller.position.L1 == (0.25,) * 3 and m.controller.position.L2 == (8.0,) * 3


def test_enu_converted_to_ned_once(tmp_path):
    text = GOOD.replace("eps: 0.05", "eps: {lo: [0.01, 0.02, 0.03], hi: [0.04, 0.05, 0.06]}")
    text += "sim:\n  disturbances: {wind: [1.0, 2.0, 3.0]}\n"
    m = load_mission(write(tmp_path, text))
    np.testing.assert_allclose(m.start, [1.0, 1.0, -1.5])
    np.testing.assert_allclose(m.goal, [8.0, 8.0, -2.0])
    np.testing.assert_allclose(m.world.bounds_lo, [0, 0, -4])
    np.testing.assert_allclose(m.world.bounds_hi, [10, 10, 0])
    box, cyl = m.world.obstacles
    np.testing.assert_allclose(box.lo, [4, 4, -3])
    np.testing.assert_allclose(box.hi, [6, 5, 0])
    assert (cyl.z_lo, cyl.z_hi) == (-3.0, 0.0)
    np.testing.assert_allclose(cyl.center_xy, [2, 8])
    # ENU up bound becomes the NED lower bound on z
    np.testing.assert_allclose(m.eps_lo, [0.02, 0.01, 0.06])
    np.testing.assert_allclose(m.eps_hi, [0.05, 0.04, 0.03])
    assert m.sim.disturbances.wind == (2.0, 1.0, -3.0)
    assert m.text == text and m.key_line("goal") == 10


def test_generator_is_reproducible():
    a = load_mission(MISSIONS / "paper_world_2.yaml").world
    b = load_mission(MISSIONS / "paper_world_2.yaml").world
    c = load_mission(MISSIONS / "paper_world_3.yaml").world
    np.testing.assert_array_equal(a.aabbs[0], b.aabbs[0])
    assert not np.array_equal(a.aabbs[0], c.aabbs[0])


BAD = [
    ("unknown top key", GOOD + "speed: 3\n", 12, "speed", "unknown key 'speed'"),
    ("unknown nested key", GOOD + "sim:\n  vehicle: {masss: 2}\n", 13, "sim.vehicle.masss", "unknown key"),
    ("wrong type", GOOD.replace("eps: 0.05", "eps: fast"), 11, "eps", "str 'fast'"),
    ("negative eps", GOOD.replace("eps: 0.05", "eps: -0.05"), 11, "eps", "positive bounds"),
    ("zero eps axis", GOOD.replace("eps: 0.05", "eps: [0.05, 0.0, 0.05]"), 11, "eps", "[0.05, 0.0, 0.05]"),
    ("eps missing hi", GOOD.replace("eps: 0.05", "eps: {lo: 0.05}"), 11, "eps.hi", "missing"),
    (
        "start in obstacle",
        GOOD.replace("start: [1, 1, 1.5]", "start: [4.5, 5, 1]"),
        9,
        "start",
        "inside obstacle 0",
    ),
    (
        "goal outside world",
        GOOD.replace("goal: [8, 8, 2]", "goal: [8, 8, 5]"),
        10,
        "goal",
        "outside the world",
    ),
    ("goal too close", GOOD.replace("goal: [8, 8, 2]", "goal: [8, 2.4, 2]"), 10, "goal", "from obstacle 1"),
    (
        "L2 breaks Theorem 1",
        GOOD + "controller:\n  position:\n    L2: [8, 1.0, 8]\n",
        14,
        "controller.position.L2",
        "Theorem 1",
    ),
    ("bad preset", GOOD + "controller: {preset: fast}\n", 12, "controller.preset", "'default' or 'paper'"),
    ("obstacle type", GOOD.replace("type: box", "type: cone"), 7, "world.obstacles[0].type", "cone"),
    ("missing goal", GOOD.replace("goal: [8, 8, 2]\n", ""), 1, "goal", "missing"),
    ("version", GOOD.replace("version: 1", "version: 2"), 1, "version", "schema version 1"),
    ("yaml syntax", GOOD.replace("eps: 0.05", "eps: [0.05"), 12, "", "valid YAML"),
    ("frame", GOOD.replace("frame: enu", "frame: xyz"), 3, "frame", "'ned'"),
    ("limits", GOOD + "limits: {v_max: 0}\n", 12, "limits.v_max", "positive"),
    (
        "gust list",
        GOOD + "sim:\n  disturbances:\n    gusts: {t_start: 1}\n",
        14,
        "sim.disturbances.gusts",
        "a list",
    ),
]


@pytest.mark.parametrize("text,line,key,needle", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_names_file_line_key(tmp_path, text, line, key, needle):
    err = error(tmp_path, text)
    assert err.file.endswith("m.yaml") and err.line == line and err.key == key, str(err)
    assert needle in str(err), str(err)
    assert str(err).startswith(f"{err.file}:{line}: ")


def test_unreachable_goal_is_refused_with_line(tmp_path):
    wall = "    - {type: box, lo: [3, 0, 0], hi: [3.5, 10, 4]}\n"
    text = GOOD.replace("  obstacles:\n", "  obstacles:\n" + wall)
    m = load_mission(write(tmp_path, text))
    with pytest.raises(PlanError) as exc:
        plan_mission(m)
    assert str(exc.value).startswith(f"{m.path}:11: goal: mission refused: goal unreachable")


def test_narrow_gap_refuses_large_eps(tmp_path):
    text = (MISSIONS / "narrow_gap.yaml").read_text().replace("\neps: 0.05", "\neps: 0.3")
    with pytest.raises(PlanError, match="unreachable"):
        plan_mission(load_mission(write(tmp_path, text)))


@dataclass(frozen=True)
class _Inner:
    gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    name: str = "x"


@dataclass(frozen=True)
class _Outer:
    inner: _Inner
    gusts: tuple[Gust, ...] = ()
    payload: Payload | None = None
    count: int = 1


def test_from_node_maps_nested_dataclasses():
    node = yaml.compose(
        "inner: {gain: 2.5}\ngusts:\n  - {t_start: 3, velocity: [1, 0, 0]}\npayload: {mass: 0.5}\n"
    )
    out = from_node(_Outer, node, "x.yaml")
    assert out.inner.gain == (2.5, 2.5, 2.5) and out.inner.name == "x"
    assert out.gusts == (Gust(t_start=3.0, velocity=(1.0, 0.0, 0.0)),)
    assert out.payload == Payload(mass=0.5) and out.count == 1
    with pytest.raises(MissionError, match=r"x.yaml:1: inner: expected a value for required key"):
        from_node(_Outer, yaml.compose("count: 2\n"), "x.yaml")
    with pytest.raises(MissionError, match=r"x.yaml:2: count: expected an integer, found 2.5 \(float\)"):
        from_node(_Outer, yaml.compose("inner: {}\ncount: 2.5\n"), "x.yaml")
