"""Campaign cases flown end to end over MAVLink: the `runner: lockstep` option of `spgc campaign`.

Each case becomes a mission (the scenario's world written out obstacle by obstacle, its hidden plant, its
bound), validated from text in memory, and is flown by the companion exactly as `spgc fly --inprocess` flies
it: take-off, offboard, track, hold, land, with the autopilot's own server on in-memory queues (the same
bytes as UDP lockstep). The row comes from the flight's safety report. Two differences from the in-process
harness, both stated in the row's message: disturbance times count from the simulator's start (take-off
included), and the controller runs at the physics rate (the companion has no zero-order-hold option).
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import asdict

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
    from spgc_drone.evaluation.rows import sim_config, world_of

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


NOTE = "lockstep: disturbance times from sim start; control at the physics rate"


def run_scenario_lockstep(spec, sc, controllers, log_dir: str | None = None) -> list:
    """Fly each named controller on the scenario through the full MAVLink stack; one CaseRow each.

    The case's Mission is built in memory (mission_from_text) and handed to both the companion and the
    in-process simulator; no file is written (only the flight logs, to ``log_dir`` or a temporary folder).
    """
    from spgc_drone.mission import mission_from_text

    mission = mission_from_text(mission_text(spec, sc), f"{spec.name}_s{sc.index:05d}")
    with tempfile.TemporaryDirectory() as tmp:
        return [_fly_case(spec, sc, c, mission, log_dir or tmp) for c in controllers]


def _fly_case(spec, sc, controller: str, mission, log_dir: str):
    from spgc_drone.companion.run import FlyRequest, fly_mission
    from spgc_drone.evaluation.rows import Figures, case_row

    try:
        # The log in the case's own process: a campaign's workers fly their cases side by side on every core.
        out = fly_mission(FlyRequest(mission=mission, quiet=True, inprocess=True, log_dir=log_dir, log_writer="inline",
                                     **FLY_ARGS[controller]))
    except Exception as exc:  # one case's crash is a result, not the end of the campaign
        return case_row(spec, sc, controller, "error", message=f"{type(exc).__name__}: {exc}")
    if out.report is None or out.flight is None:
        status = "refused" if out.exit_code == 3 else "error"
        return case_row(spec, sc, controller, status, message=out.error or "no flight")
    rep = out.report
    margin = min(a.min_margin for a in rep.axes)
    figures = Figures(
        samples=int(rep.samples), max_abs_e=tuple(float(a.max_abs_e) for a in rep.axes),
        rms_e=math.sqrt(sum(a.rms_e ** 2 for a in rep.axes)), margin=float(margin),
        violation_samples=int(round(rep.samples * (1.0 - rep.inside_pct / 100.0))), inside=bool(margin > 0),
        collided=bool(rep.collisions),
        min_distance=float(rep.min_distance) if rep.min_distance is not None else math.nan)
    w0, w1 = rep.window
    return case_row(spec, sc, controller, "flown" if out.flight.phase.value == "done" else "error", figures,
                    duration=w1 - w0, plan_duration=w1 - w0, message=NOTE if not out.error else f"{NOTE}; {out.error}")
