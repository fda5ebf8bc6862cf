"""Campaign cases flown end to end over MAVLink: the `runner: lockstep` option of `spgc campaign`.

Each case becomes a mission file (the scenario's world written out obstacle by obstacle, its hidden plant,
its bound) and is flown by the companion exactly as `spgc fly --inprocess` flies it: take-off, offboard,
track, hold, land, with the autopilot's own server on in-memory queues (the same bytes as UDP lockstep). The
row comes from the flight's safety report. Two differences from the in-process harness, both stated in the
row's message: disturbance times count from the simulator's start (take-off included), and the controller
runs at the physics rate (the companion has no zero-order-hold option).
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import asdict
from pathlib import Path

import numpy as np
import yaml

FLY_ARGS = {
    "spgc": {"preset": "default"},
    "spgc-no-barrier": {"preset": "no-barrier"},
    "spgc-paper": {"preset": "paper"},
    "px4": {"mode": "baseline"},
    "se3": {"controller": "se3"},
}
"""How each registry controller is flown over MAVLink (spgc fly's flags)."""


def _obstacle(ob) -> dict:
    from spgc_drone.planning import Box, Cylinder, Sphere

    if isinstance(ob, Box):
        return {"type": "box", "lo": [float(x) for x in ob.lo], "hi": [float(x) for x in ob.hi]}
    if isinstance(ob, Sphere):
        return {"type": "sphere", "center": [float(x) for x in ob.center], "radius": float(ob.radius)}
    if isinstance(ob, Cylinder):
        return {"type": "cylinder", "center": [float(x) for x in ob.center_xy], "radius": float(ob.radius),
                "z": [float(ob.z_lo), float(ob.z_hi)]}
    raise TypeError(f"cannot write obstacle {ob!r} to a mission")


def _plain(value):
    """Dataclass values as YAML-friendly builtins (tuples to lists, None kept)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.floating | np.integer):
        return value.item()
    return value


def mission_text(spec, sc) -> str:
    """The mission YAML (frame ned) of one scenario: world, start, goal, eps, limits, hidden plant."""
    from spgc_drone.evaluation.campaign import sim_config, world_of

    world = world_of(spec, sc)
    sim = sim_config(spec, sc)
    dist = asdict(sim.disturbances)
    if dist["payload"] is None:
        del dist["payload"]
    if dist["motor_tau"] is None:
        del dist["motor_tau"]
    lim = spec.limits
    doc = {
        "version": 1,
        "name": f"{spec.name}_s{sc.index:05d}",
        "kind": "quadrotor",
        "frame": "ned",
        "seed": int(sc.sensor_seed),
        "world": {"bounds": {"lo": [float(x) for x in world.bounds_lo], "hi": [float(x) for x in world.bounds_hi]},
                  "obstacles": [_obstacle(ob) for ob in world.obstacles]},
        "start": [float(x) for x in spec.world.start],
        "goal": [float(x) for x in spec.world.goal],
        "eps": float(sc.eps),
        "d_q": float(spec.d_q),
        "limits": {"v_max": lim.v_max, "a_max": lim.a_max, "j_max": lim.j_max},
        "sim": {"disturbances": _plain(dist), "sensors": _plain(asdict(sim.sensors)), "rate_hz": sim.rate_hz,
                "seed": int(sim.seed)},
        "duration_hold": 1.0,
    }
    return yaml.safe_dump(doc, sort_keys=False)


def run_scenario_lockstep(spec, sc, controllers, log_dir: str | None = None) -> list:
    """Fly each named controller on the scenario through the full MAVLink stack; one CaseRow each."""
    from spgc_drone.companion.run import FlyRequest, fly_mission
    from spgc_drone.evaluation.campaign import CaseRow, _base, _empty

    index = {c: i for i, c in enumerate(spec.controllers)}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{spec.name}_s{sc.index:05d}.yaml"
        path.write_text(mission_text(spec, sc))
        for c in controllers:
            base = _base(spec, sc, index[c], c)
            note = "lockstep: disturbance times from sim start; control at the physics rate"
            try:
                out = fly_mission(FlyRequest(mission=str(path), quiet=True, inprocess=True,
                                             log_dir=log_dir or tmp, **FLY_ARGS[c]))
            except Exception as exc:  # one case's crash is a result, not the end of the campaign
                rows.append(CaseRow(**base, **_empty("error", f"{type(exc).__name__}: {exc}")))
                continue
            if out.report is None or out.flight is None:
                status = "refused" if out.exit_code == 3 else "error"
                rows.append(CaseRow(**base, **_empty(status, out.error or "no flight")))
                continue
            rep = out.report
            mx = [a.max_abs_e for a in rep.axes]
            margin = min(a.min_margin for a in rep.axes)
            rms = math.sqrt(sum(a.rms_e ** 2 for a in rep.axes))
            w0, w1 = rep.window
            rows.append(CaseRow(
                **base, status="flown" if out.flight.phase.value == "done" else "error",
                duration=float(w1 - w0), plan_duration=float(w1 - w0), samples=int(rep.samples),
                max_e_x=float(mx[0]), max_e_y=float(mx[1]), max_e_z=float(mx[2]), max_e=float(max(mx)),
                rms_e=rms, margin=float(margin),
                violation_samples=int(round(rep.samples * (1.0 - rep.inside_pct / 100.0))),
                inside=bool(margin > 0), collided=bool(rep.collisions),
                min_distance=float(rep.min_distance) if rep.min_distance is not None else math.nan,
                diverged=False, saturated=0, message=note if not out.error else f"{note}; {out.error}"))
    return rows
