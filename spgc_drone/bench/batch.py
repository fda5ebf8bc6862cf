"""Batched physics and closed loop: steps per second for one vehicle and for N vehicles at once.

Rows are rates (higher is better); ``ratio`` is value / baseline, the speed-up over the same-run peer. The
peer of a batched row is the scalar path of this code base (sim.physics.quadrotor.Quadrotor, or the harness
with SPGCQuadController), measured in the same run. When RotorPy 3.0 is installed (the optional ``bench``
extra) its Multirotor is stepped at 1 kHz with its default integrator (scipy RK45, aero on, Crazyflie
parameters) as an outside reference for the physics rows; otherwise a row says it is not installed.
"""

from __future__ import annotations

import time


def _rate(fn, steps: int, repeats: int = 2) -> float:
    """Best-of-repeats calls per second of fn() (fn does one step)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            fn()
        best = min(best, time.perf_counter() - t0)
    return steps / best


def _row(name: str, value: float, unit: str, note: str, baseline: float | None = None) -> dict:
    r = {"area": "batch", "name": name, "value": round(value, 1), "unit": unit, "note": note}
    if baseline is not None:
        r["baseline"] = round(baseline, 1)
        r["ratio"] = round(value / baseline, 2) if baseline > 0 else None
    return r


def _physics_rows(quick: bool) -> list[dict]:
    import numpy as np

    from sim.params import SimConfig
    from sim.physics.batch import BatchQuadrotor
    from sim.physics.quadrotor import Quadrotor

    steps = 1000 if quick else 5000
    q = Quadrotor(SimConfig(), start=(0.0, 0.0, -5.0), on_ground=False)
    h = q.hover_thrust()
    cmd = [h * 1.001, h * 0.999, h, h]

    def one() -> None:
        q.step(cmd)
        q.measure()

    single = _rate(one, steps)
    rows = [_row("physics_1_vehicle", single, "steps/s", "Quadrotor.step + measure (scalar, 1 kHz step)")]
    for n in (64, 256):
        b = BatchQuadrotor([SimConfig(seed=i) for i in range(n)], np.tile([0.0, 0.0, -5.0], (n, 1)))
        c = np.tile(np.array(cmd)[:, None], (1, n))

        def batched(b=b, c=c) -> None:
            b.step(c)
            b.measure()

        r = _rate(batched, max(100, steps // 5)) * n
        rows.append(
            _row(
                f"physics_batched_N{n}",
                r,
                "vehicle-steps/s",
                f"BatchQuadrotor.step + measure, {n} vehicles (baseline: one scalar vehicle)",
                single,
            )
        )
    rows.extend(_rotorpy_rows(quick, single))
    return rows


def _rotorpy_rows(quick: bool, ours: float) -> list[dict]:
    try:
        import numpy as np
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        return [
            {
                "area": "batch",
                "name": "rotorpy_multirotor",
                "value": float("nan"),
                "unit": "steps/s",
                "note": "RotorPy not installed (pip install 'spgc-drone[bench]' for rotorpy==3.0.0)",
            }
        ]
    from importlib.metadata import PackageNotFoundError, version

    try:
        rotorpy_version = version("rotorpy")
    except PackageNotFoundError:  # importable but not installed as a distribution (a source checkout)
        rotorpy_version = "(version unknown)"
    vehicle = Multirotor(quad_params)
    state = {k: np.array(v, dtype=float) for k, v in vehicle.initial_state.items()}
    hover = state["rotor_speeds"].copy()
    control = {"cmd_motor_speeds": hover}
    holder = [state]

    def step() -> None:
        holder[0] = vehicle.step(holder[0], control, 1e-3)

    r = _rate(step, 100 if quick else 500)
    return [
        _row(
            "rotorpy_multirotor",
            r,
            "steps/s",
            f"RotorPy {rotorpy_version} Multirotor.step at 1 kHz (scipy RK45, aero on, Crazyflie parameters)",
        ),
        _row(
            "physics_1_vehicle_vs_rotorpy",
            ours,
            "steps/s",
            "one scalar vehicle, step + measure (baseline: RotorPy Multirotor.step, same run)",
            r,
        ),
    ]


def _closed_loop_rows(quick: bool) -> list[dict]:
    from sim.params import SimConfig
    from spgc_drone.control.config import default_config
    from spgc_drone.control.quad import SPGCQuadController
    from spgc_drone.evaluation.batch import BatchCase, run_batch
    from spgc_drone.harness import run_closed_loop
    from spgc_drone.planning.circle import CircleReference

    duration = 0.5 if quick else 2.0
    ref = CircleReference(t_hover=0.2, t_ramp=0.8)
    eps = (0.05, 0.05, 0.05)
    sim = SimConfig()
    steps = int(round(duration * sim.rate_hz))
    t0 = time.perf_counter()
    run_closed_loop(sim, SPGCQuadController(default_config(), eps, eps, sim.rate_hz), ref, duration, eps, eps)
    single = steps / (time.perf_counter() - t0)
    rows = [
        _row(
            "closed_loop_1_vehicle",
            single,
            "steps/s",
            "harness.run_closed_loop, SP-PGC + physics + sensors, scalar",
        )
    ]
    for n in (64, 256):
        cases = [BatchCase(SimConfig(seed=i), ref, duration, eps, eps) for i in range(n)]
        t0 = time.perf_counter()
        run_batch(cases, default_config(), batch_size=n)
        r = n * steps / (time.perf_counter() - t0)
        rows.append(
            _row(
                f"closed_loop_batched_N{n}",
                r,
                "vehicle-steps/s",
                f"evaluation.batch.run_batch, {n} cases at once (baseline: one case alone)",
                single,
            )
        )
        if n == 256:
            minutes = 1000 * 5000 / r / 60.0
            rows.append(
                _row(
                    "campaign_1000x5s_estimate",
                    minutes,
                    "min",
                    "1000 cases of 5 s at 1 kHz on one core at the N=256 rate (2 cores: about half)",
                )
            )
    return rows


def run(quick: bool = False) -> list[dict]:
    return _physics_rows(quick) + _closed_loop_rows(quick)


if __name__ == "__main__":
    for row in run(quick=False):
        print(row)
