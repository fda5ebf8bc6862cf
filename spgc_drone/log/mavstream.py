"""The replay hook: a log's MAVLink traffic decoded with pymavlink, in the exact order it was recorded.

    for rec in iter_mavlink(open_log(path)):
        if rec.direction == "in" and rec.msg.get_type() == "HIGHRES_IMU": ...   # feed a fresh controller
        elif rec.direction == "out": ...                                        # compare with its command

Order is the recorder-wide sequence number, so "telemetry of step k, then the command for step k" is
preserved even though in and out are separate topics.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from spgc_drone.log.reader import RunLog


@dataclass(frozen=True)
class MavlinkRecord:
    t: float  # sim time (s) when the companion received ('in') or sent ('out') the frame
    direction: str
    raw: bytes
    msg: Any  # pymavlink MAVLink_message, or None if the frame does not decode


def iter_mavlink(
    run: RunLog,
    directions: tuple[str, ...] = ("in", "out"),
    dialect: str = "common",
    types: set[str] | None = None,
) -> Iterator[MavlinkRecord]:
    """Decoded frames in recorded order; ``types`` keeps only those message names (e.g. {"ODOMETRY"})."""
    mod = importlib.import_module(f"pymavlink.dialects.v20.{dialect}")
    parser = mod.MAVLink(None)
    parser.robust_parsing = True
    for t, direction, raw in run.mavlink_sequence():
        if direction not in directions:
            continue
        try:
            msg = parser.decode(bytearray(raw))
        except mod.MAVError:
            msg = None
        if types is not None and (msg is None or msg.get_type() not in types):
            continue
        yield MavlinkRecord(t, direction, raw, msg)
