"""``spgc campaign CAMPAIGN.yaml`` runs a Monte Carlo campaign; ``spgc campaign report DIR`` tabulates it."""

from __future__ import annotations

import sys

from spgc_drone.commands.flags import positive_int


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "campaign",
        help="run a campaign of cases (worlds x controllers x uncertainty), or 'report DIR'",
        description="Run every case of CAMPAIGN.yaml (resumable: finished cases are kept, crashed ones run "
                    "again), or 'spgc campaign report DIR' for the tables and plots of a results folder. Exit "
                    "status: 0 every case has its row, 1 some cases crashed in code, 2 bad input.",
    )
    p.add_argument("campaign", help="campaign YAML file (see missions/campaigns/), or 'report'")
    p.add_argument("dir", nargs="?", help="with 'report': the results folder")
    p.add_argument("--backend", choices=["local", "serial", "ray"], default="local",
                   help="local process pool (default), serial (this process) or ray")
    p.add_argument("--address", default=None, help="Ray cluster address ('auto' joins a running cluster)")
    p.add_argument("--jobs", type=positive_int, default=None, help="worker processes (default: every core)")
    p.add_argument("--out", default=None, help="results folder (default: logs/campaigns/<name>)")
    p.add_argument("--mcap", action="store_true", help="also write the full MCAP log of every case")
    p.add_argument("--batch", type=positive_int, default=None,
                   help="scenarios flown together per work unit (default 64-256; rows are saved per unit)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="report: tables only")
    p.set_defaults(func=campaign)


def campaign(args) -> int:
    from spgc_drone.evaluation.campaign import CampaignError

    try:
        if args.campaign == "report":
            return _report(args)
        return _run(args)
    except (CampaignError, ValueError, RuntimeError, OSError) as exc:
        print(f"spgc campaign: {exc}", file=sys.stderr)
        return 2


def _report(args) -> int:
    from pathlib import Path

    from spgc_drone.evaluation.report import report

    if not args.dir:
        print("spgc campaign report: give the results folder, e.g. spgc campaign report logs/campaigns/smoke",
              file=sys.stderr)
        return 2
    if not (Path(args.dir) / "rows.csv").exists():
        print(f"spgc campaign report: {args.dir}: no rows.csv (not a campaign results folder)", file=sys.stderr)
        return 2
    print(report(args.dir, with_plots=not args.no_plots))
    return 0


def _run(args) -> int:
    from pathlib import Path

    from spgc_drone.evaluation.backends import make_backend
    from spgc_drone.evaluation.campaign import run_campaign
    from spgc_drone.evaluation.report import controller_table
    from spgc_drone.evaluation.spec import load_campaign, scenarios

    spec = load_campaign(args.campaign)
    out = Path(args.out) if args.out else Path("logs") / "campaigns" / spec.name
    backend = make_backend(args.backend, args.jobs, args.address)
    n = len(scenarios(spec)) * len(spec.controllers)
    print(f"campaign {spec.name!r}: {n} cases ({len(spec.controllers)} controllers), backend {args.backend}, "
          f"results in {out}", file=sys.stderr)
    rows = run_campaign(spec, out, backend, mcap=args.mcap, progress=None if args.quiet else sys.stderr,
                        batch=args.batch)
    print(controller_table(rows))
    print(f"rows: {out / 'rows.csv'}; tables and plots: spgc campaign report {out}")
    crashed = sum(r.status == "error" for r in rows)
    if crashed:  # a crash is a defect of the run, not a result about the controller: say so in the status
        print(f"spgc campaign: {crashed} of {len(rows)} cases crashed in code (the rows' message says why); the "
              f"same command runs them again and keeps the rest", file=sys.stderr)
        return 1
    return 0
