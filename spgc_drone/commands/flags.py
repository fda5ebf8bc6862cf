"""Flag checks shared by the commands: argparse ``type=`` callables (a bad value is one usage error, exit 2)."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path


def preset(name: str) -> str:
    """A controller preset name from spgc_drone.control.config.PRESETS."""
    from spgc_drone.control.config import PRESETS

    if name not in PRESETS:
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(sorted(PRESETS))}, found {name!r}")
    return name


def controller_name(name: str) -> str:
    """A controller of the registry, spgc_drone.evaluation.registry.CONTROLLERS."""
    from spgc_drone.evaluation.registry import CONTROLLERS

    if name not in CONTROLLERS:
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(sorted(CONTROLLERS))}, found {name!r}")
    return name


def _checked(text: str, kind: type, ok, expected: str, kind_name: str):
    """``text`` read as ``kind`` and accepted by ``ok``, else one usage error naming what was expected."""
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {kind_name}, found {text!r}") from None
    if not ok(value):
        raise argparse.ArgumentTypeError(f"expected {expected}, found {text}")
    return value


def positive_number(text: str) -> float:
    """A finite number > 0 (nan and inf refused)."""
    return _checked(text, float, lambda v: math.isfinite(v) and v > 0, "a finite number > 0", "a number")


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _checked(text, int, lambda v: v >= 1, "an integer >= 1", "an integer >= 1")


def fraction(text: str) -> float:
    """A finite number in [0, 1)."""
    return _checked(text, float, lambda v: math.isfinite(v) and 0 <= v < 1, "a number in [0, 1)", "a number")


def mavlink_url(text: str) -> str:
    """A MAVLink URL of a form the companion's link opens (spgc_drone.mission.limits.URL_FORMS)."""
    from spgc_drone.mission.limits import URL_FORMS, url_ok

    if not url_ok(text):
        raise argparse.ArgumentTypeError("expected a MAVLink URL: " + ", ".join(URL_FORMS) + f"; found {text!r}")
    return text


def output_file(path: str, flag: str, suffixes: tuple[str, ...] = ()) -> str | None:
    """Why ``path`` cannot be written (one line naming the flag), or None: checked before any work is done."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if suffixes and p.suffix.lower() not in suffixes:
        return f"{flag}: expected a file name ending in {' or '.join(suffixes)}, found {path!r}"
    if p.is_dir():
        return f"{flag}: expected a file name, found the folder {path!r}"
    if not folder.is_dir():
        found = "a file" if folder.exists() else "no such folder"
        return f"{flag}: expected a file in an existing folder, found {str(folder)!r} ({found})"
    if not os.access(folder, os.W_OK):
        return f"{flag}: expected a file in a writable folder, found {str(folder)!r} (not writable)"
    return None
