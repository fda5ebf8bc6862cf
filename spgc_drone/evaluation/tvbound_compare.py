"""The time-varying bound against a constant eps: one mission flown in-process with each, and what changes.

``python -m spgc_drone.evaluation.tvbound_compare MISSION --preset paper`` flies the mission three ways, each
a whole `spgc fly --inprocess` flight (plan, climb, track, hold, descent, report):

    eps            the mission's eps, constant (the plan's own eps: what the corridor is planned for)
    eps = min k    constant at min over t of k(t) on the track (the paper's choice), re-planned at that eps
    bound corridor the mission's eps as the floor, eps(t) from the corridor (spgc_drone.planning.tvbound)

and prints per flight, over the phases with a reference (take-off to landing) and over the track alone: the
verdict, max |e| and max over samples and axes of |e| / the bound in force (truth), the tightest margin; and the
smoothness of the commands over the track: RMS and max of
the thrust vector's rate |du/dt| (N/s) and RMS of the body rate |omega| (rad/s). ``--eps E`` also plans the
mission at a constant eps E (e.g. the bound the wide part could use) to show whether it is refused.
"""

from __future__ import annotations

import argparse
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spgc_drone.companion.run import FlyRequest, fly_mission
from spgc_drone.log.evidence import tracking_window
from spgc_drone.log.reader import open_log
from spgc_drone.mission.loader import mission_from_text
from spgc_drone.planning import PlanError, plan_mission


@dataclass(frozen=True)
class FlightFigures:
    """What one flight shows (see the module doc)."""

    label: str
    verdict: str
    max_ratio: float
    min_margin: float
    du_rms: float
    du_max: float
    omega_rms: float
    max_e: float
    track_ratio: float
    track_margin: float
    track_max_e: float

    def row(self) -> str:
        return (f"| {self.label} | {self.verdict} | {self.max_e * 1e3:.1f} / {self.track_max_e * 1e3:.1f} | "
                f"{self.max_ratio:.3f} / {self.track_ratio:.3f} | {self.min_margin * 1e3:.1f} / "
                f"{self.track_margin * 1e3:.1f} | {self.du_rms:.2f} | {self.du_max:.1f} | {self.omega_rms:.3f} |")


HEADER = ("| flight | verdict | max abs(e) (mm): flight / track | max abs(e) / bound: flight / track | tightest "
          "margin (mm): flight / track | RMS du/dt (N/s) | max du/dt (N/s) | RMS omega (rad/s) |\n"
          "|---|---|---|---|---|---|---|---|")


def with_keys(text: str, eps: float | None = None, bound: str | None = None) -> str:
    """The mission text with its top-level ``eps`` replaced and a ``bound`` line set (or removed)."""
    text = re.sub(r"(?m)^bound:.*\n", "", text)
    if eps is not None:
        text, n = re.subn(r"(?m)^eps:.*$", f"eps: {eps!r}", text)
        if n != 1:
            raise ValueError("the mission has no one-line top-level eps to replace")
    if bound is not None:
        text = re.sub(r"(?m)^(eps:.*)$", lambda m: f"{m.group(1)}\nbound: {bound}", text, count=1)
    return text


