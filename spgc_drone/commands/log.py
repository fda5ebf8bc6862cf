"""`spgc log info|report|plot|compare|export|recover` (and the aliases `spgc info`, `spgc report`).

A LOG argument may be a directory: its newest .mcap is used. Exit status: 0 fine, 1 the run broke its
guarantee (report, compare), 2 unreadable input (one line on stderr: which file, where, why; nothing written),
5 the evidence is incomplete (report, compare: no FAIL but no PASS either). Logs are read chunk by chunk through
their indexes, so memory follows what a command decodes, not the file.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _resolve(path: str) -> Path:
    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.mcap"), key=lambda f: f.stat().st_mtime)
        if not files:
            raise FileNotFoundError(f"{p}: no .mcap files in this directory")
        return files[-1]
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file")
    return p


def _open(path: str):
    from spgc_drone.log.reader import open_log

    return open_log(_resolve(path))


def _fail(exc: Exception) -> int:
    print(f"spgc: {exc}", file=sys.stderr)
    return 2


def _guarded(fn):
    """Unreadable or damaged input ends the command with one line and exit status 2, never a traceback."""

    def run(args: argparse.Namespace) -> int:
        try:
            return fn(args)
        except (OSError, ValueError, KeyError) as exc:
            return _fail(exc)

    run.__name__ = fn.__name__
    run.__doc__ = fn.__doc__
    return run


def _out_dir(args: argparse.Namespace, run) -> Path:
    """-o, or the folder next to the log named after it: a folder to write into, not a file."""
    out = Path(args.out) if args.out else run.path.with_suffix("")
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: -o: expected a folder for the files, found a file")
    return out


@_guarded
def cmd_info(args: argparse.Namespace) -> int:
    run = _open(args.log)
    meta = run.metadata
    print(f"file           {run.path}")
    print(f"state          {'complete' if run.complete else 'TRUNCATED: ' + run.stopped + ' (see spgc log recover)'}")
    print(
        f"time           {run.start_time:.3f} - {run.end_time:.3f} s ({run.duration:.3f} s), "
        f"{run.message_count} messages in {run.chunks} chunks"
    )
    for key in ("name", "mission_name", "kind", "seed", "code_revision", "wall_start_utc", "mission_path"):
        if key in meta:
            print(f"{key:<14} {meta[key]}")
    if "packages" in meta:
        print("packages       " + ", ".join(f"{k} {v}" for k, v in meta["packages"].items()))
    print(f"\n{'topic':<22} {'schema':<34} {'messages':>9} {'rate Hz':>8}")
    for info in run.topics.values():
        rate = info.count / run.duration if run.duration > 0 else 0.0
        print(f"{info.topic:<22} {info.schema_name:<34} {info.count:>9} {rate:>8.1f}")
    if args.events:
        print("\nevents")
        for e in run.events:
            print(f"  {e.t:10.3f}  {e.level.name:<7} {e.text}")
    return 0


@_guarded
def cmd_report(args: argparse.Namespace) -> int:
    from spgc_drone.log.report import safety_report

    run = _open(args.log)
    rep = safety_report(run)
    print(json.dumps(rep.to_dict(), indent=2) if args.json else rep.text())
    return {"PASS": 0, "FAIL": 1}.get(rep.verdict, 5)


@_guarded
def cmd_plot(args: argparse.Namespace) -> int:
    from spgc_drone.log.plots import plot_run

    run = _open(args.log)
    out = _out_dir(args, run)
    for p in plot_run(run, out):
        print(p)
    if args.foxglove_layout:
        from spgc_drone.log.foxglove_layout import write_foxglove_layout

        print(write_foxglove_layout(run, args.foxglove_layout))
    return 0


@_guarded
def cmd_compare(args: argparse.Namespace) -> int:
    from spgc_drone.log.report import Comparison, run_labels, safety_report

    runs = [_open(p) for p in args.logs]
    labels = args.labels.split(",") if args.labels else None
    if labels is not None and len(labels) != len(runs):
        return _fail(ValueError(f"--labels has {len(labels)} names for {len(runs)} logs"))
    reports = []
    for r in runs:  # one run's columns in memory at a time (compare_runs, with each run released after use)
        reports.append(safety_report(r))
        r.release()
    if labels is None:
        labels = run_labels([r.metadata for r in runs], [r.path.stem for r in runs])
    cmp = Comparison(tuple(reports), tuple(labels))
    print(json.dumps(cmp.to_dict(), indent=2) if args.json else cmp.text())
    if args.plot:
        from spgc_drone.log.plots import plot_compare

        print(plot_compare(runs, list(cmp.labels), args.plot))
    verdicts = {r.verdict for r in cmp.reports}
    return 1 if "FAIL" in verdicts else (5 if verdicts - {"PASS"} else 0)


@_guarded
def cmd_export(args: argparse.Namespace) -> int:
    from spgc_drone.log.export import export_csv, export_tlog

    run = _open(args.log)
    out = _out_dir(args, run)
    if run.message_count == 0:  # as plot and recover: no empty files for a log that holds nothing
        why = "" if run.complete else f"; the log is truncated: {run.stopped}"
        raise ValueError(f"{run.path}: nothing to export: the log holds no messages{why}")
    if args.format in ("csv", "all"):
        topics = args.topics.split(",") if args.topics else None
        unknown = [t for t in topics or () if t not in run.topics]
        if unknown:  # a typo'd topic would otherwise export nothing for it, and say nothing
            raise ValueError(f"{run.path}: --topics: no topic {', '.join(map(repr, unknown))} in this log; it has "
                             + ", ".join(run.topics))
        for p in export_csv(run, out, topics):
            print(p)
    if args.format in ("tlog", "all"):
        out.mkdir(parents=True, exist_ok=True)
        tlog = out / (run.path.stem + ".tlog")
        n = export_tlog(run, tlog, time_base=args.time_base)
        print(f"{tlog} ({n} frames)")
    return 0


@_guarded
def cmd_recover(args: argparse.Namespace) -> int:
    from spgc_drone.log.recover import recover

    res = recover(_resolve(args.log), args.out)
    print(res.text())
    return 0


def _add_report(sub, name: str, help_text: str) -> None:
    p = sub.add_parser(name, help=help_text, description=help_text)
    p.add_argument("log", help="MCAP log file, or a directory (its newest log)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=cmd_report)


def _add_info(sub, name: str, help_text: str) -> None:
    p = sub.add_parser(name, help=help_text, description=help_text)
    p.add_argument("log", help="MCAP log file, or a directory (its newest log)")
    p.add_argument("--events", action="store_true", help="also list the events")
    p.set_defaults(func=cmd_info)


def register(subparsers) -> None:
    log = subparsers.add_parser(
        "log",
        help="inspect, judge, plot, compare, export or recover run logs",
        description="Run logs (MCAP): the evidence of a run.",
    )
    sub = log.add_subparsers(dest="log_command", metavar="SUBCOMMAND", required=True)
    _add_info(sub, "info", "topics, counts, duration, metadata of a log")
    _add_report(sub, "report", "safety and performance report; exit status 0 PASS, 1 FAIL, 5 INCOMPLETE")
    p = sub.add_parser("plot", help="PNG figures: errors against bounds, tracking, top/side views, inputs")
    p.add_argument("log")
    p.add_argument("-o", "--out", help="output directory (default: next to the log, named after it)")
    p.add_argument("--foxglove-layout", metavar="FILE",
                   help="also write a Foxglove layout JSON: the 3-D scene, e against its bounds, the events")
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser("compare", help="two or more runs side by side; exit status 1 if any failed, else 5 if any "
                                       "is incomplete")
    p.add_argument("logs", nargs="+")
    p.add_argument("--labels", help="comma-separated names, one per log")
    p.add_argument("--plot", metavar="PNG", help="also draw the errors of all runs into this file")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("export", help="CSV per topic and/or a .tlog of the MAVLink stream")
    p.add_argument("log")
    p.add_argument("-o", "--out", help="output directory (default: next to the log, named after it)")
    p.add_argument("--format", choices=("csv", "tlog", "all"), default="all")
    p.add_argument("--topics", help="comma-separated topics for CSV (default: all numeric topics)")
    p.add_argument(
        "--time-base",
        choices=("wall", "sim"),
        default="wall",
        help="tlog timestamps: wall clock of the run start + sim time, or sim time from 0",
    )
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("recover", help="rebuild the index of a truncated log (a crashed or killed run)")
    p.add_argument("log")
    p.add_argument("-o", "--out", help="output file (default: <log>.recovered.mcap; never overwrites)")
    p.set_defaults(func=cmd_recover)
    # top-level aliases
    _add_report(subparsers, "report", "alias of `spgc log report`")
    _add_info(subparsers, "info", "alias of `spgc log info`")
