"""Run metadata: what makes a run reproducible and a log self-describing.

Stored as one MCAP metadata record ``spgc.run`` (MCAP metadata is str -> str: non-string values are JSON,
their keys listed under ``__json_keys__`` so the reader restores the types), plus the mission file verbatim
as the attachment ``mission.yaml``. The world (obstacles) is stored as JSON under ``world`` so reports and
plots work without the mission file.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import platform
import subprocess
from collections.abc import Mapping
from enum import Enum
from importlib import metadata as _importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np

METADATA_NAME = "spgc.run"
JSON_KEYS = "__json_keys__"
MISSION_ATTACHMENT = "mission.yaml"
_PACKAGES = (
    "spgc-drone",
    "numpy",
    "scipy",
    "pymavlink",
    "mavsdk",
    "mcap",
    "protobuf",
    "foxglove-schemas-protobuf",
    "pyyaml",
    "matplotlib",
)


def to_jsonable(value: Any) -> Any:
    """Dataclasses, enums, numpy arrays and tuples to plain JSON types (recursively)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Enum):
        return value.value if isinstance(value.value, (str, int, float)) else value.name
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


def world_to_dict(world: Any) -> dict[str, Any]:
    """The planner's World (bounds_lo, bounds_hi, obstacles of Box/Sphere/Cylinder) as JSON-able dict.

    Duck-typed so this module does not import the planner: each obstacle becomes {"type": class name in
    lower case, **its dataclass fields}.
    """
    obstacles = []
    for ob in getattr(world, "obstacles", ()):
        entry = {"type": type(ob).__name__.lower()}
        if dataclasses.is_dataclass(ob):
            entry.update({f.name: to_jsonable(getattr(ob, f.name)) for f in dataclasses.fields(ob)})
        else:
            entry.update({k: to_jsonable(v) for k, v in vars(ob).items() if not k.startswith("_")})
        obstacles.append(entry)
    return {
        "bounds_lo": to_jsonable(np.asarray(world.bounds_lo, dtype=float)),
        "bounds_hi": to_jsonable(np.asarray(world.bounds_hi, dtype=float)),
        "obstacles": obstacles,
    }


def world_from_dict(data: Mapping[str, Any]) -> Any | None:
    """Rebuild the planner's World from world_to_dict output; None if the planner is not importable."""
    try:
        from spgc_drone.planning import world as pw
    except ImportError:
        return None
    classes = {"box": pw.Box, "sphere": pw.Sphere, "cylinder": pw.Cylinder}
    obstacles = []
    for entry in data.get("obstacles", []):
        kwargs = {
            k: (np.asarray(v, dtype=float) if isinstance(v, list) else v) for k, v in entry.items() if k != "type"
        }
        obstacles.append(classes[entry["type"]](**kwargs))
    return pw.World(np.asarray(data["bounds_lo"], float), np.asarray(data["bounds_hi"], float), obstacles)


def code_revision(repo: Path | None = None) -> str:
    """`git describe --always --dirty` of the source tree, else 'unknown'."""
    where = repo or Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            versions[name] = _importlib_metadata.version(name)
        except _importlib_metadata.PackageNotFoundError:
            continue
    return versions


def collect_metadata(
    mission: Any | None = None,
    *,
    seed: int | None = None,
    parameters: Any = None,
    world: Any = None,
    **extra: Any,
) -> dict[str, Any]:
    """Everything a run's metadata should hold; pass the result to Recorder.create.

    ``mission`` is a spgc_drone.mission.Mission (duck-typed: path, text, name, kind, seed, world, eps_lo,
    eps_hi, d_q, sim, controller); explicit keywords override what the mission provides.
    """
    meta: dict[str, Any] = {
        "code_revision": code_revision(),
        "packages": package_versions(),
        "wall_start_utc": _dt.datetime.now(_dt.UTC).isoformat(),
    }
    if mission is not None:
        for key in ("name", "kind", "seed", "eps_lo", "eps_hi", "d_q", "frame", "version"):
            if hasattr(mission, key):
                meta[key] = to_jsonable(getattr(mission, key))
        if getattr(mission, "path", None) is not None:
            meta["mission_path"] = str(mission.path)
        if getattr(mission, "text", None) is not None:
            meta["mission_text"] = mission.text
        params = {k: to_jsonable(getattr(mission, k)) for k in ("sim", "controller", "limits") if hasattr(mission, k)}
        if params:
            meta["parameters"] = params
        if getattr(mission, "envelope_search", None):  # eps: auto: the envelope and the search behind the bound
            meta["envelope_search"] = to_jsonable(mission.envelope_search)
        if world is None and getattr(mission, "world", None) is not None:
            world = mission.world
    if seed is not None:
        meta["seed"] = int(seed)
    if parameters is not None:
        meta["parameters"] = to_jsonable(parameters)
    if world is not None:
        meta["world"] = world if isinstance(world, Mapping) else world_to_dict(world)
    meta.update({k: to_jsonable(v) for k, v in extra.items()})
    return meta


def encode_metadata(meta: Mapping[str, Any]) -> dict[str, str]:
    out: dict[str, str] = {}
    json_keys = []
    for key, value in meta.items():
        if isinstance(value, str):
            out[str(key)] = value
        else:
            out[str(key)] = json.dumps(to_jsonable(value), sort_keys=True)
            json_keys.append(str(key))
    out[JSON_KEYS] = ",".join(json_keys)
    return out


def decode_metadata(record: Mapping[str, str]) -> dict[str, Any]:
    json_keys = set(filter(None, record.get(JSON_KEYS, "").split(",")))
    out: dict[str, Any] = {}
    for key, value in record.items():
        if key == JSON_KEYS:
            continue
        out[key] = json.loads(value) if key in json_keys else value
    return out
