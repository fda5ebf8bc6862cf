"""Benchmark of the quadrotor physics: cost per 1 kHz step, sensing, collisions, mixer.

The budget: the whole in-process loop (physics + controller) at >= 20x real time at 1 kHz on one core, i.e.
<= 50 us per loop, of which physics should take <= ~15 us. The baseline is a plain numpy RK4 of the same ODE
(sim.physics.reference), measured in the same run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace


def _per_call_us(fn: Callable[[], object], n: int, repeats: int = 3) -> float:
    """Best-of-repeats mean time per call in microseconds."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def run(quick: bool = False) -> list[dict]:
    import numpy as np

    from sim.params import Disturbances, Gust, Push, SensorNoise, SimConfig
    from sim.physics import Mixer, Quadrotor, reference

    n = 2000 if quick else 20000
    rows: list[dict] = []

    def row(name: str, value: float, unit: str, note: str, baseline: float | None = None) -> None:
        r = {"area": "physics", "name": name, "value": round(value, 3), "unit": unit, "note": note}
        if baseline is not None:
            r["baseline"] = round(baseline, 3)
            r["ratio"] = round(baseline / value, 2) if value > 0 else None
        rows.append(r)

    q = Quadrotor(SimConfig(), start=(0.0, 0.0, -5.0), on_ground=False)
    hover = [q.hover_thrust()] * 4
    cmd = [hover[0] * 1.01, hover[0] * 0.99, hover[0] * 1.0, hover[0] * 1.0]
    step_us = _per_call_us(lambda: q.step(cmd), n)

    x = np.array([0, 0, -5, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, *hover], float)
    c = np.array(cmd)
    holder = [x]

    def numpy_rk4() -> None:
        holder[0] = reference.rk4_step(holder[0], c, 1e-3, q.params)

    rk4_us = _per_call_us(numpy_rk4, max(200, n // 20), repeats=2)
    row("step", step_us, "us", "one 1 kHz physics step, calm air (baseline: numpy RK4)", rk4_us)

    dist = Disturbances(wind=(2.0, 1.0, 0.0), gusts=(Gust(t_start=0.0, shape="one_minus_cos", duration=1e9),),
                        pushes=(Push(t_start=0.0, duration=1e9, force=(1.0, 0.0, 0.0)),))
    qd = Quadrotor(SimConfig(disturbances=dist), start=(0.0, 0.0, -1e6), on_ground=False)
    row("step_disturbed", _per_call_us(lambda: qd.step(hover), n), "us",
        "step with a gust and a push active (baseline: the calm step)", step_us)

    noise = SensorNoise(accel=0.1, gyro=0.005, position=0.002, velocity=0.01, rotor_speed=1.0)
    qs = Quadrotor(SimConfig(sensors=noise), start=(0.0, 0.0, -5.0), on_ground=False)
    meas_us = _per_call_us(qs.measure, n)
    row("measure", meas_us, "us", "IMU, position, velocity, rotor speeds with noise")

    def loop() -> None:
        qs.step(cmd)
        qs.measure()

    loop_us = _per_call_us(loop, n)
    row("step_plus_measure", loop_us, "us", "what a 1 kHz loop pays for the plant")
    row("realtime_factor", 1e3 / loop_us, "x", "physics alone at 1 kHz (step + measure); baseline: numpy RK4 "
        "alone at 1 kHz", 1e3 / rk4_us)
    rows[-1]["ratio"] = round(rk4_us / loop_us, 2)  # a rate: value / baseline, the speed-up as above

    mixer = Mixer(q.params)
    torque = np.array([0.1, -0.05, 0.01])
    row("mixer_from_wrench", _per_call_us(lambda: mixer.from_wrench(torque, 15.0), n), "us",
        "allocation with saturation priority, numpy in and out")

    try:
        from spgc_drone.planning.world import random_world
    except ImportError:  # the planner is optional for this benchmark
        return rows
    world = random_world(1, np.array([-20.0, -20.0, -10.0]), np.array([20.0, 20.0, 0.0]), 12, 12)
    qc = Quadrotor(SimConfig(), start=(-19.0, 0.0, -9.5), world=world, on_ground=False)
    qc.set_state(p=[-19.0, 0.0, -9.5], v=[2.0, 0.0, 0.0], rotor_thrust=hover)
    checks0 = qc.collision.n_checks  # type: ignore[union-attr]
    steps = min(n, 15000)
    t0 = time.perf_counter()
    for _ in range(steps):
        qc.step(hover)
    with_world_us = (time.perf_counter() - t0) / steps * 1e6
    n_checks = qc.collision.n_checks - checks0  # type: ignore[union-attr]
    sd_us = _per_call_us(lambda: world.signed_distance(np.array([[0.0, 0.0, -9.5]])), 500)
    row("step_with_world", with_world_us, "us",
        f"24-obstacle world at 2 m/s: {n_checks} one-obstacle evaluations in {steps} steps "
        f"(baseline: step + World.signed_distance every step)", step_us + sd_us)
    row("signed_distance", sd_us, "us", "one World.signed_distance call (1 point, 24 obstacles)")

    # The hard case for lazy checks: skimming along an obstacle at a 5 cm clearance.
    from spgc_drone.planning.world import Box, World

    wall = World(np.array([-50.0, -50.0, -20.0]), np.array([50.0, 50.0, 0.0]),
                 (Box(np.array([-40.0, 1.0, -15.0]), np.array([40.0, 2.0, 0.0])),))
    qn = Quadrotor(SimConfig(vehicle=replace(q.params, drag_coeff=0.0)), world=wall, on_ground=False,
                   start=(-30.0, 1.0 - 0.27 - 0.05, -5.0))
    qn.set_state(p=[-30.0, 1.0 - 0.27 - 0.05, -5.0], v=[2.0, 0.0, 0.0], rotor_thrust=hover)
    t0 = time.perf_counter()
    for _ in range(steps):
        qn.step(hover)
    near_us = (time.perf_counter() - t0) / steps * 1e6
    assert qn.collision is not None  # a world was given
    row("step_skimming_obstacle", near_us, "us",
        f"2 m/s along a wall at 5 cm clearance: {qn.collision.n_checks} one-obstacle evaluations in {steps} "
        "steps", step_us + sd_us)
    return rows


if __name__ == "__main__":
    for r in run(quick=False):
        print(r)
