"""``spgc campaign report DIR``: per-controller table and plots of a campaign's rows (where each one breaks)."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from spgc_drone.evaluation.campaign import ROWS, CaseRow, read_rows


def controller_table(rows: list[CaseRow]) -> str:
    """Per controller: cases flown, bound violations (cases with max |e| >= eps), collisions, losses of
    control, worst and median max |e| (worst axis), median RMS |e|; and how many worlds the planner refused."""
    names = list(dict.fromkeys(r.controller for r in rows))
    header = (f"{'controller':<16} {'flown':>6} {'violations':>10} {'collisions':>10} {'lost':>5} "
              f"{'worst max|e| mm':>15} {'median max|e| mm':>16} {'median rms mm':>13}")
    lines = [header, "-" * len(header)]
    for n in names:
        mine = [r for r in rows if r.controller == n and r.status == "flown"]
        if not mine:
            lines.append(f"{n:<16} {0:>6}")
            continue
        mx = np.array([r.max_e for r in mine]) * 1e3
        rms = np.array([r.rms_e for r in mine]) * 1e3
        lines.append(f"{n:<16} {len(mine):>6} {sum(not r.inside for r in mine):>10} "
                     f"{sum(r.collided for r in mine):>10} {sum(r.diverged for r in mine):>5} "
                     f"{np.nanmax(mx):>15.1f} {np.nanmedian(mx):>16.1f} {np.nanmedian(rms):>13.1f}")
    refused = {r.scenario for r in rows if r.status == "refused"}
    errors = [r for r in rows if r.status == "error"]
    scen = {r.scenario for r in rows}
    flown = {r.scenario for r in rows if r.status == "flown"}
    lines.append(f"scenarios {len(scen)}: {len(flown)} certified worlds flown, {len(refused)} refused by the "
                 f"planner (not flown); {len(errors)} cases crashed in code")
    for r in errors[:5]:
        lines.append(f"  error {r.case_id}: {r.message}")
    return "\n".join(lines)


_UNITS = {"eps": " m", "payload_mass": " kg", "motor_tau": " s", "wind_speed": " m/s", "gust_speed": " m/s",
          "control_rate_hz": " Hz", "mass_scale": " x nominal", "motor_efficiency": " x nominal",
          "noise_scale": " x paper case 6"}


def varied_factors(rows: list[CaseRow]) -> tuple[list[str], dict[str, float]]:
    """The factors (eps and the uncertainty keys) that take more than one value over the flown cases, and the
    value of each factor held fixed."""
    from spgc_drone.evaluation.sweep import FACTORS

    flown = [r for r in rows if r.status == "flown"]
    varied, fixed = [], {}
    for f in FACTORS:
        vals = {getattr(r, f) for r in flown}
        if len(vals) > 1:
            varied.append(f)
        elif vals:
            fixed[f] = vals.pop()
    return varied, fixed


def _factor_rows(rows: list[CaseRow], factor: str, varied: list[str]) -> tuple[list[CaseRow], bool]:
    """The flown rows to plot a factor from: those with every other varied factor at its nominal value (a
    one-factor sweep) if that leaves two or more values of the factor, else all (the marginal of a random
    campaign); and whether the others were held at nominal."""
    from spgc_drone.evaluation.sweep import _nominal

    flown = [r for r in rows if r.status == "flown"]
    nominal = _nominal(flown)
    others = [f for f in varied if f != factor]
    held = [r for r in flown if all(getattr(r, f) == nominal[f] for f in others)]
    if others and len({getattr(r, factor) for r in held}) >= 2:
        return held, True
    return flown, not others


def _rate_plot(ax, rows: list[CaseRow], attr: str, label: str) -> None:
    names = list(dict.fromkeys(r.controller for r in rows))
    vals = np.array([getattr(r, attr) for r in rows if r.status == "flown"])
    if vals.size == 0:
        return
    uniq = np.unique(vals)
    edges = uniq if len(uniq) <= 8 else np.quantile(vals, np.linspace(0, 1, 7))
    for i, n in enumerate(names):
        mine = [r for r in rows if r.controller == n and r.status == "flown"]
        if not mine:
            continue
        x = np.array([getattr(r, attr) for r in mine])
        bad = np.array([not r.inside for r in mine], float)
        if len(uniq) <= 8:
            centres, rates = uniq, [bad[x == u].mean() if np.any(x == u) else math.nan for u in uniq]
        else:
            idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
            centres = 0.5 * (edges[:-1] + edges[1:])
            rates = [bad[idx == i].mean() if np.any(idx == i) else math.nan for i in range(len(edges) - 1)]
        # later controllers drawn thinner on top, so equal rates still show every controller
        ax.plot(centres, rates, "o-", ms=max(10.0 - 2.5 * i, 3.0), lw=max(3.0 - 0.8 * i, 0.8), label=n)
    ax.set_xlabel(label)
    ax.set_ylabel("violation rate (share of cases)")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)


def rates_figure(rows: list[CaseRow]):
    """Violation rate against each factor the campaign varied, per controller; the fixed ones in the caption."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from spgc_drone.evaluation.sweep import LABELS

    varied, fixed = varied_factors(rows)
    n = max(len(varied), 1)
    cols = min(n, 3)
    fig, axes = plt.subplots((n + cols - 1) // cols, cols, figsize=(4.4 * cols, 3.6 * ((n + cols - 1) // cols)),
                             sharey=True, squeeze=False)
    flat = list(axes.ravel())
    for ax, f in zip(flat, varied, strict=False):
        sub, held = _factor_rows(rows, f, varied)
        how = "others at nominal" if held else "others varied too (marginal)"
        _rate_plot(ax, sub, f, f"{LABELS.get(f, f)}\n[{how}]")
    for ax in flat[len(varied):]:
        if not varied:
            ax.text(0.5, 0.5, "no factor was varied in this campaign", ha="center", va="center",
                    transform=ax.transAxes)
        ax.set_axis_off()
    if varied and flat[0].lines:
        flat[0].legend(fontsize=8)
    fixed_text = textwrap.fill(", ".join(f"{f} = {v:g}{_UNITS.get(f, '')}" for f, v in fixed.items()), 110)
    fig.suptitle("share of cases that broke |e| < eps, per factor varied"
                 + (f"\nheld fixed: {fixed_text}" if fixed_text else ""), fontsize=10)
    fig.tight_layout()
    return fig


