"""``spgc arm MISSION.yaml``: run a robot-arm case (2-DoF drifting tool, 3-DoF welding circle) and log it."""

from __future__ import annotations

import argparse
import sys

from spgc_drone.commands.flags import positive_number


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "arm", help="run a robot-arm case (kind: arm mission) with the shared SP-PGC core",
        description="Simulate a planar arm case at 1 kHz with the SP-PGC controller (or the comparison "
                    "controller the mission names), certify its working region, log MCAP, and print the "
                    "table: case, max |e_x|, max |e_y|, margin, RMS after 2 s.")
    p.add_argument("missions", nargs="+", help="kind: arm mission YAML file(s)")
    p.add_argument("--duration", type=positive_number, default=None, help="override the run length (s)")
    p.add_argument("--log-dir", default="logs", help="where to write the MCAP logs (default: logs)")
    p.add_argument("--no-log", action="store_true", help="do not write MCAP logs")
    p.add_argument("--plot", metavar="DIR", default=None, help="also write the paper-style PNG figures here")
    p.add_argument("--seed", type=int, default=None, help="override the mission's seed (tip noise)")
    p.add_argument("--push-limit", action="store_true",
                   help="instead of the run: bisect the largest joint-1 push (0.3 s, N m) the gains hold")
    p.add_argument("--gbar-scale", type=float, nargs="+", default=[1.0],
                   help="with --push-limit: gbar scale factors to try (default 1.0)")
    p.add_argument("--barrier", nargs="+", default=None, choices=("barrier", "loop-cap", "no-barrier"),
                   help="with --push-limit: also compare the paper's uncapped barrier, the loop-derived cap "
                        "(30 deg phase margin on the arm's inner loop) and P = I")
    p.set_defaults(func=_handler)


def _handler(args: argparse.Namespace) -> int:
    from spgc_drone.arm.api import run_arm_mission
    from spgc_drone.arm.metrics import HEADER
    from spgc_drone.mission import MissionError

    if args.push_limit:
        return _push_limits(args)
    rows, broken, refused = [], False, False
    for path in args.missions:
        try:
            res = run_arm_mission(path, duration=args.duration, seed=args.seed,
                                  log_dir=None if args.no_log else args.log_dir, plot_dir=args.plot)
        except MissionError as exc:
            print(f"spgc arm: {exc}", file=sys.stderr)
            return 2
        if res.metrics is not None:
            rows.append(res.metrics.row(res.mission.name))
        refused |= not res.certified  # nothing was run, as a drone's refused plan
        broken |= res.certified and not res.ok
    print()
    print(HEADER)
    for row in rows:
        print(row)
    return 1 if broken else (3 if refused else 0)


def _push_limits(args: argparse.Namespace) -> int:
    from spgc_drone.arm.case import load_arm_case
    from spgc_drone.arm.runner import arm_loop
    from spgc_drone.arm.studies import barrier_variant, push_limit, scaled_gbar

    variants = args.barrier or [None]
    print(f"{'case':<28} {'gbar x':>6} {'barrier':>10} {'P_max':>7} {'held (N m)':>10} {'broke (N m)':>11}  "
          "max |e| at the held push")
    for path in args.missions:
        mf = load_arm_case(path)
        for scale in args.gbar_scale:
            for variant in variants:
                case = scaled_gbar(mf.case, scale)
                case = case if variant is None else barrier_variant(case, variant)
                cap = f"{arm_loop(case).P_max:.1f}" if case.gains.cap_margin_deg is not None else "-"
                res = push_limit(case, seed=mf.seed)
                held = [m for mag, m in res.trials if mag == res.held]
                peak = f"{held[0].max_abs_e.max() * 1e3:.2f} mm" if held else "(not run: 0 assumed held)"
                broke = f"{res.broke:.3f}" if res.broke is not None else "none"
                label = variant or ("barrier" if case.gains.barrier else "no-barrier")
                print(f"{mf.name:<28} {scale:>6.3g} {label:>10} {cap:>7} {res.held:>10.3f} {broke:>11}  {peak}",
                      flush=True)
    return 0
