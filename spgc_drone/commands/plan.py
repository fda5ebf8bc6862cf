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
    p.add_argument("--png", help="write a picture: top view and side view, obstacles, p_d and tube")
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
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if mission.kind != "quadrotor":
        print(f"{mission.path}: kind: expected 'quadrotor' for spgc plan, found {mission.kind!r}", file=sys.stderr)
        return 2
    if args.eps is not None:
        e = np.full(3, args.eps)
        mission = dataclasses.replace(mission, eps_lo=e, eps_hi=e)
    try:
        plan = plan_mission(mission)
    except PlanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3
    print(summary(mission, plan))
    if args.png:
        try:
            picture(mission, plan, args.png)
        except OSError as exc:
            print(f"spgc plan: --png: expected a writable file, found {args.png!r} ({exc.strerror})", file=sys.stderr)
            return 2
        print(f"picture: {args.png}")
    return 0


def summary(mission, plan) -> str:
    t = plan.timings
    lo, hi = plan.tube_margin_lo, plan.tube_margin_hi
    rows = [
        f"mission      {mission.name}  ({mission.path})",
        f"world        {len(plan.world.obstacles)} obstacles, box {plan.world.bounds_lo.tolist()} .. "
        f"{plan.world.bounds_hi.tolist()} (NED)",
        f"eps          lo {plan.eps_lo.tolist()}  hi {plan.eps_hi.tolist()} m, d_q {plan.d_q} m",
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Circle, Rectangle

    from spgc_drone.planning import Box, Cylinder, Sphere

    w = plan.world
    t = np.linspace(0.0, plan.duration, 1500)
    p = plan.evaluate(t)[0]
    fig, (top, side) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.0, 1.3]})
    # top view: east right, north up; side view: north right, altitude (-z) up
    views = (
        (top, (1, 0), lambda v: v, "east y (m)", "north x (m)"),
        (side, (0, 2), lambda v: -v, "north x (m)", "altitude -z (m)"),
    )
    for ax, (i, j), fy, xl, yl in views:

        def rect(lo, hi, ax=ax, i=i, j=j, fy=fy, **kw):
            y0, y1 = sorted((fy(lo[j]), fy(hi[j])))
            ax.add_patch(Rectangle((lo[i], y0), hi[i] - lo[i], y1 - y0, **kw))

        rect(w.bounds_lo, w.bounds_hi, fill=False, ec="k", lw=1.5)
        for o in w.obstacles:
            style = {"fc": "0.55", "ec": "0.3", "alpha": 0.7}
            if isinstance(o, Sphere):
                ax.add_patch(Circle((o.center[i], fy(o.center[j])), o.radius, **style))
            elif isinstance(o, Cylinder) and j != 2:
                ax.add_patch(Circle((o.center_xy[i], o.center_xy[j]), o.radius, **style))
            else:
                rect(*o.aabb(), **style) if not isinstance(o, Box) else rect(o.lo, o.hi, **style)
        for lo, hi in zip(plan.tube_lo + plan.d_q, plan.tube_hi - plan.d_q, strict=True):
            rect(lo, hi, fc="tab:green", ec="tab:green", alpha=0.12)
        ax.plot(p[:, i], fy(p[:, j]), "r-", lw=1.8, label="p_d(t)")
        ax.plot(plan.path[:, i], fy(plan.path[:, j]), "b.--", lw=0.7, ms=5, label="front-end path")
        ax.plot(p[0, i], fy(p[0, j]), "go", ms=8, label="start")
        ax.plot(p[-1, i], fy(p[-1, j]), "r*", ms=12, label="goal")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_aspect("equal")
        ax.autoscale_view()
    top.legend(loc="upper left", fontsize=8)
    side.set_title("green: where the centre may be (tube k(t) around p_d)", fontsize=9)
    fig.suptitle(
        f"{mission.name}: {plan.length:.1f} m, {plan.duration:.1f} s, "
        f"min tube margin {plan.min_tube_margin.min():.3f} m over eps"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
