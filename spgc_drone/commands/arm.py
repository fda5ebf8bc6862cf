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
    import numpy as np

    from spgc_drone.arm.case import ArmCaseError, load_arm_case
    from spgc_drone.arm.figures import plot_arm
    from spgc_drone.arm.metrics import HEADER, compute_metrics
    from spgc_drone.arm.region import certify_region
    from spgc_drone.arm.runner import build_reference, run_case

    rows, status = [], 0
    for path in args.missions:
        try:
            mf = load_arm_case(path)
        except (ArmCaseError, OSError) as exc:
            print(f"error: {exc}")
            return 2
        case = mf.case
        eps = np.maximum(np.asarray(case.gains.eps_lo), np.asarray(case.gains.eps_hi))
        cert = certify_region(build_reference(case), case.region, eps, case.duration)
        print(f"{mf.name}: {cert.message}")
        if not cert.ok:
            print(f"{mf.name}: refused before the run")
            status = 1
            continue
        run = run_case(case, seed=mf.seed if args.seed is None else args.seed, duration=args.duration)
        met = compute_metrics(run)
        lo, hi = met.lemma_task_range
        l2lo, l2hi = met.lemma_l2_range
        print(f"{mf.name}: Lemma 1 (plant g = J M^-1 along the run): paper's |I_n - gbar^+ g|_2 in "
              f"[{l2lo:.3f}, {l2hi:.3f}]; rho(I_m - g gbar^+) in [{lo:.3f}, {hi:.3f}] "
              f"(the quantity used{' for n > m' if run.u.shape[1] > 2 else ''}: it must stay below 1)")
        rows.append(met.row(mf.name))
        if not met.held:
            status = 1
        if not args.no_log:
            try:
                from spgc_drone.arm.log import write_run_log
            except ImportError as exc:
                print(f"{mf.name}: not logged ({exc})")
            else:
                print(f"{mf.name}: log {write_run_log(run, mf, args.log_dir)}")
        if args.plot:
            files = plot_arm(args.plot, mf.name, run.t, run.p, run.p_d, run.e1, case.gains.eps_lo,
                             case.gains.eps_hi, case.region.lo, case.region.hi)
            print(f"{mf.name}: figures {', '.join(str(f) for f in files)}")
    print()
    print(HEADER)
    for row in rows:
        print(row)
    return status
