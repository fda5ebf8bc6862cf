"""Controller and in-process loop speed (step times, real-time factor at 1 kHz) and the inner loop's step response.

The step-response rows are the `fast-loop` preset's commanded-to-realised acceleration (estimator, INDI, motors
and rigid body in the loop; spgc_drone.evaluation.inner_loop), each against the same run's measurement of
the default's attitude loop (INDI Kp 220, Kd 26) as the baseline.
"""

from __future__ import annotations

import time

import numpy as np

STEP_TARGET_US = 30.0
"""The controller step's target on a quiet machine (median, us)."""
LOOP_TARGET_X = 20.0
"""The in-process loop's target (x real time at 1 kHz)."""


def controller_step_ns(n: int) -> np.ndarray:
    """Wall time of each of ``n`` controller steps (SP-PGC position + INDI attitude, the default preset) on one
    fixed measurement and reference, in ns: the same work every call, so its median tells how fast the machine
    runs this code right now."""
    from spgc_drone.control.config import controller_preset
    from spgc_drone.control.quad import Reference, SPGCQuadController, VehicleMeasurement

    eps = np.full(3, 0.05)
    ctrl = SPGCQuadController(controller_preset("default"), eps, eps, 1000.0)
    meas = VehicleMeasurement(0.0, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                              (0.0, 0.0, -9.81), (857.0,) * 4)
    ref = Reference((0.001, 0.0, -5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    samples = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter_ns()
        ctrl.update(meas, ref)
        samples[k] = time.perf_counter_ns() - t0
    return samples


def run(quick: bool = False) -> list[dict]:
    from sim.params import SimConfig
    from spgc_drone.control.config import controller_preset
    from spgc_drone.control.quad import SPGCQuadController
    from spgc_drone.harness import run_closed_loop
    from spgc_drone.planning.circle import CircleReference

    eps = np.full(3, 0.05)
    n = 2000 if quick else 10000
    cpu0 = time.process_time()
    samples = controller_step_ns(n)
    cpu_step = (time.process_time() - cpu0) / n * 1e6
    median = float(np.median(samples)) / 1e3
    rows = [
        {"area": "control", "name": "controller step (position + attitude), median", "value": median, "unit": "us",
         "baseline": STEP_TARGET_US, "ratio": median / STEP_TARGET_US, "note": "baseline = the 30 us target"},
        {"area": "control", "name": "controller step, p99", "value": float(np.percentile(samples, 99)) / 1e3,
         "unit": "us"},
        {"area": "control", "name": "controller step, CPU time (mean; load does not inflate it much)",
         "value": cpu_step, "unit": "us", "baseline": STEP_TARGET_US, "ratio": cpu_step / STEP_TARGET_US},
    ]
    duration = 3.0 if quick else 10.0
    start, cpu0 = time.perf_counter(), time.process_time()
    run_closed_loop(SimConfig(), SPGCQuadController(controller_preset("default"), eps, eps, 1000.0),
                    CircleReference(), duration, eps, eps)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    rows.append({"area": "control", "name": "in-process loop at 1 kHz (physics + controller)",
                 "value": duration / wall, "unit": "x realtime", "baseline": LOOP_TARGET_X,
                 "ratio": duration / wall / LOOP_TARGET_X, "note": "baseline = the 20x target"})
    rows.append({"area": "control", "name": "in-process loop at 1 kHz, by CPU time", "value": duration / cpu,
                 "unit": "x realtime", "baseline": LOOP_TARGET_X, "ratio": duration / cpu / LOOP_TARGET_X})
    rows.append({"area": "control", "name": "in-process loop step", "value": wall / (duration * 1000) * 1e6,
                 "unit": "us"})
    rows.extend(step_response_rows(quick))
    return rows


def step_response_rows(quick: bool = False) -> list[dict]:
    """t10/t50/t90 and overshoot per axis, phase at 1, 2 and 4 Hz, and t90 at 60 ms motor lag (fast-loop vs default)."""
    from spgc_drone.control.config import controller_preset
    from spgc_drone.evaluation.inner_loop import phase_at, step_response

    new, old = controller_preset("fast-loop"), controller_preset("default")
    rows = []

    def row(name, value, unit, base, note=""):
        r = {"area": "control", "name": name, "value": value, "unit": unit, "baseline": base, "note": note}
        if base not in (None, 0.0):
            r["ratio"] = value / base
        rows.append(r)

    for axis in ("x", "z"):
        a, b = step_response(new, axis), step_response(old, axis)
        label = "lateral" if axis == "x" else "vertical"
        for key in ("t10", "t50", "t90"):
            row(f"accel step {label} {key}", getattr(a, key) * 1e3, "ms", getattr(b, key) * 1e3,
                "fast-loop preset; baseline = the default's attitude loop" if key == "t10" else "")
        row(f"accel step {label} overshoot", a.overshoot * 100, "%", b.overshoot * 100)
    a, b = step_response(new, "x", motor_tau=0.06), step_response(old, "x", motor_tau=0.06)
    row("accel step lateral t90, motors 60 ms", a.t90 * 1e3, "ms", b.t90 * 1e3, f"overshoot {a.overshoot:.0%}")
    for f in ((2.0,) if quick else (1.0, 2.0, 4.0)):
        row(f"accel lateral phase at {f:g} Hz", phase_at(new, f)[1], "deg", phase_at(old, f)[1])
    return rows
