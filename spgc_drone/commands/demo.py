"""``spgc demo`` and ``spgc ablation``: the controller's acceptance cases, in-process."""

from __future__ import annotations

import sys

from spgc_drone.commands.flags import preset


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="fly one controller acceptance case in-process and print the report")
    p.add_argument("--case", default="nominal", help="case name (see --list)")
    p.add_argument("--preset", default="default", type=preset, help="controller preset: default, paper, no-barrier")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.set_defaults(func=demo)
    a = subparsers.add_parser("ablation", help="barrier on / off / paper gains on the acceptance and stress cases")
    a.add_argument("--stress", action="store_true", help="the stress cases only")
    a.add_argument("--all", action="store_true", help="acceptance and stress cases")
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
    from spgc_drone.cases import acceptance_cases, stress_cases
    from spgc_drone.control.config import controller_preset
    from spgc_drone.evaluation import ablation_table

    cases = stress_cases() if args.stress else acceptance_cases() + (stress_cases() if args.all else [])
    configs = {n: controller_preset(n) for n in ("default", "no-barrier", "paper")}
    total = len(cases) * len(configs)
    done = 0

    def progress(case, name):
        nonlocal done
        done += 1
        print(f"\r[{done}/{total}] {case} / {name}".ljust(60), end="", file=sys.stderr, flush=True)

    table = ablation_table(cases, configs, progress)
    print(file=sys.stderr)
    print("worst-axis max |e| in mm over the run (bound 50 mm; '!' broke it, LOC lost control)")
    print(table)
    return 0
