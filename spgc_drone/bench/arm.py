"""Arm benchmarks: closed-loop speed of the 2-DoF and 3-DoF cases, and the plant step against the law."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _time(fn, repeat: int) -> float:
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t0) / repeat


def run(quick: bool = False) -> list[dict]:
    from sim.arm.plant import ArmPlant
    from spgc_drone.arm.case import load_arm_case
    from spgc_drone.arm.runner import build_controller, plant_config, run_case

    rows: list[dict] = []
    sim_s = 1.0 if quick else 4.0
    for mission in ("arm_task1", "arm_weld_960g"):
        case = load_arm_case(MISSIONS / f"{mission}.yaml").case
        t0 = time.perf_counter()
        run_case(case, duration=sim_s)
        wall = time.perf_counter() - t0
        rows.append({"area": "arm", "name": f"{mission} closed loop (1 kHz)", "value": sim_s / wall,
                     "unit": "x realtime", "note": f"{sim_s:g} s simulated, Lemma 1 trace every 20 samples"})

    case = load_arm_case(MISSIONS / "arm_weld_960g.yaml").case
    plant = ArmPlant(plant_config(case))
    ctrl = build_controller(case)
    tau = np.zeros(3)
    repeat = 300 if quick else 2000
    step = _time(lambda: plant.step(tau), repeat)
    kin = plant.tip(tau)
    z2 = np.zeros(2)
    law = _time(lambda: ctrl.update(kin.p, kin.v, kin.a, tau, kin.p, z2, z2), repeat)
    rows.append({"area": "arm", "name": "3-DoF plant step (RK4, 2 sub-steps)", "value": step * 1e6,
                 "unit": "us", "note": "per 1 ms sample"})
    rows.append({"area": "arm", "name": "SP-PGC update, 2 x 3 gbar", "value": law * 1e6, "unit": "us",
                 "baseline": step * 1e6, "ratio": law / step, "note": "baseline: the plant step"})
    return rows
