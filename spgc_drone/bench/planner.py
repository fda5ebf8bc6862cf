"""Planner benchmark: planning time (certificate included) on 20 random 20 x 20 x 5 m worlds, 30 obstacles."""

from __future__ import annotations

import time

import numpy as np


def run(quick: bool = False) -> list[dict]:
    from spgc_drone.planning import Limits, PlanError, plan, random_world

    lo, hi = np.array([-10.0, 0.0, -5.0]), np.array([10.0, 20.0, 0.0])
    start, goal = np.array([0.0, 1.0, -4.0]), np.array([5.0, 16.0, -2.0])
    n = 8 if quick else 20
    times, refused = [], 0
    for seed in range(n):
        world = random_world(
            seed,
            lo,
            hi,
            12,
            12,
            n_spheres=6,
            height_range=(3.5, 5.0),
            box_half_range=((0.3, 0.3, 0.5), (1.5, 1.5, 2.0)),
            keep_clear=np.array([start, goal]),
        )
        t0 = time.perf_counter()
        try:
            plan(world, start, goal, 0.05, 0.05, 0.27, Limits(2.0, 2.0, 5.0))
        except PlanError:
            refused += 1
        times.append(time.perf_counter() - t0)
    ms = 1e3 * np.array(times)
    note = f"{n} worlds, 30 obstacles, eps 0.05, d_q 0.27, certificate included; {refused} refused"
    return [
        {
            "area": "planner",
            "name": "plan 20x20x5 m, 30 obstacles: median",
            "value": float(np.median(ms)),
            "unit": "ms",
            "baseline": 30.0,
            "ratio": float(np.median(ms) / 30.0),
            "note": note + "; target 30 ms",
        },
        {
            "area": "planner",
            "name": "plan 20x20x5 m, 30 obstacles: max",
            "value": float(ms.max()),
            "unit": "ms",
            "baseline": 100.0,
            "ratio": float(ms.max() / 100.0),
            "note": "target 100 ms",
        },
    ]
