"""A Foxglove layout for a run: the 3-D scene, e against its bounds per axis, and the phase events.

Foxglove imports a layout as JSON (Layouts -> Import from file): ``configById`` maps panel ids ("<type>!<id>")
to each panel's settings, ``layout`` is the mosaic tree ({"first", "second", "direction", "splitPercentage"}
with panel ids at the leaves), beside ``globalVariables``, ``userNodes`` and ``playbackConfig``. Panels:

- ``3D``: /scene (obstacles, world box, path, tube) and /vehicle/pose in the display frame "map" (ENU);
- ``Plot`` per axis: /control/position.e1[k] with +eps_hi[k] and -eps_lo[k] (FoxQL's ``.@negative``);
- ``RosOut`` (Foxglove's Log panel, which reads foxglove.Log): /events, the phase and safety events.

Only topics and fields present in the log are named, so the layout opens this run without empty series.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from spgc_drone.log.evidence import TOPIC_POSITION, axis_names
from spgc_drone.log.reader import RunLog
from spgc_drone.log.recorder import MAP_FRAME, TOPIC_EVENTS, TOPIC_POSE, TOPIC_SCENE


def _series(path: str, label: str, color: str) -> dict[str, Any]:
    return {"value": path, "enabled": True, "timestampMethod": "receiveTime", "label": label, "color": color}


def foxglove_layout(run: RunLog) -> dict[str, Any]:
    """The layout as a JSON-able dict; ValueError if the log has none of the topics it shows."""
    config: dict[str, dict[str, Any]] = {}
    left: str | None = None
    if run.has(TOPIC_SCENE):
        left = "3D!scene"
        topics = {TOPIC_SCENE: {"visible": True}}
        if run.has(TOPIC_POSE):
            topics[TOPIC_POSE] = {"visible": True}
        config[left] = {
            "followTf": MAP_FRAME,
            "followMode": "follow-none",
            "scene": {},
            "transforms": {},
            "topics": topics,
            "layers": {},
            "publish": {},
        }
    plots: list[str] = []
    pos = run.series(TOPIC_POSITION, ("e1", "eps_lo", "eps_hi")) if run.has(TOPIC_POSITION) else {}
    if "e1" in pos and len(pos["e1"]):
        m = pos["e1"].shape[1]
        names = axis_names(m, run.metadata.get("kind"))
        for k in range(m):
            paths = [_series(f"{TOPIC_POSITION}.e1[{k}]", f"e1 {names[k]} [m]", "#1f77b4")]
            if "eps_hi" in pos and "eps_lo" in pos:
                paths.append(_series(f"{TOPIC_POSITION}.eps_hi[{k}]", f"+eps_hi {names[k]} [m]", "#d62728"))
                paths.append(_series(f"{TOPIC_POSITION}.eps_lo[{k}].@negative", f"-eps_lo {names[k]} [m]",
                                     "#d62728"))
            pid = f"Plot!e1{names[k]}"
            config[pid] = {
                "title": f"e {names[k]} against its bound [m]",
                "paths": paths,
                "showXAxisLabels": True,
                "showYAxisLabels": True,
                "showLegend": True,
                "legendDisplay": "floating",
                "isSynced": True,
                "xAxisVal": "timestamp",
            }
            plots.append(pid)
    events = None
    if run.has(TOPIC_EVENTS):
        events = "RosOut!events"
        config[events] = {"topicToRender": TOPIC_EVENTS, "searchTerms": [], "minLogLevel": 1}
    if not config:
        raise ValueError(f"{run.path}: nothing for a Foxglove layout: no {TOPIC_SCENE}, {TOPIC_POSITION} e1 "
                         f"or {TOPIC_EVENTS} messages")
    right = _column(plots + ([events] if events else []))
    tree = right if left is None else (left if right is None else
                                       {"first": left, "second": right, "direction": "row", "splitPercentage": 50})
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "linkedGlobalVariables": [],
        "playbackConfig": {"speed": 1.0},
        "layout": tree,
    }


def _column(ids: list[str]) -> Any:
    """Panels stacked top to bottom in equal shares (a mosaic tree of column splits)."""
    if not ids:
        return None
    if len(ids) == 1:
        return ids[0]
    return {"first": ids[0], "second": _column(ids[1:]), "direction": "column",
            "splitPercentage": round(100.0 / len(ids), 2)}


def write_foxglove_layout(run: RunLog, path: str | Path) -> Path:
    """foxglove_layout(run) into a JSON file."""
    path = Path(path)
    path.write_text(json.dumps(foxglove_layout(run), indent=2) + "\n")
    return path
