"""Where SP-PGC's guarantee ends: from a one-factor-at-a-time campaign (``sampling: sweep``), per factor, the
values at which every flown case kept |e| < eps, and the first value at which one did not.

The paper proves the bound under its assumptions (a fast enough loop, bounded change of the unknown
dynamics between samples, Lemma 1's |I - gbar^+ g| < 1) and leaves sensor noise open (its Section VII);
this table says, for this vehicle and planner, where those assumptions stop holding in practice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from spgc_drone.evaluation.campaign import CaseRow
from spgc_drone.evaluation.spec import UNCERTAINTY_KEYS

FACTORS = ("eps", *UNCERTAINTY_KEYS)
LABELS = {
    "eps": "bound eps (m)",
    "mass_scale": "mass scale (thrust/weight = 2.17 / scale)",
    "payload_mass": "payload (kg)",
    "motor_tau": "motor lag tau (s, assumed 0.03)",
    "motor_efficiency": "motor efficiency (thrust/weight = 2.17 x eff.)",
    "wind_speed": "steady wind (m/s)",
    "gust_speed": "gust on top (m/s)",
    "noise_scale": "sensor noise (x paper's case 6)",
    "control_rate_hz": "control rate (Hz, zero-order hold)",
}


@dataclass(frozen=True)
class FactorPoint:
    factor: str
    value: float
    cases: int
    kept: int
    worst_max_e: float
    collisions: int


def _nominal(rows: list[CaseRow]) -> dict[str, float]:
    """The most common value of each factor: the sweep's nominal point (shared by all but one factor)."""
    out = {}
    for f in FACTORS:
        counts: dict[float, int] = {}
        for r in rows:
            counts[getattr(r, f)] = counts.get(getattr(r, f), 0) + 1
        out[f] = max(counts, key=lambda v: (counts[v], -v)) if counts else math.nan
    return out


def factor_points(rows: list[CaseRow], controller: str = "spgc") -> list[FactorPoint]:
    """Per factor and value (others at nominal): cases flown, cases that kept the bound, worst max |e|."""
    rows = [r for r in rows if r.controller == controller and r.status == "flown"]
    nom = _nominal(rows)
    points = []
    for f in FACTORS:
        others = [g for g in FACTORS if g != f]
        mine = [r for r in rows if all(getattr(r, g) == nom[g] for g in others)]
        values = sorted({getattr(r, f) for r in mine})
        if len(values) < 2:
            continue
        for v in values:
            sel = [r for r in mine if getattr(r, f) == v]
            points.append(FactorPoint(f, v, len(sel), sum(r.inside for r in sel),
                                      max((r.max_e for r in sel), default=math.nan),
                                      sum(r.collided for r in sel)))
    return points


def boundary_table(rows: list[CaseRow], controller: str = "spgc") -> str:
    """Plain text: per factor, each value with kept/cases, and the verdict of where |e| < eps holds."""
    points = factor_points(rows, controller)
    if not points:
        return f"no one-factor sweep in these rows for {controller!r} (use sampling: sweep)"
    lines = [f"where {controller} keeps |e| < eps (true error, every case of the value must keep it)",
             f"{'factor':<46} {'value':>9} {'kept':>9} {'worst max|e| mm':>16} {'collisions':>10}"]
    for f in FACTORS:
        pts = [p for p in points if p.factor == f]
        if not pts:
            continue
        for p in pts:
            lines.append(f"{LABELS[f]:<46} {p.value:>9.4g} {p.kept:>4}/{p.cases:<4} {p.worst_max_e * 1e3:>16.1f} "
                         f"{p.collisions:>10}")
        lines.append(f"  -> {verdict(pts)}")
    return "\n".join(lines)


def verdict(pts: list[FactorPoint]) -> str:
    """Holds over which values, breaks at which (values in sweep order, nominal included)."""
    held = [p.value for p in pts if p.kept == p.cases]
    broke = [p.value for p in pts if p.kept < p.cases]
    if not broke:
        return f"held at every value tried ({min(held):g} .. {max(held):g}); the boundary lies beyond"
    if not held:
        return f"broken at every value tried ({', '.join(f'{v:g}' for v in broke)})"
    return (f"held at {', '.join(f'{v:g}' for v in held)}; broken at {', '.join(f'{v:g}' for v in broke)}")
