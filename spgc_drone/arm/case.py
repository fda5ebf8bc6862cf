"""An arm case: what a ``kind: arm`` mission's ``arm`` node holds, as typed frozen dataclasses.

The mission loader keeps the raw ``arm`` node and its generic ``from_node`` maps it onto ``ArmCase`` (type
checks, unknown keys, line numbers). Until that loader is importable, ``load_arm_case`` falls back to a
plain YAML read with the small mapper below, which gives the same errors without line numbers.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from sim.arm.params import PRESETS, ToolParams, TorquePush

Vec = tuple[float, ...]


class ArmCaseError(ValueError):
    """A bad arm mission: the message names the file, the key, what was expected and what was found."""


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


@dataclass(frozen=True)
class SensingSpec:
    position_noise: float = 0.0
    differentiator: Differentiation = Differentiation.EXACT
    cutoff_hz: float = 50.0
    levant_lipschitz: float = 50.0


@dataclass(frozen=True)
class Disc:
    center: Vec
    radius: float


@dataclass(frozen=True)
class RegionSpec:
    """The restricted working region in the arm plane: a box the tip must stay in, minus discs and boxes."""

    lo: Vec
    hi: Vec
    discs: tuple[Disc, ...] = ()


@dataclass(frozen=True)
class ComparisonSpec:
    """The conventional Cartesian controller: tau = J_nom^T (Kp e + Kd e_dot) + G_nom(q)."""

    kp: Vec = (3000.0, 3000.0)
    kd: Vec = (150.0, 150.0)


@dataclass(frozen=True)
class ArmCase:
    """One arm run: plant preset and tool, reference, controller and sensing, working region."""

    preset: str
    reference: CircleSpec
    gains: GainsSpec
    region: RegionSpec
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
    """The arm mission as read: file, verbatim text, name, seed and the case."""

    path: str
    text: str
    name: str
    seed: int
    case: ArmCase


def check_case(case: ArmCase, source: str) -> ArmCase:
    """Cross-field checks the type mapper cannot do; raises ArmCaseError naming the key."""
    if case.preset not in PRESETS:
        raise ArmCaseError(f"{source}: arm.preset: expected one of {sorted(PRESETS)}, found {case.preset!r}")
    n = len(PRESETS[case.preset].lengths)
    m = len(case.gains.gbar)
    if any(len(row) != n for row in case.gains.gbar):
        raise ArmCaseError(f"{source}: arm.gains.gbar: expected {m} rows of {n} (the arm has {n} joints)")
    if case.q0 and len(case.q0) != n:
        raise ArmCaseError(f"{source}: arm.q0: expected {n} joint angles, found {len(case.q0)}")
    for push in case.pushes:
        if len(push.torque) != n:
            raise ArmCaseError(f"{source}: arm.pushes.torque: expected {n} joint torques, found {push.torque}")
    if len(case.reference.center) != 2 or case.reference.radius <= 0:
        raise ArmCaseError(f"{source}: arm.reference: expected a 2-D center and a positive radius")
    if not (case.duration > 0 and case.rate_hz > 0 and case.substeps >= 1):
        raise ArmCaseError(f"{source}: arm.duration, rate_hz, substeps must be positive")
    return case


def _convert(tp, value, where: str):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ArmCaseError(f"{where}: expected a mapping for {tp.__name__}, found {value!r}")
        hints = typing.get_type_hints(tp)
        names = {f.name for f in dataclasses.fields(tp)}
        unknown = set(value) - names
        if unknown:
            raise ArmCaseError(f"{where}: unknown key(s) {sorted(unknown)}; expected some of {sorted(names)}")
        kwargs = {k: _convert(hints[k], v, f"{where}.{k}") for k, v in value.items()}
        try:
            return tp(**kwargs)
        except (TypeError, ValueError) as exc:
            raise ArmCaseError(f"{where}: {exc}") from exc
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(value)
        except ValueError:
            raise ArmCaseError(f"{where}: expected one of {[e.value for e in tp]}, found {value!r}") from None
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise ArmCaseError(f"{where}: expected a list, found {value!r}")
        inner = args[0]
        return tuple(_convert(inner, v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin in (typing.Union, types.UnionType):
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ArmCaseError(f"{where}: expected a number, found {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ArmCaseError(f"{where}: expected an integer, found {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ArmCaseError(f"{where}: expected true or false, found {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ArmCaseError(f"{where}: expected a string, found {value!r}")
        return value
    return value


def case_from_dict(data: dict, source: str) -> ArmCase:
    """Map a plain dict (the ``arm`` node) onto ArmCase with type and unknown-key checks."""
    return check_case(_convert(ArmCase, data, f"{source}: arm"), source)


def load_arm_case(path: str | Path) -> ArmMissionFile:
    """Read a ``kind: arm`` mission: through the mission loader when it is available, else plain YAML."""
    path = Path(path)
    text = path.read_text()
    try:
        from spgc_drone.mission import from_node, load_mission
    except ImportError:
        from_node = load_mission = None
    if load_mission is not None:
        mission = load_mission(path)
        if mission.kind != "arm":
            raise ArmCaseError(f"{path}: kind: expected 'arm', found {mission.kind!r}")
        case = check_case(from_node(ArmCase, mission.arm, str(path)), str(path))
        return ArmMissionFile(str(path), text, mission.name, int(mission.seed), case)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ArmCaseError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("kind") != "arm" or "arm" not in doc:
        raise ArmCaseError(f"{path}: expected a mapping with kind: arm and an arm: section")
    case = case_from_dict(doc["arm"], str(path))
    return ArmMissionFile(str(path), text, str(doc.get("name", path.stem)), int(doc.get("seed", 0)), case)
