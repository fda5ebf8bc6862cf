"""An arm case: what a ``kind: arm`` mission's ``arm`` node holds, as typed frozen dataclasses.

The mission loader keeps the raw ``arm`` node and its generic ``from_node`` maps it onto ``ArmCase`` (type
checks, unknown keys, line numbers). The mission's top-level 2-D ``world`` (bounds and obstacles in the arm
plane) is the restricted working region the reference is certified against.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path

from sim.arm.params import PRESETS, ToolParams, TorquePush
from spgc_drone.mission import MissionError, MissionKind, from_node, load_mission
from spgc_drone.planning.world import World

Vec = tuple[float, ...]


class ArmCaseError(MissionError):
    """A bad arm mission beyond types: names the file, line, key, what was expected and what was found."""


class Differentiation(enum.StrEnum):
    """Where the controller's tip velocity and acceleration come from."""

    EXACT = "exact"  # the plant's exact derivatives (noise-free studies)
    BACKWARD = "backward"  # raw backward differences of the measured position
    SVF = "svf"  # 3rd-order state-variable filter w_c^3 / (s + w_c)^3 (the documented default with noise)
    LEVANT = "levant"  # Levant's robust exact differentiator


class ArmControllerKind(enum.StrEnum):
    SPGC = "spgc"  # the shared SP-PGC core: tip data and applied torques only
    JT_PD = "jt_pd"  # comparison: Jacobian-transpose PD with gravity compensation and the NOMINAL tool


@dataclass(frozen=True)
class CircleSpec:
    center: Vec
    radius: float
    omega: float = 1.0
    phase: float = 0.0


@dataclass(frozen=True)
class GainsSpec:
    """SP-PGC gains of eqs. (16)-(22): gbar is m x n (rows), L1, L2, eps per task axis."""

    gbar: tuple[Vec, ...]
    L1: Vec
    L2: Vec
    eps_lo: Vec
    eps_hi: Vec
    barrier: bool = True
    cap_margin_deg: float | None = None  # cap the barrier where the loop keeps this phase margin (None: uncapped)


@dataclass(frozen=True)
class SensingSpec:
    position_noise: float = 0.0
    differentiator: Differentiation = Differentiation.EXACT
    cutoff_hz: float = 50.0
    levant_lipschitz: float = 50.0


@dataclass(frozen=True)
class ComparisonSpec:
    """The conventional Cartesian controller: tau = J_nom^T (Kp e + Kd e_dot) + G_nom(q)."""

    kp: Vec = (3000.0, 3000.0)
    kd: Vec = (150.0, 150.0)


@dataclass(frozen=True)
class ArmCase:
    """One arm run: plant preset and tool, reference, controller, sensing (region: the mission's world)."""

    preset: str
    reference: CircleSpec
    gains: GainsSpec
    duration: float = 20.0
    q0: Vec = ()
    payload_mass: float = 0.0
    tool: ToolParams = field(default_factory=ToolParams)
    pushes: tuple[TorquePush, ...] = ()
    sensing: SensingSpec = field(default_factory=SensingSpec)
    controller: ArmControllerKind = ArmControllerKind.SPGC
    comparison: ComparisonSpec = field(default_factory=ComparisonSpec)
    rate_hz: float = 1000.0
    substeps: int = 2
    lemma_every: int = 20


@dataclass(frozen=True)
class ArmMissionFile:
    """The arm mission as read: file, verbatim text, name, seed, the 2-D working region and the case."""

    path: str
    text: str
    name: str
    seed: int
    world: World | None
    case: ArmCase


def check_case(case: ArmCase, source: str, line_of=lambda key: None) -> ArmCase:
    """Cross-field checks the type mapper cannot do; raises ArmCaseError naming file, line and key.

    ``line_of(dotted_key)`` gives the line of a key in the file (Mission.key_line).
    """

    def bad(key: str, expected: str, found: str):
        raise ArmCaseError(source, line_of(key), key, expected, found)

    if case.preset not in PRESETS:
        bad("arm.preset", f"one of {sorted(PRESETS)}", repr(case.preset))
    n = len(PRESETS[case.preset].lengths)
    _check_shapes(case, n, bad)
    if len(case.reference.center) != 2 or case.reference.radius <= 0:
        bad("arm.reference", "a 2-D center and a positive radius", str(case.reference))
    for key in ("duration", "rate_hz"):
        if not getattr(case, key) > 0:
            bad(f"arm.{key}", "a positive number", str(getattr(case, key)))
    if case.substeps < 1:
        bad("arm.substeps", "an integer >= 1", str(case.substeps))
    return case


def _check_shapes(case: ArmCase, n: int, bad) -> None:
    """Gains per task axis (2) and per joint (n), the initial joints and the pushes' torques per joint."""
    m = len(case.gains.gbar)
    if m != 2 or any(len(row) != n for row in case.gains.gbar):
        bad("arm.gains.gbar", f"2 rows of {n} (task axes x, y; the {case.preset} arm has {n} joints)",
            str([list(r) for r in case.gains.gbar]))
    for key in ("L1", "L2", "eps_lo", "eps_hi"):
        if len(getattr(case.gains, key)) != 2:
            bad(f"arm.gains.{key}", "2 entries (task axes x, y)", str(list(getattr(case.gains, key))))
    if case.q0 and len(case.q0) != n:
        bad("arm.q0", f"{n} joint angles", str(list(case.q0)))
    for i, push in enumerate(case.pushes):
        if len(push.torque) != n:
            bad(f"arm.pushes[{i}].torque", f"{n} joint torques (N m)", str(list(push.torque)))


def load_arm_case(path: str | Path) -> ArmMissionFile:
    """Read a ``kind: arm`` mission with the mission loader; the ``arm`` node maps onto ArmCase.

    Raises MissionError (file, line, key, expected, found) for bad YAML or types, ArmCaseError for
    cross-field problems (gbar shape against the preset's joints, ...).
    """
    mission = load_mission(path)
    if mission.kind != MissionKind.ARM:
        raise ArmCaseError(str(path), mission.key_line("kind"), "kind", "'arm'", repr(mission.kind.value))
    assert mission.arm is not None  # the loader requires it for kind: arm
    case = check_case(from_node(ArmCase, mission.arm, str(path), "arm"), str(path), mission.key_line)
    return ArmMissionFile(str(path), mission.text, mission.name, int(mission.seed), mission.world, case)
