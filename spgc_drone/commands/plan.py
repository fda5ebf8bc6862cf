"""``spgc plan MISSION.yaml [--png out.png] [--eps E]``: plan, certify and summarise.

Exit codes as ``spgc fly``: 0 planned and certified, 2 bad mission file or flag, 3 plan refused.
"""

from __future__ import annotations

import sys

from spgc_drone.commands.flags import output_file, positive_number

PICTURE_SUFFIXES = (".png", ".pdf", ".svg")


def register(subparsers) -> None:
    p = subparsers.add_parser("plan", help="plan and certify a mission's reference and tube (no flight)")
    p.add_argument("mission", help="mission YAML file")
    p.add_argument("--png", help="write a picture: top and side views, obstacles cut where p_d goes, p_d and "
                   "the certified tube")
    p.add_argument("--eps", type=positive_number, help="override the mission's eps (m, every axis and side)")
    p.set_defaults(func=plan_command)


def plan_command(args) -> int:
    import dataclasses

    import numpy as np

    from spgc_drone.mission import MissionError, load_mission
    from spgc_drone.planning import PlanError, plan_mission

    problem = output_file(args.png, "--png", PICTURE_SUFFIXES) if args.png else None
    if problem:  # before planning: a picture that cannot be written is not worth a plan
        print(f"spgc plan: {problem}", file=sys.stderr)
        return 2
    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        print(f"spgc plan: {exc}", file=sys.stderr)
        return 2
    if mission.kind != "quadrotor":
        print(f"spgc plan: {mission.path}: kind: expected 'quadrotor' for spgc plan, found '{mission.kind}' "
              "(`spgc arm` runs an arm case)", file=sys.stderr)
        return 2
    if args.eps is not None:
        e = np.full(3, args.eps)
        mission = dataclasses.replace(mission, eps_lo=e, eps_hi=e)
    elif mission.eps_auto:  # the envelope search's bound (cached; searched first if absent)
        from spgc_drone.evaluation.envelope import resolve_eps

        try:
            mission = resolve_eps(mission, progress=print)
        except (ValueError, PlanError) as exc:
            print(f"spgc plan: {exc}", file=sys.stderr)
            return 3
    try:
        plan = plan_mission(mission)
    except PlanError as exc:
        print(f"spgc plan: {exc}", file=sys.stderr)
        return 3
    print(summary(mission, plan))
    if mission.bound is not None:
        try:
            print(bound_summary(mission, plan))
        except PlanError as exc:
            print(f"spgc plan: {mission.path}: bound: {exc}", file=sys.stderr)
            return 3
    if args.png:
        try:
            picture(mission, plan, args.png)
        except OSError as exc:
            print(f"spgc plan: --png: expected a writable file, found {args.png!r} ({exc.strerror})", file=sys.stderr)
            return 2
        print(f"picture: {args.png}")
    return 0


def bound_summary(mission, plan) -> str:
    """``bound: corridor``: the range of eps(t) on the track and its certificate (PlanError if it does not prove)."""
    import numpy as np

    from spgc_drone.planning import plan_mission_flight
    from spgc_drone.planning.tvbound import corridor_bound

    fp = plan_mission_flight(mission, plan)
    b = corridor_bound(fp, mission.bound, mission.sim.rate_hz)
    on = (b.t >= fp.tracking_start) & (b.t <= fp.tracking_end)
    tight = min(b.lo[on].min(), b.hi[on].min())
    median = float(np.median(np.minimum(b.lo[on], b.hi[on]).min(axis=1)))
    return (f"bound        corridor: eps(t) on the track {tight:.3f} .. {max(b.lo.max(), b.hi.max()):.3f} m "
            f"(tightest axis and side: median {median:.3f} m), {b.message}")


def _shown(v, digits: int = 3) -> list[float]:
    """A vector as printed: rounded (an eps from the envelope search has 17 digits) and without -0.0."""
    import numpy as np

    return (np.round(np.asarray(v, float), digits) + 0.0).tolist()


def summary(mission, plan) -> str:
    t = plan.timings
    lo, hi = plan.tube_margin_lo, plan.tube_margin_hi
    rows = [
        f"mission      {mission.name}  ({mission.path})",
        f"world        {len(plan.world.obstacles)} obstacles, box {_shown(plan.world.bounds_lo)} .. "
        f"{_shown(plan.world.bounds_hi)} (NED)",
        f"eps          lo {_shown(plan.eps_lo, 5)}  hi {_shown(plan.eps_hi, 5)} m, d_q {plan.d_q} m",
        f"reference    {plan.reference.ctrl.shape[0]} segments, length {plan.length:.2f} m, "
        f"duration {plan.duration:.2f} s (grid {plan.grid} m, clearance {plan.clearance:.2f} m)",
        "tube margin  min over t of k - eps per axis (m): "
        + ", ".join(f"{a} -{lo[i]:.3f}/+{hi[i]:.3f}" for i, a in enumerate("xyz")),
        f"certificate  {plan.certificate.message}",
        f"planning     {1e3 * t.total:.1f} ms (front end {1e3 * t.frontend:.1f}, "
        f"corridor {1e3 * t.corridor:.1f}, "
        f"trajectory {1e3 * t.trajectory:.1f}, certificate {1e3 * t.certificate:.1f})",
    ]
    return "\n".join(rows)


def picture(mission, plan, path: str) -> None:
    """Top and two side views (spgc_drone.log.plots.draw_views): obstacles cut where p_d goes (the front-end
    path is drawn, not used to cut), the certified tube (eps box + d_q along p_d), start and goal."""
    import numpy as np

    from spgc_drone.log.metadata import world_to_dict
    from spgc_drone.log.plots import draw_views

    t = np.linspace(0.0, plan.duration, 1500)
    p = plan.evaluate(t)[0]
    lo, hi = (np.tile(np.broadcast_to(np.asarray(e, float), (3,)), (len(t), 1)) for e in (plan.eps_lo, plan.eps_hi))
    paths = [
        ("p_d(t)", p, {"color": "C3", "lw": 1.8}),
        ("front-end path", plan.path, {"color": "C0", "ls": "--", "marker": ".", "lw": 0.7, "ms": 5}),
        ("start", p[:1], {"color": "C2", "marker": "o", "ms": 8, "ls": "none"}),
        ("goal", p[-1:], {"color": "C3", "marker": "*", "ms": 12, "ls": "none"}),
    ]
    title = (f"{mission.name}: {plan.length:.1f} m, {plan.duration:.1f} s, "
             f"min tube margin {plan.min_tube_margin.min():.3f} m over eps")
    fig = draw_views(world_to_dict(plan.world), paths, (p, lo, hi), float(plan.d_q), title, cut_by=p)
    fig.savefig(path, dpi=110)
