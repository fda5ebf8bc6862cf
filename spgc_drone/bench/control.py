"""Controller and in-process loop speed: step times and the real-time factor at 1 kHz."""

from __future__ import annotations

import time

import numpy as np


def run(quick: bool = False) -> list[dict]:
    from sim.params import SimConfig
    from spgc_drone.control.config import controller_preset
    from spgc_drone.control.quad import Reference, SPGCQuadController, VehicleMeasurement
    from spgc_drone.harness import run_closed_loop
    from spgc_drone.planning.circle import CircleReference

    eps = np.full(3, 0.05)
    ctrl = SPGCQuadController(controller_preset("default"), eps, eps, 1000.0)
    meas = VehicleMeasurement(0.0, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                              (0.0, 0.0, -9.81), (857.0,) * 4)
    ref = Reference((0.001, 0.0, -5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    n = 2000 if quick else 10000
    samples = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter_ns()
        ctrl.update(meas, ref)
        samples[k] = time.perf_counter_ns() - t0
    rows = [
        {"area": "control", "name": "controller step (position + attitude), median", "value":
         float(np.median(samples)) / 1e3, "unit": "us"},
        {"area": "control", "name": "controller step, p99", "value": float(np.percentile(samples, 99)) / 1e3,
         "unit": "us"},
    ]
    duration = 3.0 if quick else 10.0
    t0 = time.perf_counter()
    run_closed_loop(SimConfig(), SPGCQuadController(controller_preset("default"), eps, eps, 1000.0),
                    CircleReference(), duration, eps, eps)
    wall = time.perf_counter() - t0
    rows.append({"area": "control", "name": "in-process loop at 1 kHz (physics + controller)",
                 "value": duration / wall, "unit": "x realtime", "baseline": 20.0, "ratio": duration / wall / 20.0,
                 "note": "baseline = the 20x target"})
    rows.append({"area": "control", "name": "in-process loop step", "value": wall / (duration * 1000) * 1e6,
                 "unit": "us"})
    return rows
