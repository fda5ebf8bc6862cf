"""``spgc envelope MISSION.yaml``: the smallest eps no case found in the mission's envelope breaks.

``--map A,B`` instead draws where the guarantee ends over two factors (spgc_drone.evaluation.envelope_map).
"""

from __future__ import annotations

import math
import sys
import time

from spgc_drone.commands.flags import positive_int, positive_number


def register(subparsers) -> None:
    p = subparsers.add_parser("envelope", help="the attainable bound: falsification search of the mission's "
                              "disturbance envelope (and two-factor maps of where the guarantee ends)")
    p.add_argument("mission", help="mission YAML file with an envelope section")
    p.add_argument("--budget", type=positive_int, default=None, help="flights per method (default: the "
                   "mission's envelope.search.budget)")
    p.add_argument("--seed", type=int, default=None, help="search seed (default: envelope.search.seed)")
    p.add_argument("--method", choices=["de", "random"], default=None,
                   help="de: differential evolution and random sampling on the same budget; random: only the latter")
    p.add_argument("--no-save", action="store_true", help="do not write the bound for `eps: auto` to reuse")
    p.add_argument("--check", action="store_true",
                   help="a fresh search (--seed, default the mission's seed + 1) at the bound saved for eps: auto: "
                        "exit 0 if no case found breaks it, 1 if one does")
    p.add_argument("--map", metavar="A,B", default=None,
                   help="a two-factor map instead: gust,motor_tau | noise,control_rate | mass,gust")
    p.add_argument("--grid", type=positive_int, default=7, help="--map: cells per factor (default 7)")
    p.add_argument("--per-cell", type=positive_int, default=4,
                   help="--map: flights per cell (gust time and heading drawn; the worst counts; default 4)")
    p.add_argument("--duration", type=positive_number, default=None,
                   help="--map: seconds of the track per flight (default 6)")
    p.add_argument("--eps", type=positive_number, default=None, help="--map: the bound (default: the mission's)")
    p.add_argument("-o", "--output", default=None, help="--map: the PNG to write (default .readme/map_A_B.png)")
    p.set_defaults(func=envelope)


def _say(text: str) -> None:
    print(text, flush=True)


def envelope(args) -> int:
    from spgc_drone.mission import MissionError, load_mission
    from spgc_drone.planning import PlanError

    try:
        mission = load_mission(args.mission)
    except (MissionError, OSError) as exc:
        print(f"spgc envelope: {exc}", file=sys.stderr)
        return 2
    try:
        if args.map:
            return _map(args, mission)
        if mission.envelope is None:
            print(f"spgc envelope: {mission.path}: no 'envelope' section (see missions/README.md)", file=sys.stderr)
            return 2
        return _check(args, mission) if args.check else _bound(args, mission)
    except PlanError as exc:
        print(f"spgc envelope: {exc}", file=sys.stderr)
        return 3


def describe(env) -> str:
    g = env.gust
    rates = "/".join(f"{r:g}" for r in env.control_rate_hz)
    return (f"wind {_r(env.wind.speed)} m/s, gust {_r(g.speed)} m/s at {_r(g.rate)} m/s^2 ({', '.join(g.shapes)}; "
            f"elevation {_r(g.elevation_deg)} deg), mass x{_r(env.mass_scale)}, payload {_r(env.payload)} kg, "
            f"motor lag {_r(tuple(1e3 * x for x in env.motor_tau))} ms, noise {_r(env.noise_scale)}x the paper's, "
            f"control {rates} Hz")


def _r(pair) -> str:
    lo, hi = pair
    return f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"


