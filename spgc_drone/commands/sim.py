"""``spgc sim``: start the bundled PX4-like simulator (the same entry point as ``python -m sim``)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    from sim.cli import add_arguments

    parser = subparsers.add_parser(
        "sim",
        help="run the bundled PX4-like MAVLink simulator (one vehicle)",
        description="Run the bundled PX4-like simulator: MAVLink 2 over UDP, PX4 SITL ports by default.",
    )
    add_arguments(parser)
    parser.set_defaults(func=_handler)


def _handler(args: argparse.Namespace) -> int:
    from sim.cli import run

    return run(args)
