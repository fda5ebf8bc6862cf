"""Export a run log: one CSV per topic, and the MAVLink stream as a .tlog.

CSV: header ``t,e1[0],e1[1],...``; floats written with 17 significant digits, so they read back exactly;
booleans as 0/1. Topics whose fields are not numeric (scene, events) are skipped, except /events which
becomes ``t,level,text``.

.tlog: the format QGroundControl and MAVProxy write and pymavlink's mavlogdump reads: each frame preceded
by its time as a big-endian uint64 of microseconds since the Unix epoch. Sim time is offset by the run's
wall-clock start when the metadata has it (so tools show a real date), else written as is.
"""

from __future__ import annotations

import csv
import datetime as _dt
import re
import struct
from pathlib import Path

import numpy as np

from spgc_drone.log.reader import RunLog
from spgc_drone.log.recorder import TOPIC_EVENTS, TOPIC_MAVLINK

_SKIP = {"/scene", "/tf"}


def topic_filename(topic: str) -> str:
    return (re.sub(r"[^0-9A-Za-z]+", "_", topic).strip("_") or "topic") + ".csv"


def _columns(series: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray] | None:
    names, cols = ["t"], [np.asarray(series["t"], float)[:, None]]
    for key, arr in series.items():
        if key == "t":
            continue
        a = np.asarray(arr)
        if a.dtype.kind not in "biuf":
            continue
        if a.ndim == 1:
            names.append(key)
            cols.append(a.astype(float)[:, None])
        else:
            a = a.reshape(len(a), -1)
            names.extend(f"{key}[{k}]" for k in range(a.shape[1]))
            cols.append(a.astype(float))
    if len(names) == 1:
        return None
    return names, np.hstack(cols)


def export_csv(run: RunLog, out_dir: str | Path, topics: list[str] | None = None) -> list[Path]:
    """Write ``<out_dir>/<topic>.csv`` for each numeric topic (default: all). Returns the files written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for topic in topics or list(run.topics):
        if topic in TOPIC_MAVLINK.values() or topic in _SKIP or not run.has(topic):
            continue
        path = out_dir / topic_filename(topic)
        if topic == TOPIC_EVENTS:
            with open(path, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["t", "level", "text"])
                for e in run.events:
                    w.writerow([repr(e.t), e.level.name, e.text])
            written.append(path)
            continue
        table = _columns(run.series(topic))
        if table is None:
            continue
        names, data = table
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
        written.append(path)
    return written


def _epoch_us(run: RunLog, time_base: str) -> int:
    if time_base == "sim":
        return 0
    if run.unix_epoch_ns:  # the epoch the log's own times are on (the simulator's)
        return run.unix_epoch_ns // 1000
    stamp = run.metadata.get("wall_start_utc")
    if not stamp:
        return 0
    return int(_dt.datetime.fromisoformat(stamp).timestamp() * 1e6)


def export_tlog(
    run: RunLog, out: str | Path, directions: tuple[str, ...] = ("in", "out"), time_base: str = "wall"
) -> int:
    """Write the recorded MAVLink frames (both directions, recorded order) to a .tlog; returns frames."""
    if time_base not in ("wall", "sim"):
        raise ValueError(f"time_base must be 'wall' or 'sim', got {time_base!r}")
    base = _epoch_us(run, time_base)
    pack = struct.Struct(">Q").pack
    n = 0
    with open(out, "wb") as f:
        for t, direction, raw in run.mavlink_sequence():
            if direction not in directions:
                continue
            f.write(pack(base + round(t * 1e6)))
            f.write(raw)
            n += 1
    return n