def figures(label: str, log_path: Path, verdict: str) -> FlightFigures:
    """The figures of one logged flight: truth against the bound in force, commands over the track."""
    run = open_log(log_path)
    truth, pos, ref = run.series("/truth"), run.series("/control/position"), run.series("/reference")
    att = run.series("/control/attitude")
    tp = pos["t"]
    t = truth["t"][(truth["t"] >= ref["t"][0]) & (truth["t"] <= ref["t"][-1])]
    p = np.stack([np.interp(t, truth["t"], truth["p"][:, i]) for i in range(3)], axis=1)
    pd = np.stack([np.interp(t, ref["t"], ref["p_d"][:, i]) for i in range(3)], axis=1)
    e = p - pd
    k = np.clip(np.searchsorted(tp, t, side="right") - 1, 0, len(tp) - 1)
    lo, hi = pos["eps_lo"][k], pos["eps_hi"][k]
    ratio = np.where(e >= 0, e / hi, -e / lo)
    margin = np.minimum(e + lo, hi - e)
    t0, t1, _ = tracking_window(run)
    on = (t >= t0) & (t <= t1)
    sel = (tp >= t0) & (tp <= t1)
    u, ts = pos["u"][sel], tp[sel]
    du = np.linalg.norm(np.diff(u, axis=0), axis=1) / np.diff(ts)
    asel = (att["t"] >= t0) & (att["t"] <= t1)
    omega = np.linalg.norm(att["omega"][asel], axis=1)
    return FlightFigures(label, verdict, float(ratio.max()), float(margin.min()), float(np.sqrt(np.mean(du**2))),
                         float(du.max()), float(np.sqrt(np.mean(omega**2))), float(np.abs(e).max()),
                         float(ratio[on].max()), float(margin[on].min()), float(np.abs(e[on]).max()))


def fly(text: str, source: str, label: str, preset: str | None, log_dir: str) -> FlightFigures:
    mission = mission_from_text(text, source)
    out = fly_mission(FlyRequest(mission, preset=preset, inprocess=True, quiet=True, log_dir=log_dir))
    if out.log_path is None:
        raise RuntimeError(f"{label}: no log ({out.error})")
    verdict = str(getattr(out.report, "verdict", out.exit_code))
    return figures(label, out.log_path, verdict)


def min_k(text: str, source: str) -> float:
    """min over the track, the axes and the sides of the corridor's k(t) = b(t) - p_d(t) - d_q (the paper's
    constant eps), exact from the control-point hulls (planner.tube_margins)."""
    plan = plan_mission(mission_from_text(text, source))
    return float(min((plan.eps_lo + plan.tube_margin_lo).min(), (plan.eps_hi + plan.tube_margin_hi).min()))


def refused(text: str, source: str, eps: float) -> str:
    """'' if the mission plans at a constant eps, else why not."""
    try:
        plan_mission(mission_from_text(with_keys(text, eps=eps), source))
    except PlanError as exc:
        return str(exc)
    return ""


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m spgc_drone.evaluation.tvbound_compare", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mission")
    ap.add_argument("--preset", default=None)
    ap.add_argument("--eps", type=float, default=None, help="also plan at this constant eps (refused or not)")
    ap.add_argument("--gust", type=float, default=None,
                    help="the sideways (east) speed of the mission's gusts, m/s (default: the mission's)")
    ap.add_argument("--log-dir", default=None)
    args = ap.parse_args(argv)
    text = Path(args.mission).read_text()
    if args.gust is not None:
        text = re.sub(r"(?m)^(\s*gusts:.*?velocity: )\[[^\]]*\]", rf"\g<1>[0.0, {args.gust!r}, 0.0]", text)
    src = args.mission
    base = with_keys(text)
    log_dir = args.log_dir or tempfile.mkdtemp(prefix="tvbound-")
    kmin = min_k(base, src)
    rows = [fly(base, src, "eps (the mission's), constant", args.preset, log_dir),
            fly(with_keys(text, eps=round(kmin, 4)), src, f"eps = min k = {kmin:.4f}, constant", args.preset, log_dir),
            fly(with_keys(text, bound="corridor"), src, "bound: corridor", args.preset, log_dir)]
    gust = f", gust {args.gust:g} m/s" if args.gust is not None else ""
    print(f"preset {args.preset or 'the mission'}{gust}; logs in {log_dir}")
    print(HEADER)
    for r in rows:
        print(r.row())
    if args.eps is not None:
        why = refused(text, src, args.eps)
        print(f"constant eps = {args.eps}: " + (f"refused: {why}" if why else "plans"))


if __name__ == "__main__":
    main()
