"""Parameters of the simulated planar arms (true plant) and the named presets.

The controller never reads these: it sees only the tool-tip position, velocity, acceleration and the torques
it applied. Frozen dataclasses so an arm mission can be validated against their fields.

Presets (``PRESETS``, swappable by name in a mission):

- ``vertical_2dof_115``: the Section V-A arm. The paper's parameters come from its ref. [10], which we do not
  have. With 1 m + 1 m links every task circle lies 0.11-0.21 m beyond the tool tip's reach (the arm
  stretches into its singularity whatever the gains; tests/test_arm_cases.py shows it), and with
  q(0) = 0 the initial-error condition |e1(0)| < 0.3 caps l1 + l2 at about 2.43 m (Task 1). Links of 1.15 m
  satisfy both for all four tasks with at least 0.08 m of reach to spare, so this is the default.
  Point masses of 1 kg at the link ends, viscous friction 0.05 N m s/rad, gravity 9.81 along -y.
- ``vertical_2dof_1m``: the same arm with 1 m links, kept to show the reach failure.
- ``horizontal_3dof``: the Section VI arm in the horizontal plane (no gravity). Links 0.35 / 0.35 / 0.30 m,
  uniform rods of 1.0 / 0.8 / 0.5 kg, friction 0.05. Its tip reaches (0.88, 0) from the bent,
  non-singular pose q = (-0.594, 1.188, -0.594) (cond J about 6.7, 0.12 m of reach left); a 0.88 m arm at
  q = 0 would be fully stretched and the welding circle would return to that singular pose every lap.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

Vec = tuple[float, ...]


@dataclass(frozen=True)
class ArmParams:
    """A planar serial arm with revolute joints: link i has length, mass, centre-of-mass distance, inertia.

    ``com`` is the distance of each link's centre of mass from its proximal joint and ``inertia`` its moment
    of inertia about that centre (kg m^2). ``gravity`` acts along -y of the arm plane (0 for a horizontal
    arm). ``payload_mass`` is a point mass at the flange (end of the last link).
    """

    lengths: Vec
    masses: Vec
    com: Vec
    inertia: Vec
    friction: Vec
    gravity: float = 9.81
    payload_mass: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.lengths)
        for name in ("masses", "com", "inertia", "friction"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"ArmParams.{name} has {len(getattr(self, name))} entries, expected {n}")
        if n < 1 or any(v <= 0 for v in self.lengths):
            raise ValueError(f"ArmParams.lengths must be positive, got {self.lengths}")
        if any(v < 0 for v in self.masses) or self.payload_mass < 0:
            raise ValueError("ArmParams masses must be non-negative")

    @property
    def n(self) -> int:
        return len(self.lengths)


@dataclass(frozen=True)
class ToolParams:
    """A massless tool rigidly held at the flange: length and grasp angle drift linearly (Section V-A)."""

    length0: float = 0.0
    angle0: float = 0.0
    length_rate: float = 0.0
    angle_rate: float = 0.0

    def length(self, t: float) -> float:
        return max(self.length0 + self.length_rate * t, 0.0)

    def length_dot(self, t: float) -> float:
        return self.length_rate if self.length0 + self.length_rate * t > 0.0 else 0.0

    def angle(self, t: float) -> float:
        return self.angle0 + self.angle_rate * t


@dataclass(frozen=True)
class TorquePush:
    """An external joint torque tau_d (N m per joint) applied over [t_start, t_start + duration)."""

    t_start: float = 10.0
    duration: float = 0.3
    torque: Vec = ()


@dataclass(frozen=True)
class ArmPlantConfig:
    """Everything the arm simulator needs: arm, tool, initial joints, pushes, tip noise, rate and seed."""

    arm: ArmParams
    tool: ToolParams = field(default_factory=ToolParams)
    q0: Vec = ()
    pushes: tuple[TorquePush, ...] = ()
    position_noise: float = 0.0
    rate_hz: float = 1000.0
    substeps: int = 2
    seed: int = 0


def _point_mass_arm(lengths: Vec, masses: Vec, friction: float, gravity: float) -> ArmParams:
    n = len(lengths)
    return ArmParams(lengths=lengths, masses=masses, com=lengths, inertia=(0.0,) * n,
                     friction=(friction,) * n, gravity=gravity)


def _rod_arm(lengths: Vec, masses: Vec, friction: float, gravity: float) -> ArmParams:
    return ArmParams(lengths=lengths, masses=masses, com=tuple(v / 2 for v in lengths),
                     inertia=tuple(m * v * v / 12.0 for m, v in zip(masses, lengths, strict=True)),
                     friction=(friction,) * len(lengths), gravity=gravity)


PRESETS: dict[str, ArmParams] = {
    "vertical_2dof_115": _point_mass_arm((1.15, 1.15), (1.0, 1.0), 0.05, 9.81),
    "vertical_2dof_1m": _point_mass_arm((1.0, 1.0), (1.0, 1.0), 0.05, 9.81),
    "vertical_2dof_115_rods": _rod_arm((1.15, 1.15), (1.0, 1.0), 0.05, 9.81),
    "horizontal_3dof": _rod_arm((0.35, 0.35, 0.30), (1.0, 0.8, 0.5), 0.05, 0.0),
}

# The bent start of the 3-DoF preset: tip at (0.88, 0), away from the stretched singularity.
HORIZONTAL_3DOF_Q0: Vec = (-0.594, 1.188, -0.594)


def preset(name: str, payload_mass: float = 0.0) -> ArmParams:
    """The named preset, with an optional payload point mass at the flange."""
    if name not in PRESETS:
        raise KeyError(f"unknown arm preset {name!r}; expected one of {sorted(PRESETS)}")
    return replace(PRESETS[name], payload_mass=payload_mass)
