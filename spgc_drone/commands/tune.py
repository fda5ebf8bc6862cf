"""``spgc tune CONTROLLER --budget N --seed S --out FILE.yaml``: a baseline's gains searched on training worlds."""

from __future__ import annotations

import sys

from spgc_drone.commands.flags import positive_int


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "tune",
        help="tune a baseline's gains (px4, se3, indi) on a training campaign with a fixed budget",
        description="Differential evolution over the gains of px4 (PX4's MPC_*/MC_* parameters), se3 (kx, kv, "
                    "kR, kW) or indi (Kx, Kv, Ki, kj, attitude Kp/Kd, filter), exactly BUDGET evaluations of "
                    "J = max over the training cases of the worst-axis max|e| (loss of control: 10 m). The first "
                    "member is the untuned default. Writes the gains for the registry's <controller>-tuned.",
    )
    p.add_argument("controller", choices=["px4", "se3", "indi"])
    p.add_argument("--budget", type=positive_int, default=40, help="evaluations of J (a multiple of --population)")
    p.add_argument("--population", type=positive_int, default=8, help="differential-evolution population")
    p.add_argument("--seed", type=int, default=1, help="seed of the initial population and of the search")
    p.add_argument("--training", default=None,
                   help="training campaign file (default missions/campaigns/tuning_train.yaml)")
    p.add_argument("--out", default=None, help="gains file (default spgc_drone/evaluation/tuned/CONTROLLER.yaml)")
    p.add_argument("--jobs", type=positive_int, default=1, help="processes evaluating each population (default 1)")
    p.add_argument("--quiet", action="store_true", help="no line per evaluation on stderr")
    p.set_defaults(func=tune)


def tune(args) -> int:
    from spgc_drone.evaluation import tuning
    from spgc_drone.evaluation.spec import load_campaign

    training = args.training or tuning.DEFAULT_TRAINING
    out = args.out or str(tuning.tuned_file(args.controller))
    try:
        spec = load_campaign(training)
        cases = tuning.training_cases(spec)

        def progress(n: int, j: float, best: float) -> None:
            print(f"{args.controller} eval {n}/{args.budget}: J {j * 1e3:.1f} mm, best {best * 1e3:.1f} mm",
                  file=sys.stderr, flush=True)

        print(f"tuning {args.controller}: {len(cases)} training cases from {training}, budget {args.budget}, "
              f"seed {args.seed}", file=sys.stderr, flush=True)
        result = tuning.tune(args.controller, cases, args.budget, args.seed, args.population,
                             None if args.quiet else progress, jobs=args.jobs)
        tuning.write_result(result, out, training, spec.digest, len(cases))
    except (ValueError, OSError) as exc:
        print(f"spgc tune: {exc}", file=sys.stderr)
        return 2
    print(f"{args.controller}: J {result.initial_objective * 1e3:.1f} mm (untuned) -> {result.best_objective * 1e3:.1f}"
          f" mm after {result.evaluations} evaluations ({result.seconds:.0f} s); gains in {out}")
    for k, v in result.best.items():
        print(f"  {k:<18} {result.initial[k]:>10.4g} -> {v:.4g}")
    return 0