def _bound(args, mission) -> int:
    from spgc_drone.evaluation.envelope import attainable_bound, save_bound

    env = mission.envelope
    _say(f"envelope of {mission.name}: {describe(env)}")
    t0 = time.perf_counter()
    res = attainable_bound(mission, budget=args.budget, seed=args.seed, method=args.method, progress=_say)
    first = res.rounds[0]
    _say("")
    _say(f"{'search':<10}{'flights':>8}  {'worst max|e| x / y / z (mm)':>28}  {'best (x eps)':>12}  at eps (mm)")
    for r in res.rounds:
        for name, m in r.methods.items():
            w = m.worst_axis() * 1e3
            _say(f"{name:<10}{len(m.flown):>8}  {w[0]:>8.2f} /{w[1]:>7.2f} /{w[2]:>7.2f}  "
                 f"{m.best_score(r.eps):>12.3f}  {r.eps[0] * 1e3:.1f}")
    de, rnd = first.methods.get("de"), first.methods.get("random")
    if de is not None and rnd is not None:
        _say(f"optimiser against random sampling on the same budget: worst max|e| {de.worst_axis().max() * 1e3:.2f}"
             f" against {rnd.worst_axis().max() * 1e3:.2f} mm")
    _say("")
    _say("closest case (the largest max|e| of any flight):")
    c = res.closest.case
    rows = [("steady wind", f"{c.wind_speed:.2f} m/s from heading {math.degrees(c.wind_heading):.0f} deg"),
            ("gust", f"{c.gust_speed:.2f} m/s {c.gust_shape}, rate {c.gust_rate:.2f} m/s^2 (rise "
                     f"{c.gust_duration():.2f} s), heading {math.degrees(c.gust_heading):.0f} deg, elevation "
                     f"{c.gust_elevation_deg:.0f} deg, at {c.gust_t:.2f} s"),
            ("mass", f"x{c.mass_scale:.3f}"), ("payload", f"{c.payload:.3f} kg at {c.payload_t:.2f} s"),
            ("motor lag", f"{c.motor_tau * 1e3:.1f} ms"), ("sensor noise", f"{c.noise_scale:.2f}x the paper's"),
            ("control rate", f"{c.control_rate_hz:g} Hz"), ("sensor seed", str(c.sensor_seed)),
            ("max|e| x / y / z", " / ".join(f"{x * 1e3:.2f}" for x in res.closest.max_abs_e) + " mm"
             + ("  (lost control)" if res.closest.lost else ""))]
    for k, v in rows:
        _say(f"  {k:<18}{v}")
    _say("")
    wall = time.perf_counter() - t0
    flights = sum(len(r.flown) for r in res.rounds)
    if res.lost:
        _say(f"no finite bound: a flight in the envelope lost control ({flights} flights, {wall:.0f} s)")
        return 1
    _say(f"attainable bound: eps = (1 + {res.margin:g}) x {res.worst_axis.max() * 1e3:.2f} mm = {res.eps * 1e3:.2f} "
         f"mm on every axis ({flights} flights of {' / '.join(f'{d:.1f}' for d in res.durations)} s by round, "
         f"{wall:.0f} s wall)")
    if not args.no_save:
        _say(f"saved for eps: auto: {save_bound(mission, res)}")
    return 0


def _map(args, mission) -> int:
    from spgc_drone.evaluation.envelope_map import FACTOR_PAIRS, draw_map, run_map

    pair = tuple(args.map.split(","))
    if pair not in FACTOR_PAIRS:
        print(f"spgc envelope: --map: expected one of {', '.join(','.join(p) for p in FACTOR_PAIRS)}, found "
              f"{args.map!r}", file=sys.stderr)
        return 2
    out = args.output or f".readme/map_{pair[0]}_{pair[1]}.png"
    result = run_map(mission, pair, grid=args.grid, per_cell=args.per_cell, duration=args.duration or 6.0,
                     eps=args.eps, seed=args.seed or 0, progress=_say)
    draw_map(result, out)
    _say(result.table())
    _say(f"map: {out}")
    return 0


def _check(args, mission) -> int:
    from spgc_drone.evaluation.envelope import cache_path, falsify, resolve_eps, target_for

    if not cache_path(mission).exists():
        print(f"spgc envelope: --check: no bound saved for this mission text ({cache_path(mission)}); run "
              "spgc envelope first", file=sys.stderr)
        return 2
    s = mission.envelope.search
    resolved = resolve_eps(mission, progress=_say)
    eps = float(resolved.eps_hi[0])
    seed = s.seed + 1 if args.seed is None else args.seed
    budget = args.budget or s.budget
    target = target_for(resolved, eps, s.duration)
    _say(f"fresh search at eps {eps * 1e3:.2f} mm (plan and barrier at that bound): {budget} flights per method, "
         f"seed {seed}, {target.duration:.1f} s of the track per flight")
    res = falsify(target, mission.envelope, budget, seed, args.method or s.method, _say)
    for name, m in res.methods.items():
        w = m.worst_axis() * 1e3
        _say(f"{name:<10}{len(m.flown):>6} flights  worst max|e| {w[0]:.2f} / {w[1]:.2f} / {w[2]:.2f} mm  "
             f"closest {m.best_score(target.eps):.3f} x eps")
    worst = res.closest().score(target.eps)
    verdict = "no case found breaks the bound" if worst < 1.0 else "a case breaks the bound"
    _say(f"check: {verdict} (closest {worst:.3f} x eps over {len(res.flown)} flights)")
    return 0 if worst < 1.0 else 1
