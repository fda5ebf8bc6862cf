"""Planner benchmark: planning time (certificate included) as obstacles and world size grow, and narrow slots.

Each row gives the median or max wall time and, in the note, the process CPU time (every thread counted, so a
spinning BLAS pool shows there; on a loaded machine wall time grows with the load, CPU time does not).
Baselines are same-run: the 10-obstacle case for the growth rows, the 20 m world for the size rows, a wide
opening for the narrow slot, and a dense LAPACK solve of the same KKT system for the minimum-snap solve.
"""

from __future__ import annotations

import time

import numpy as np

EPS, D_Q = 0.05, 0.27


def _world(seed: int, n_obstacles: int, size: float):
    """A size x size x 5 m forest (NED), n_obstacles = 40 % pillars, 40 % blocks, 20 % balls; start and goal
    in opposite corners."""
    from spgc_drone.planning import random_world

    lo, hi = np.array([-size / 2, 0.0, -5.0]), np.array([size / 2, size, 0.0])
    start, goal = np.array([-size / 2 + 1, 1.0, -4.0]), np.array([size / 2 - 1, size - 1, -2.0])
    k = n_obstacles // 5
    dense = n_obstacles / size**2 > 0.2  # hundreds of obstacles in 20 m: smaller ones, or the world is a wall
    world = random_world(
        seed,
        lo,
        hi,
        2 * k,
        2 * k,
        radius_range=(0.1, 0.3) if dense else (0.2, 0.6),
        n_spheres=n_obstacles - 4 * k,
        height_range=(3.5, 5.0),
        box_half_range=((0.1, 0.1, 0.3), (0.4, 0.4, 1.0)) if dense else ((0.3, 0.3, 0.5), (1.5, 1.5, 2.0)),
        sphere_radius_range=(0.1, 0.4) if dense else (0.3, 1.0),
        keep_clear=np.array([start, goal]),
    )
    return world, start, goal


def _time(cases) -> tuple[np.ndarray, np.ndarray, int]:
    """Wall and CPU ms per (world, start, goal) plan, and how many were refused."""
    from spgc_drone.planning import PlanError, plan

    wall, cpu, refused = [], [], 0
    for world, start, goal in cases:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            plan(world, start, goal, EPS, EPS, D_Q)
        except PlanError:
            refused += 1
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return 1e3 * np.array(wall), 1e3 * np.array(cpu), refused


def _row(name, wall, cpu, refused, baseline=None, unit="ms", note="", stat=np.median):
    value = float(stat(wall))
    note = f"CPU {float(stat(cpu)):.1f} ms; {len(wall)} plans, {refused} refused" + (f"; {note}" if note else "")
    row = {"area": "planner", "name": name, "value": value, "unit": unit, "note": note}
    if baseline is not None:
        row["baseline"] = float(baseline)
        row["ratio"] = value / float(baseline)
    return row


def _slot(width: float):
    from spgc_drone.planning import Box, World

    c = 0.3
    world = World(np.array([0.0, -5.0, -4.0]), np.array([16.0, 5.0, 0.0]), (
        Box(np.array([7.0, -5.0, -4.0]), np.array([8.0, c - width / 2, 0.0])),
        Box(np.array([7.0, c + width / 2, -4.0]), np.array([8.0, 5.0, 0.0])),
    ))
    return world, np.array([2.0, 3.0, -2.0]), np.array([14.0, -3.0, -1.5])


