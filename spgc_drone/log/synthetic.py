"""A synthetic run written through the real Recorder: for tests, benchmarks and trying the tools.

Not a simulation: the reference is a circle, the "flown" position is the reference plus a small smooth
error, and faults can be injected (a bound violation, a collision, a failsafe) at chosen times. The events
are a whole flight's (armed, phases capture -> track -> hold, landed, disarmed, ``flight end: complete``)
unless ``flight_end`` is None (a run that was cut short).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spgc_drone.log import events as ev
from spgc_drone.log.recorder import Recorder


@dataclass(frozen=True)
class SyntheticRun:
    path: Path
    t: np.ndarray
    p_d: np.ndarray
    p: np.ndarray
    e1: np.ndarray
    eps: float
    mavlink_in: list[tuple[float, bytes]]
    mavlink_out: list[tuple[float, bytes]]


WORLD = {
    "bounds_lo": [-6.0, -6.0, -8.0],
    "bounds_hi": [6.0, 6.0, 0.0],
    "obstacles": [
        {"type": "cylinder", "center_xy": [0.0, 0.0], "radius": 1.0, "z_lo": -8.0, "z_hi": 0.0},
        {"type": "box", "lo": [3.5, 3.5, -8.0], "hi": [5.0, 5.0, 0.0]},
        {"type": "sphere", "center": [-4.0, 4.0, -3.0], "radius": 0.7},
    ],
}


def _frames(n: int, rng: np.random.Generator) -> tuple[list[bytes], list[bytes]]:
    from pymavlink.dialects.v20 import common as mav

    sim = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    comp = mav.MAVLink(None, srcSystem=1, srcComponent=191)
    ins, outs = [], []
    for k in range(n):
        ins.append(
            bytes(
                sim.highres_imu_encode(k * 1000, *rng.normal(size=9).tolist(), 1013.0, 0.0, 0.0, 20.0, 0xFFFF, 0).pack(
                    sim
                )
            )
        )
        outs.append(
            bytes(comp.set_actuator_control_target_encode(k * 1000, 0, 1, 1, rng.uniform(-1, 1, 8).tolist()).pack(comp))
        )
    return ins, outs


def write_synthetic_run(
    log_dir: str | Path,
    duration: float = 3.0,
    rate_hz: float = 1000.0,
    *,
    m: int = 3,
    eps: float = 0.05,
    violation_at: float | None = None,
    collision_at: float | None = None,
    failsafe_at: float | None = None,
    mavlink: bool = True,
    seed: int = 0,
    name: str = "synthetic",
    window: tuple[float, float] | None = None,
    flight_end: str | None = "complete",
    world: dict | None = None,
    compression: str | None = None,
) -> SyntheticRun:
    """Write one run; returns its file and the exact arrays that went in (for round-trip checks).
    ``compression``: the recorder's chunk compression (None: its default)."""
    rng = np.random.default_rng(seed)
    world = WORLD if world is None else world
    n = int(round(duration * rate_hz))
    t = np.arange(n) / rate_hz
    w = 0.5
    circle = np.column_stack([3.0 * np.cos(w * t), 3.0 * np.sin(w * t), -2.0 - 0.1 * t])
    p_d = circle[:, :m]
    e_true = 0.3 * eps * np.column_stack([np.sin(1.3 * t + k) for k in range(m)])
    if violation_at is not None:
        hit = (t >= violation_at) & (t < violation_at + 0.02)
        e_true[hit, 0] = 1.6 * eps
    p = p_d + e_true
    e1 = e_true + rng.normal(scale=1e-3, size=e_true.shape)
    collision = np.zeros(n, dtype=bool)
    min_distance = 0.5 + 0.2 * np.cos(t)
    if collision_at is not None:
        hit = (t >= collision_at) & (t < collision_at + 0.05)
        collision[hit] = True
        min_distance[hit] = -0.01
    ins, outs = _frames(n, rng) if mavlink else ([], [])
    t0, t1 = window if window is not None else (0.1 * duration, 0.9 * duration)
    meta = {
        "name": name,
        "kind": "arm" if m == 2 else "quadrotor",
        "seed": seed,
        "eps_lo": [eps] * m,
        "eps_hi": [eps] * m,
        "d_q": 0.27,
        "world": world,
        "code_revision": "synthetic",
        "mission_text": f"# synthetic mission\nname: {name}\nseed: {seed}\n",
    }
    eps_v = np.full(m, eps)
    k_v = np.full(m, 4.0 * eps)
    zeros = np.zeros(m)
    options = {} if compression is None else {"compression": compression}
    with Recorder.create(log_dir, name, meta, **options) as rec:
        rec.event(0.0, "info", ev.ARMED)
        rec.event(0.0, "info", ev.TOOK_OFF)
        path_points = circle[:: max(1, n // 200)]
        k_path = np.full(path_points.shape, 4.0 * eps)
        rec.scene(0.0, world, path_points, (k_path, k_path))
        started = ended = False
        for k in range(n):
            tk = float(t[k])
            if not started and tk >= t0:
                rec.event(tk, "info", ev.TRACKING_START)
                rec.event(tk, "debug", f"{ev.PHASE}: capture -> track")
                started = True
            if not ended and tk >= t1:
                rec.event(tk, "info", ev.TRACKING_END)
                rec.event(tk, "debug", f"{ev.PHASE}: track -> hold")
                ended = True
            if failsafe_at is not None and abs(tk - failsafe_at) < 0.5 / rate_hz:
                rec.event(tk, "error", f"{ev.FAILSAFE}: offboard signal lost")
            if collision_at is not None and abs(tk - collision_at) < 0.5 / rate_hz:
                rec.event(tk, "error", f"{ev.COLLISION}: vehicle hit obstacle 0")
            if mavlink:
                rec.mavlink(tk, "in", ins[k])
            margin = np.minimum(e1[k] + eps_v, eps_v - e1[k])
            rec.signal(
                "/control/position",
                tk,
                e1=e1[k],
                e2=zeros,
                P=np.ones(m),
                z=zeros,
                z_dot=zeros,
                u=p_d[k] * 0.1,
                du=zeros,
                x2dot_0=zeros,
                u_0=zeros,
                eps_lo=eps_v,
                eps_hi=eps_v,
                violation=bool(np.any(margin <= 0)),
                margin=margin,
            )
            rec.signal("/reference", tk, p_d=p_d[k], v_d=zeros, a_d=zeros, j_d=zeros)
            rec.signal("/tube", tk, k_lo=k_v, k_hi=k_v)
            rec.signal(
                "/truth",
                tk,
                p=p[k],
                v=zeros,
                q=np.array([1.0, 0.0, 0.0, 0.0]),
                w=np.zeros(3),
                min_distance=float(min_distance[k]),
                collision=bool(collision[k]),
            )
            if m == 3:
                rec.pose(tk, p[k], (1.0, 0.0, 0.0, 0.0))
            if mavlink:
                rec.mavlink(tk, "out", outs[k])
        rec.event(float(t[-1]), "info", ev.LANDED)
        if flight_end is not None:
            rec.event(float(t[-1]), "info", ev.DISARMED)
            rec.event(float(t[-1]), "info", f"{ev.FLIGHT_END}: {flight_end}: synthetic run")
        path = rec.path
    return SyntheticRun(
        path,
        t,
        p_d,
        p,
        e1,
        eps,
        list(zip(t.tolist(), ins, strict=False)),
        list(zip(t.tolist(), outs, strict=False)),
    )
