"""``spgc campaign report DIR``: per-controller table and plots of a campaign's rows (where each one breaks)."""

from __future__ import annotations

import math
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
    lines.append(f"scenarios {len(scen)}: {len(scen) - len(refused)} certified worlds flown, {len(refused)} refused "
                 f"by the planner (not flown); {len(errors)} cases crashed in code")
    for r in errors[:5]:
        lines.append(f"  error {r.case_id}: {r.message}")
    return "\n".join(lines)


def _rate_plot(ax, rows: list[CaseRow], attr: str, label: str) -> None:
    names = list(dict.fromkeys(r.controller for r in rows))
    vals = np.array([getattr(r, attr) for r in rows if r.status == "flown"])
    if vals.size == 0:
        return
    uniq = np.unique(vals)
    edges = uniq if len(uniq) <= 8 else np.quantile(vals, np.linspace(0, 1, 7))
    for n in names:
        mine = [r for r in rows if r.controller == n and r.status == "flown"]
        x = np.array([getattr(r, attr) for r in mine])
        bad = np.array([not r.inside for r in mine], float)
        if len(uniq) <= 8:
            centres, rates = uniq, [bad[x == u].mean() if np.any(x == u) else math.nan for u in uniq]
        else:
            idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
            centres = 0.5 * (edges[:-1] + edges[1:])
            rates = [bad[idx == i].mean() if np.any(idx == i) else math.nan for i in range(len(edges) - 1)]
        ax.plot(centres, rates, "o-", label=n)
    ax.set_xlabel(label)
    ax.set_ylabel("violation rate")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)


def plots(rows: list[CaseRow], out: Path) -> list[Path]:
    """PNG files in ``out``: max |e| distribution per controller, violation rate against gust, noise, rate."""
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
        eps = [r.eps for r in rows if r.status == "flown"]
        if eps:
            ax.axhline(min(eps) * 1e3, color="r", ls="--", label=f"eps = {min(eps) * 1e3:g} mm")
            ax.legend()
        ax.set_yscale("log")
    ax.set_ylabel("max |e| over the run, worst axis (mm)")
    ax.set_title("tracking error distribution per controller")
    fig.tight_layout()
    paths.append(out / "error_distribution.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    for ax, (attr, label) in zip(axes, (("gust_speed", "gust (m/s)"), ("noise_scale", "noise (x paper case 6)"),
                                        ("control_rate_hz", "control rate (Hz)")), strict=True):
        _rate_plot(ax, rows, attr, label)
    axes[0].legend()
    fig.suptitle("share of cases that broke |e| < eps")
    fig.tight_layout()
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