def _kkt_rows(quick: bool) -> list[dict]:
    """The minimum-snap KKT system of a 20-segment corridor: sparse LU (what the planner does) vs dense LAPACK."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from spgc_drone.planning.minsnap import _constraints, _cost

    S = 20
    pts = np.cumsum(np.random.default_rng(0).uniform(0.5, 1.5, (S + 1, 3)), axis=0)
    T = np.ones(S)
    H = _cost(T).toarray()
    A, b = _constraints(pts[:, 0], T, np.zeros(S + 1, bool))
    kkt = np.block([[H, A.T], [A, np.zeros((A.shape[0], A.shape[0]))]])
    rhs = np.concatenate([np.zeros(H.shape[0]), b])
    sparse = sp.bmat([[sp.csc_matrix(H), sp.csc_matrix(A.T)], [sp.csc_matrix(A), None]], format="csc")
    n = 50 if quick else 200
    out = {}
    for name, solve in (("dense", lambda: np.linalg.solve(kkt, rhs)), ("sparse", lambda: spla.splu(sparse).solve(rhs))):
        solve()
        w, c = [], []
        for _ in range(n):
            t0, c0 = time.perf_counter(), time.process_time()
            solve()
            w.append(time.perf_counter() - t0)
            c.append(time.process_time() - c0)
        out[name] = (1e3 * np.median(w), 1e3 * np.median(c), 1e3 * np.max(w))
    d, s = out["dense"], out["sparse"]
    return [{"area": "planner", "name": f"min-snap KKT ({kkt.shape[0]} rows): sparse LU", "value": s[0],
             "unit": "ms", "baseline": d[0], "ratio": s[0] / d[0],
             "note": f"baseline dense LAPACK, default BLAS threads; CPU {s[1]:.2f} vs {d[1]:.2f} ms, "
                     f"max {s[2]:.2f} vs {d[2]:.2f} ms"}]


def run(quick: bool = False) -> list[dict]:
    n = 6 if quick else 20
    # The process's first plan imports what planning needs (scipy's ndimage and sparse, the QP fallback):
    # a row of its own, not the max of the plans that follow.
    first = _time([_world(n, 30, 20.0)])
    rows = [_row("first plan in this process (with the imports it still needs), 30 obstacles", *first,
                 baseline=100.0, note="once per process (the whole bench: other areas may have imported them "
                                      "already); the rows below are warm; baseline: the 100 ms max target")]
    base30 = _time([_world(seed, 30, 20.0) for seed in range(n)])
    rows.append(_row("plan 20x20x5 m, 30 obstacles: median", *base30, baseline=30.0, note="target 30 ms"))
    rows.append(_row("plan 20x20x5 m, 30 obstacles: max", *base30, baseline=100.0, note="target 100 ms", stat=np.max))
    growth = {k: _time([_world(seed, k, 20.0) for seed in range(n)]) for k in (10, 100, 300)}
    ref = float(np.median(growth[10][0]))
    for k in (10, 100, 300):
        rows.append(_row(f"plan 20 m, {k} obstacles: median", *growth[k], baseline=ref,
                         note="baseline: 10 obstacles, same run"))
    rows.append(_row("plan 20 m, 300 obstacles: median vs target", *growth[300], baseline=50.0,
                     note="target 50 ms"))
    rows.append(_row("plan 20 m, 300 obstacles: max vs target", *growth[300], baseline=120.0,
                     note="target 120 ms", stat=np.max))
    sizes = {s: _time([_world(seed, int(30 * (s / 20.0) ** 2), s) for seed in range(max(3, n // 4))])
             for s in (20.0, 50.0, 100.0)}
    ref = float(np.median(sizes[20.0][0]))
    for s in (20.0, 50.0, 100.0):
        rows.append(_row(f"plan {s:.0f} m, {int(30 * (s / 20) ** 2)} obstacles: median", *sizes[s], baseline=ref,
                         note="30 per 400 m^2 at every size; baseline: 20 m world, same run"))
    need = 2 * EPS + 2 * (D_Q + 0.03)
    wide = _time([_slot(1.1)] * 3)
    narrow = _time([_slot(1.05 * need)] * 3)
    rows.append(_row(f"slot {1.05 * need:.3f} m (5 % over need): median", *narrow,
                     baseline=float(np.median(wide[0])), note="baseline: a 1.1 m slot, same run; target 1 s"))
    rows += _kkt_rows(quick)
    return rows