def plots(rows: list[CaseRow], out: Path) -> list[Path]:
    """PNG files in ``out``: max |e| distribution per controller; violation rate against each factor the
    campaign varied (the fixed ones are named in the caption)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    names = list(dict.fromkeys(r.controller for r in rows))
    paths = []
    fig, ax = plt.subplots(figsize=(7, 4))
    data = [np.array([r.max_e for r in rows if r.controller == n and r.status == "flown"]) * 1e3 for n in names]
    keep = [(n, d) for n, d in zip(names, data, strict=True) if d.size]
    if keep:
        ax.boxplot([d for _, d in keep], tick_labels=[n for n, _ in keep], whis=(0, 100))
        eps = sorted({r.eps for r in rows if r.status == "flown"})
        if eps:
            what = "eps" if len(eps) == 1 else "smallest eps flown"
            ax.axhline(eps[0] * 1e3, color="r", ls="--", label=f"{what} = {eps[0] * 1e3:g} mm")
            ax.legend()
        ax.set_yscale("log")
    ax.set_xlabel("controller")
    ax.set_ylabel("max |e| over the run, worst axis (mm)")
    ax.set_title("tracking error distribution per controller")
    fig.tight_layout()
    paths.append(out / "error_distribution.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig = rates_figure(rows)
    paths.append(out / "violation_rates.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def report(folder, with_plots: bool = True) -> str:
    """The text report of a results folder (and its PNGs in ``folder``/report when ``with_plots``)."""
    from spgc_drone.evaluation.sweep import boundary_table

    folder = Path(folder)
    rows = read_rows(folder / ROWS)
    parts = [f"campaign results {folder} ({len(rows)} cases)", controller_table(rows)]
    if any(r.controller == "spgc" for r in rows):
        bt = boundary_table(rows, "spgc")
        if not bt.startswith("no one-factor"):
            parts.append(bt)
    if with_plots and rows:
        paths = plots(rows, folder / "report")
        parts.append("plots: " + ", ".join(str(p) for p in paths))
    return "\n\n".join(parts)
