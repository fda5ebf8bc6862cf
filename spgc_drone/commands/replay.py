"""``spgc replay LOG``: re-run a flight's recorded measurements through a fresh companion and compare."""

from __future__ import annotations

import sys

from spgc_drone.commands.flags import preset


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="feed a log's measurements to a fresh controller; compare commands")
    p.add_argument("log", help="an MCAP flight log written by spgc fly")
    p.add_argument("--preset", default=None, type=preset,
                   help="replay with another controller preset (default: as recorded)")
    p.set_defaults(func=replay)


def replay(args) -> int:
    from spgc_drone.companion.replay import replay_log

    try:
        result = replay_log(args.log, args.preset)
    except (OSError, ValueError) as exc:
        print(f"spgc replay: {exc}", file=sys.stderr)
        return 2
    print(result.text())
    return 0 if (result.bit_identical or args.preset) else 1
