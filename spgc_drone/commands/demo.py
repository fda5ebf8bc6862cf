"""``spgc demo`` and ``spgc ablation``: the controller's acceptance cases, in-process."""

from __future__ import annotations

import sys

from spgc_drone.commands.flags import preset
from spgc_drone.control.config import PRESETS


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="fly one controller acceptance case in-process and print the report")
    p.add_argument("--case", default="nominal", help="case name (see --list)")
    p.add_argument("--preset", default="default", type=preset, help=f"controller preset: {', '.join(PRESETS)}")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.set_defaults(func=demo)
    a = subparsers.add_parser("ablation", help="barrier on / off / paper gains on the acceptance and stress cases")
    a.add_argument("--stress", action="store_true", help="the stress cases only")
    a.add_argument("--all", action="store_true", help="acceptance and stress cases")
    a.add_argument("--families", action="store_true",
                   help="the disturbance families (step and 1-cos gusts, tugs, a shove, fast circles, motor lag, "
                        "mass, noise, control rates), 16 s each; '*' marks a run not back inside eps 3 s after "
                        "the disturbance ended")
    a.add_argument("--case", default=None, help="only the cases whose name contains this text")
    a.add_argument("--preset", action="append", default=None,
                   help="controller preset(s) to fly (repeatable; default: default, no-barrier, paper)")
    a.add_argument("--seed", type=int, default=1, help="with --families: the sensor-noise seed (default 1)")
    a.add_argument("--scale", type=float, default=1.0,
                   help="with --families: multiply every disturbance magnitude (default 1)")
    a.set_defaults(func=ablation)


def demo(args) -> int:
    from spgc_drone.cases import acceptance_cases, stress_cases
    from spgc_drone.control.config import controller_preset
    from spgc_drone.evaluation import run_case, summary

    cases = {c.name: c for c in acceptance_cases() + stress_cases()}
    if args.list:
        print("\n".join(cases))
        return 0
    if args.case not in cases:
        print(f"spgc demo: unknown case {args.case!r}; try --list", file=sys.stderr)
        return 2
    case = cases[args.case]
    print(f"case {case.name!r}, controller preset {args.preset!r}, in-process at {case.sim.rate_hz:.0f} Hz")
    run = run_case(case, controller_preset(args.preset))
    print(summary(run))
    return 0 if run.inside else 1


def ablation(args) -> int:
    from spgc_drone.cases import acceptance_cases, family_cases, stress_cases
    from spgc_drone.control.config import PRESETS, controller_preset
    from spgc_drone.evaluation import ablation_table

    if args.families:
        if not args.scale > 0:
            print(f"spgc ablation: --scale must be positive, got {args.scale}", file=sys.stderr)
            return 2
        cases = family_cases(args.seed, args.scale)
    else:
        cases = stress_cases() if args.stress else acceptance_cases() + (stress_cases() if args.all else [])
    if args.case:
        cases = [c for c in cases if args.case in c.name]
        if not cases:
            print(f"spgc ablation: no case name contains {args.case!r}", file=sys.stderr)
            return 2
    names = args.preset or ["default", "no-barrier", "paper"]
    for n in names:
        if n not in PRESETS:
            print(f"spgc ablation: unknown preset {n!r}; expected one of {sorted(PRESETS)}", file=sys.stderr)
            return 2
    configs = {n: controller_preset(n) for n in names}
    total = len(cases) * len(configs)
    done = 0

    def progress(case, name):
        nonlocal done
        done += 1
        print(f"\r[{done}/{total}] {case} / {name}".ljust(60), end="", file=sys.stderr, flush=True)

    table = ablation_table(cases, configs, progress)
    print(file=sys.stderr)
    marks = "'!' broke it, '*' not back inside eps and staying 3 s after the disturbance ended, LOC lost control"
    print(f"worst-axis max |e| in mm over the run (bound 50 mm; {marks})")
    print(table)
    return 0
