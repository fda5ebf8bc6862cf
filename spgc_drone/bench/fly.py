"""The whole companion: a full mission in lockstep with logging, over UDP and in-process."""

from __future__ import annotations

import tempfile
from pathlib import Path

MISSION = Path(__file__).resolve().parents[2] / "missions" / "paper_world_1.yaml"


def run(quick: bool = False) -> list[dict]:
    from spgc_drone.companion.run import FlyRequest, fly_mission

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, inprocess in (("UDP lockstep (sim process)", False), ("in-process (no sockets)", True)):
            out = fly_mission(FlyRequest(mission=str(MISSION), quiet=True, log_dir=tmp, inprocess=inprocess))
            f = out.flight
            wall = f.stats["wall_s"]
            rows.append({"area": "fly", "name": f"paper_world_1 {f.sim_time:.0f} s mission, {label}",
                         "value": f.sim_time / wall, "unit": "x realtime", "baseline": 2.0,
                         "ratio": f.sim_time / wall / 2.0, "note": f"wall {wall:.1f} s; baseline = 2x target"})
            rows.append({"area": "fly", "name": f"companion time per control step, {label}",
                         "value": f.stats["step_us"], "unit": "us",
                         "note": "control + commands + MCAP logging per sample"})
            if quick:
                break
        # What logging costs on the main job: the same in-process flight without the recorder, best of
        # three each (this machine is shared: the best run is the one least disturbed).
        if not quick:
            def best(record: bool) -> float:
                rates = []
                for _ in range(3):
                    f = fly_mission(FlyRequest(mission=str(MISSION), quiet=True, log_dir=tmp, inprocess=True,
                                               record=record)).flight
                    rates.append(f.sim_time / f.stats["wall_s"])
                return max(rates)

            logged, unlogged = best(True), best(False)
            overhead = (unlogged / logged - 1.0) * 100.0
            rows.append({"area": "fly", "name": "logging overhead, in-process flight (all topics, every frame)",
                         "value": overhead, "unit": "% slower", "baseline": 25.0, "ratio": overhead / 25.0,
                         "note": f"best of 3: {logged:.2f}x real time logged, {unlogged:.2f}x without the "
                                 "recorder; baseline = the 25 % target"})
    return rows
