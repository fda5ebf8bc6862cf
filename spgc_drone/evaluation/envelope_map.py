"""Two-factor maps of where the guarantee ends: the worst max|e| / eps over a grid of two plant factors.

Each cell flies ``per_cell`` flights of the mission's track (the first ``duration`` seconds, from trim, on the
batched in-process plant, through evaluation.envelope.fly_cases) with the two factors set and everything else at
the mission's own plant; what varies between the flights of a cell is drawn from the map's seed and is the same
in every cell (common random numbers): the gust's onset time and heading and the sensor-noise seed. A cell's
value is the worst flight's max_i max|e_i| / eps_i; the boundary is the level 1 of that field.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from spgc_drone.evaluation.envelope import LOST_ERROR, EnvelopeCase, fly_cases, target_for

Progress = Callable[[str], None]


@dataclass(frozen=True)
class Factor:
    name: str  # EnvelopeCase field
    label: str
    values: tuple[float, ...]
    scale: float = 1.0  # shown value = value x scale


GUST = Factor("gust_speed", "step gust (m/s)", tuple(np.linspace(0.0, 18.0, 7)))
MOTOR = Factor("motor_tau", "motor lag (ms)", tuple(np.linspace(0.02, 0.14, 7)), 1e3)
NOISE = Factor("noise_scale", "sensor noise (x the paper's case 6)", (0.0, 1.0, 2.0, 4.0, 8.0, 12.0, 16.0))
RATE = Factor("control_rate_hz", "control rate (Hz)", (100.0, 125.0, 200.0, 250.0, 500.0, 1000.0))
MASS = Factor("mass_scale", "mass (x nominal)", tuple(np.linspace(0.6, 1.6, 7)))

FACTORS = {"gust": GUST, "motor_tau": MOTOR, "noise": NOISE, "control_rate": RATE, "mass": MASS}
FACTOR_PAIRS = (("gust", "motor_tau"), ("noise", "control_rate"), ("mass", "gust"))


@dataclass
class MapResult:
    mission: str
    x: Factor
    y: Factor
    ratio: np.ndarray  # (len(y), len(x)) worst max|e| / eps per cell
    lost: np.ndarray  # (len(y), len(x)) bool: some flight of the cell lost control
    eps: float
    duration: float
    per_cell: int
    seed: int
    preset: str

    def table(self) -> str:
        head = f"{self.y.label} \\ {self.x.label}"
        cols = [f"{v * self.x.scale:.4g}" for v in self.x.values]
        lines = [f"worst max|e| / eps (eps {self.eps * 1e3:g} mm, {self.per_cell} flights per cell of "
                 f"{self.duration:g} s, seed {self.seed}; L = lost control)", head,
                 " " * 10 + "".join(f"{c:>8}" for c in cols)]
        for j, yv in enumerate(self.y.values):
            cells = "".join(f"{'L':>8}" if self.lost[j, i] else f"{self.ratio[j, i]:>8.2f}"
                            for i in range(len(self.x.values)))
            lines.append(f"{yv * self.y.scale:>10.4g}{cells}")
        return "\n".join(lines)


def _grid(x: Factor, y: Factor, grid: int | None) -> tuple[Factor, Factor]:
    def resample(f: Factor) -> Factor:
        if grid is None or f is RATE or f is NOISE or grid == len(f.values):
            return f
        return dataclasses.replace(f, values=tuple(np.linspace(f.values[0], f.values[-1], grid)))

    return resample(x), resample(y)


def run_map(mission, pair: tuple[str, str], grid: int | None = 7, per_cell: int = 4, duration: float = 6.0,
            eps: float | None = None, seed: int = 0, progress: Progress | None = None) -> MapResult:
    """Fly the map of factors ``pair`` (names in FACTORS) for ``mission`` at its eps (or ``eps``)."""
    say = progress or (lambda _text: None)
    x, y = _grid(FACTORS[pair[0]], FACTORS[pair[1]], grid)
    bound = float(eps) if eps is not None else float(np.min(mission.eps_hi))
    target = target_for(mission, bound, duration)
    rng = np.random.default_rng([seed, 11])
    t_lo, t_hi = min(1.0, 0.2 * target.duration), max(0.8 * target.duration, min(1.0, 0.2 * target.duration))
    # EnvelopeCase fields of mixed types (float, int, str), some named at run time (the factors)
    draws: list[dict[str, Any]] = [
        dict(gust_t=float(rng.uniform(t_lo, t_hi)), gust_heading=float(rng.uniform(0, 2 * math.pi)),
             sensor_seed=int(rng.integers(0, 2**31 - 1))) for _ in range(per_cell)]
    plant = mission.sim.disturbances
    base: dict[str, Any] = dict(mass_scale=plant.mass_scale,
                                motor_tau=plant.motor_tau or mission.sim.vehicle.motor_tau,
                                control_rate_hz=float(mission.sim.rate_hz), gust_shape="step")
    cases, where = [], []
    for j, yv in enumerate(y.values):
        for i, xv in enumerate(x.values):
            for d in draws:
                cases.append(EnvelopeCase(**{**base, **d, x.name: float(xv), y.name: float(yv)}))
                where.append((j, i))
    say(f"map {x.name} x {y.name} of {mission.name}: {len(x.values)} x {len(y.values)} cells, {per_cell} flights "
        f"each ({len(cases)} flights of {target.duration:g} s), eps {bound * 1e3:g} mm, seed {seed}")
    flown = fly_cases(target, cases)
    ratio = np.zeros((len(y.values), len(x.values)))
    lost = np.zeros_like(ratio, bool)
    for (j, i), f in zip(where, flown, strict=True):
        ratio[j, i] = max(ratio[j, i], f.score(target.eps))
        lost[j, i] |= f.lost or bool(np.any(f.max_abs_e >= LOST_ERROR))
    preset = getattr(mission.controller, "preset", "?")
    return MapResult(mission.name, x, y, ratio, lost, bound, target.duration, per_cell, seed, preset)


def draw_map(result: MapResult, path: str) -> None:
    """Heat map of the worst max|e| / eps with the boundary (ratio 1) drawn; lost-control cells black."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    r = result
    xs = np.array(r.x.values) * r.x.scale
    ys = np.array(r.y.values) * r.y.scale
    shown = np.where(r.lost, np.nan, r.ratio)
    top = 3.0  # the colours saturate at 3 x eps; the numbers in the cells are the values
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    xi, yi = np.arange(len(xs)), np.arange(len(ys))
    cmap = plt.get_cmap("RdYlGn_r").with_extremes(bad="black")
    im = ax.imshow(shown, origin="lower", cmap=cmap, norm=TwoSlopeNorm(vmin=0.0, vcenter=1.0, vmax=top),
                   aspect="auto")
    for j in yi:
        for i in xi:
            text = "lost" if r.lost[j, i] else f"{r.ratio[j, i]:.2f}"
            ax.text(float(i), float(j), text, ha="center", va="center", fontsize=7,
                    color="white" if r.lost[j, i] or r.ratio[j, i] > 2.5 else "black")
    broken = r.lost | (r.ratio >= 1.0)
    for (j, i), b in np.ndenumerate(broken):  # the boundary: every cell edge between a kept and a broken cell
        if i + 1 < broken.shape[1] and broken[j, i + 1] != b:
            ax.plot([i + 0.5, i + 0.5], [j - 0.5, j + 0.5], color="blue", linewidth=2.5)
        if j + 1 < broken.shape[0] and broken[j + 1, i] != b:
            ax.plot([i - 0.5, i + 0.5], [j + 0.5, j + 0.5], color="blue", linewidth=2.5)
    ax.set_xticks(xi, [f"{v:g}" for v in np.round(xs, 3)])
    ax.set_yticks(yi, [f"{v:g}" for v in np.round(ys, 3)])
    ax.set_xlabel(r.x.label)
    ax.set_ylabel(r.y.label)
    ax.set_title(f"{r.mission} ({r.preset}): worst max|e| / eps, eps = {r.eps * 1e3:g} mm\n"
                 f"{r.per_cell} flights per cell, {r.duration:g} s of the track, seed {r.seed}; "
                 "blue: the boundary (max|e| = eps)",
                 fontsize=9)
    fig.colorbar(im, ax=ax, extend="max", label="worst max|e| / eps (1 = the bound)")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
