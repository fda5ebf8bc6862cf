"""The mission's ``envelope`` section: the disturbances and plant changes the vehicle must be ready for.

Every range is ``[lo, hi]`` (a scalar fixes the value); ``control_rate_hz`` is a list of rates. ``spgc envelope``
searches the envelope for the worst case and ``eps: auto`` takes the bound from that search
(spgc_drone.evaluation.envelope). Directions are free: the steady wind and the gust take any horizontal heading,
the gust also an elevation within ``elevation_deg``. Reference: missions/README.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import yaml

from sim.physics.wind import GustShape
from spgc_drone.mission.nodes import child, fail, from_node

Range = tuple[float, float]


@dataclass(frozen=True)
class WindRange:
    speed: Range = (0.0, 0.0)  # steady wind, m/s


@dataclass(frozen=True)
class GustRange:
    """One discrete gust on top of the steady wind: magnitude (m/s), rise rate (m/s^2), shapes, elevation."""

    speed: Range = (0.0, 0.0)
    rate: Range = (4.0, 4.0)  # peak rate of change of the gust; a step ignores it (it is instantaneous)
    shapes: tuple[str, ...] = ("one_minus_cos",)
    elevation_deg: Range = (0.0, 0.0)


@dataclass(frozen=True)
class SearchSettings:
    """How the worst case is searched and how the bound is set from it.

    budget: flights per method (the optimiser and the random sampling each get it); duration: seconds of the
    track flown per case (None: the whole track); margin: eps = (1 + margin) x the worst max|e| found;
    eps_start: the bound the first round plans and flies with; rounds: 2 re-flies the closest cases on the
    plan and controller of the bound found (and keeps the larger error).
    """

    method: str = "de"
    budget: int = 128
    seed: int = 0
    margin: float = 0.25
    eps_floor: float = 0.005
    eps_start: float = 0.05
    duration: float | None = None
    rounds: int = 2


@dataclass(frozen=True)
class Envelope:
    wind: WindRange = field(default_factory=WindRange)
    gust: GustRange = field(default_factory=GustRange)
    mass_scale: Range = (1.0, 1.0)
    payload: Range = (0.0, 0.0)  # kg, attached at a searched time
    motor_tau: Range = (0.03, 0.03)  # s, first-order motor lag
    noise_scale: Range = (0.0, 0.0)  # x the paper's case-6 sensor noise (spgc_drone.cases.PAPER_NOISE)
    control_rate_hz: tuple[float, ...] = (1000.0,)
    search: SearchSettings = field(default_factory=SearchSettings)


METHODS = ("de", "random")
SHAPES = tuple(s.value for s in GustShape)

_RANGES = (  # dotted key, getter, lowest allowed, highest allowed, what
    ("wind.speed", lambda e: e.wind.speed, 0.0, 30.0, "m/s"),
    ("gust.speed", lambda e: e.gust.speed, 0.0, 30.0, "m/s"),
    ("gust.rate", lambda e: e.gust.rate, 1e-3, 1e4, "m/s^2"),
    ("gust.elevation_deg", lambda e: e.gust.elevation_deg, -90.0, 90.0, "deg"),
    ("mass_scale", lambda e: e.mass_scale, 0.2, 5.0, "x the vehicle's mass"),
    ("payload", lambda e: e.payload, 0.0, 10.0, "kg"),
    ("motor_tau", lambda e: e.motor_tau, 1e-3, 1.0, "s"),
    ("noise_scale", lambda e: e.noise_scale, 0.0, 100.0, "x the paper's noise"),
)


def parse_envelope(node: yaml.Node, src: str, physics_rate_hz: float) -> Envelope:
    """The ``envelope`` node -> Envelope; MissionError (file, line, key) on anything out of range."""
    if not isinstance(node, yaml.MappingNode):
        fail(src, node, "envelope", "a mapping (wind, gust, mass_scale, payload, motor_tau, noise_scale, "
             "control_rate_hz, search)")
    env = from_node(Envelope, node, src, "envelope")
    for key, get, low, high, unit in _RANGES:
        lo, hi = get(env)
        where = child(node, *key.split("."))
        if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo <= hi <= high):
            fail(src, where, f"envelope.{key}", f"a range [lo, hi] with {low:g} <= lo <= hi <= {high:g} ({unit})",
                 f"[{lo:g}, {hi:g}]")
    for i, shape in enumerate(env.gust.shapes):
        if shape not in SHAPES:
            fail(src, child(node, "gust", "shapes"), f"envelope.gust.shapes[{i}]", " or ".join(SHAPES), repr(shape))
    if not env.gust.shapes:
        fail(src, child(node, "gust", "shapes"), "envelope.gust.shapes", "at least one shape")
    if not env.control_rate_hz:
        fail(src, child(node, "control_rate_hz"), "envelope.control_rate_hz", "at least one rate (Hz)")
    for rate in env.control_rate_hz:
        hold = physics_rate_hz / rate if rate > 0 else 0.0
        if not (rate > 0 and hold >= 1 and abs(hold - round(hold)) < 1e-9):
            fail(src, child(node, "control_rate_hz"), "envelope.control_rate_hz",
                 f"rates that divide sim.rate_hz = {physics_rate_hz:g} Hz", f"{rate:g} Hz")
    _check_search(env.search, child(node, "search"), src)
    return env


def _check_search(s: SearchSettings, node: yaml.Node | None, src: str) -> None:
    checks = (
        ("method", s.method in METHODS, " or ".join(METHODS), repr(s.method)),
        ("budget", 4 <= s.budget <= 100_000, "a number of flights from 4 to 100000", str(s.budget)),
        ("margin", 0.0 <= s.margin <= 10.0, "a fraction from 0 to 10 (eps = (1 + margin) x worst)", str(s.margin)),
        ("eps_floor", 0.0 < s.eps_floor <= 1.0, "a bound in (0, 1] m", str(s.eps_floor)),
        ("eps_start", 0.0 < s.eps_start <= 1.0, "a bound in (0, 1] m", str(s.eps_start)),
        ("duration", s.duration is None or 0.2 <= s.duration <= 3600.0, "null (the whole track) or 0.2-3600 s",
         str(s.duration)),
        ("rounds", s.rounds in (1, 2), "1 or 2", str(s.rounds)),
    )
    for key, ok, expected, found in checks:
        if not ok:
            fail(src, child(node, key) if node is not None else None, f"envelope.search.{key}", expected, found)
