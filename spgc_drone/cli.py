"""The ``spgc`` command line: discovers subcommands in spgc_drone.commands."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from spgc_drone import __version__, commands

FIRST = ("fly", "sim", "plan", "log", "replay", "arm")
"""Command modules listed first in ``spgc --help``, the main job first; the rest follow alphabetically."""


def _help_order(module: pkgutil.ModuleInfo) -> tuple[int, str]:
    return (FIRST.index(module.name) if module.name in FIRST else len(FIRST), module.name)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spgc",
        description="Plan a safe tube, fly it with the SP-PGC controller over MAVLink, and prove it from the log.",
    )
    parser.add_argument("--version", action="version", version=f"spgc {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=_help_order):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `spgc info LOG | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
