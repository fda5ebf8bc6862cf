"""``spgc arm MISSION.yaml``: run a robot-arm case (2-DoF drifting tool, 3-DoF welding circle) and log it."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "arm", help="run a robot-arm case (kind: arm mission) with the shared SP-PGC core",
        description="Simulate a planar arm case at 1 kHz with the SP-PGC controller (or the comparison "
                    "controller the mission names), certify its working region, print the table row, log MCAP.")
    p.add_argument("missions", nargs="+", help="kind: arm mission YAML file(s)")
    p.add_argument("--duration", type=float, default=None, help="override the run length (s)")
    p.add_argument("--log-dir", default="logs", help="where to write the MCAP log (default: logs)")
    p.add_argument("--no-log", action="store_true", help="do not write an MCAP log")
    p.add_argument("--plot", metavar="DIR", default=None, help="also write the paper-style figures (PNG) here")
    p.add_argument("--seed", type=int, default=None, help="override the mission's seed (tip noise)")
    p.set_defaults(func=_handler)


def _handler(args: argparse.Namespace) -> int:
    from spgc_drone.arm.case import ArmCaseError, ArmControllerKind, load_arm_case
    from spgc_drone.arm.figures import plot_arm
    from spgc_drone.arm.metrics import HEADER, compute_metrics, lemma_summary
    from spgc_drone.arm.region import certify_region
    from spgc_drone.arm.runner import build_reference, run_case
    from spgc_drone.mission import MissionError

    rows, status = [], 0
    for path in args.missions:
        try:
            mf = load_arm_case(path)
        except (ArmCaseError, MissionError) as exc:
            print(f"error: {exc}")
            return 2
        case = mf.case
        if mf.world is None:
            print(f"{mf.name}: no world in the mission: the working region is not certified")
        else:
            cert = certify_region(build_reference(case), mf.world, case.gains.eps_lo, case.gains.eps_hi,
                                  case.duration)
            print(f"{mf.name}: {cert.message}")
            if not cert.ok:
                print(f"{mf.name}: refused before the run")
                status = 1
                continue
        run = run_case(case, seed=mf.seed if args.seed is None else args.seed, duration=args.duration)
        met = compute_metrics(run)
        if case.controller is ArmControllerKind.SPGC:
            print(f"{mf.name}: {lemma_summary(run, met)}")
        rows.append(met.row(mf.name))
        if not met.held:
            status = 1
        if not args.no_log:
            try:
                from spgc_drone.arm.log import write_run_log
            except ImportError as exc:
                print(f"{mf.name}: not logged ({exc})")
            else:
                print(f"{mf.name}: log {write_run_log(run, mf, args.log_dir, met)}")
        if args.plot:
            files = plot_arm(args.plot, mf.name, run.t, run.p, run.p_d, run.e1, case.gains.eps_lo,
                             case.gains.eps_hi, mf.world)
            print(f"{mf.name}: figures {', '.join(str(f) for f in files)}")
    print()
    print(HEADER)
    for row in rows:
        print(row)
    return status
