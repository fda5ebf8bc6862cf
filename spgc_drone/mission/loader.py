"""load_mission(path): YAML text -> validated Mission, converting the declared frame to NED once."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import yaml

from sim.params import Disturbances, SimConfig
from sim.physics.wind import GustShape
from spgc_drone.control.config import PRESETS, ControllerConfig, controller_preset
from spgc_drone.mission.envelope import parse_envelope
from spgc_drone.mission.limits import (
    MAX_HOLD_S,
    MAX_LIMITS,
    check_connection,
    check_grid,
    check_sim,
    decode_text,
    obstacle_count,
    within_coordinates,
)
from spgc_drone.mission.nodes import (
    MissionError,
    as_float,
    as_floats,
    child,
    compose,
    convert,
    fail,
    from_node,
    items,
    line_of,
)
from spgc_drone.mission.schema import (
    SCHEMA_VERSION,
    Connection,
    ForestGenerator,
    Frame,
    LoggingSettings,
    Mission,
    MissionKind,
)
from spgc_drone.planning.minsnap import Limits
from spgc_drone.planning.planner import PlannerSettings
from spgc_drone.planning.world import WALL, Box, Cylinder, Sphere, World, random_world

TOP_KEYS = (
    "version",
    "name",
    "description",
    "kind",
    "frame",
    "seed",
    "world",
    "start",
    "goal",
    "waypoints",
    "eps",
    "d_q",
    "limits",
    "planner",
    "sim",
    "controller",
    "connection",
    "logging",
    "duration_hold",
    "max_flight_time",
    "arm",
    "envelope",
)
MODES = ("torque", "attitude", "baseline")
GUST_SHAPES = tuple(shape.value for shape in GustShape)


# -- frame conversion (ENU x east, y north, z up -> NED x north, y east, z down) --------------------------
def enu_to_ned(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


class _Frame:
    """Converts points, intervals and per-axis bounds from the mission frame."""

    def __init__(self, frame: Frame) -> None:
        self.enu = frame == Frame.ENU

    def point(self, p) -> np.ndarray:
        return enu_to_ned(p) if self.enu else np.asarray(p, float)

    def interval(self, lo, hi) -> tuple[np.ndarray, np.ndarray]:
        a, b = self.point(lo), self.point(hi)
        return np.minimum(a, b), np.maximum(a, b)

    def bounds(self, lo, hi) -> tuple[np.ndarray, np.ndarray]:
        """Per-axis (lower, upper) sizes: permuted, and swapped on z because z flips."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        if not self.enu:
            return lo, hi
        return np.array([lo[1], lo[0], hi[2]]), np.array([hi[1], hi[0], lo[2]])

    def sizes(self, s) -> np.ndarray:
        s = np.asarray(s, float)
        return np.array([s[1], s[0], s[2]]) if self.enu else s


def _index_lines(node: yaml.Node, key: str, out: dict[str, int], seen: set | None = None) -> None:
    seen = set() if seen is None else seen
    if id(node) in seen:  # an alias: its lines are the anchor's (and nested aliases would grow exponentially)
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            sub = f"{key}.{k.value}" if key else str(k.value)
            out[sub] = line_of(k)
            _index_lines(v, sub, out, seen)
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            out[f"{key}[{i}]"] = line_of(v)
            _index_lines(v, f"{key}[{i}]", out, seen)


def load_mission(path) -> Mission:
    """Read and validate a mission file. Raises MissionError (file, line, key, expected, found)."""
    path = Path(path)
    src = str(path)
    try:
        text = decode_text(src, path.read_bytes())
    except OSError as exc:
        raise MissionError(
            src, None, "", "a readable mission file", f"{type(exc).__name__}: {exc.strerror}"
        ) from exc
    return mission_from_text(text, src, default_name=path.stem)


def mission_from_text(text: str, source: str, default_name: str = "mission") -> Mission:
    """Validate a mission document given as YAML text; ``source`` names it in errors (a file, or a campaign case).

    Raises MissionError (source, line, key, expected, found), as ``load_mission`` does for a file.
    """
    src = source
    try:
        root = compose(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise MissionError(
            src, mark.line + 1 if mark else None, "", "valid YAML", str(getattr(exc, "problem", exc))
        ) from exc
    if root is None:
        raise MissionError(src, None, "", "a mission mapping", "an empty file")
    top = {name: (k, v) for name, k, v in items(root, src, "")}
    for name, (k, _) in top.items():
        if name not in TOP_KEYS:
            fail(src, k, name, "one of " + ", ".join(TOP_KEYS), f"unknown key '{name}'")
    lines: dict[str, int] = {}
    _index_lines(root, "", lines)

    def get(name: str):
        return top[name][1] if name in top else None

    def required(name: str) -> yaml.Node:
        if name not in top:
            fail(src, root, name, f"the required key '{name}'", "it missing")
        return top[name][1]

    version = convert(int, required("version"), src, "version")
    if version != SCHEMA_VERSION:
        fail(src, get("version"), "version", f"schema version {SCHEMA_VERSION}", str(version))
    name = convert(str, get("name"), src, "name") if get("name") else default_name
    description = convert(str, get("description"), src, "description") if get("description") else ""
    kind = convert(MissionKind, get("kind"), src, "kind") if get("kind") else MissionKind.QUADROTOR
    default_frame = Frame.PLANE if kind == MissionKind.ARM else None
    if get("frame") is None and default_frame is None:
        fail(src, root, "frame", "the required key 'frame' (ned or enu)", "it missing")
    frame = convert(Frame, get("frame"), src, "frame") if get("frame") else default_frame
    if kind == MissionKind.QUADROTOR and frame == Frame.PLANE:
        fail(src, get("frame"), "frame", "'ned' or 'enu' for a quadrotor mission")
    if kind == MissionKind.ARM and frame != Frame.PLANE:
        fail(src, get("frame"), "frame", "'plane' for an arm mission")
    fr = _Frame(frame)
    seed = convert(int, get("seed"), src, "seed") if get("seed") else 0
    dim = 2 if kind == MissionKind.ARM else 3

    sim = _sim(get("sim"), src, seed, fr)
    controller = _controller(get("controller"), src)
    d_q = as_float(get("d_q"), src, "d_q") if get("d_q") else (sim.vehicle.radius if dim == 3 else 0.0)
    if d_q < 0 or (dim == 3 and d_q == 0):
        fail(src, get("d_q"), "d_q", "a positive vehicle radius (m)", str(d_q))
    if dim == 3 and d_q != sim.vehicle.radius:  # one body: the plan's certificate must cover the simulated one
        fail(src, get("d_q"), "d_q", f"the vehicle's radius sim.vehicle.radius = {sim.vehicle.radius} m (set "
             "both to the same value; planner.margin adds clearance)", f"{d_q} m")
    envelope, eps_auto = _envelope(get("envelope"), get("eps"), src, sim.rate_hz, dim)
    if eps_auto or (kind == MissionKind.ARM and get("eps") is None):
        eps_lo = eps_hi = None  # the arm case carries its own bounds in its gains; auto: set by the search
    else:
        eps_lo, eps_hi = _eps(required("eps"), src, dim, fr)

    def point(name: str, node: yaml.Node) -> np.ndarray:
        return fr.point(as_floats(node, src, name, dim))

    start = point("start", get("start")) if get("start") else None
    goal = point("goal", get("goal")) if get("goal") else None
    wp_node = get("waypoints")
    if wp_node is not None and not isinstance(wp_node, yaml.SequenceNode):
        fail(src, wp_node, "waypoints", "a list of points")
    waypoints = (
        np.array([point(f"waypoints[{i}]", v) for i, v in enumerate(wp_node.value)]).reshape(-1, dim)
        if wp_node is not None
        else np.zeros((0, dim))
    )
    if kind == MissionKind.QUADROTOR:
        required("start")
        required("goal")
    keep = [p for p in (start, goal) if p is not None] + list(waypoints)
    world = (
        _world(
            required("world") if kind == MissionKind.QUADROTOR else get("world"),
            src,
            dim,
            fr,
            seed,
            np.array(keep).reshape(-1, dim),
        )
        if (get("world") or kind == MissionKind.QUADROTOR)
        else None
    )

    if world is not None:
        named = [("start", start, get("start")), ("goal", goal, get("goal"))]
        named += [(f"waypoints[{i}]", w, wp_node.value[i]) for i, w in enumerate(waypoints)]
        for key, p, node in named:
            if p is None:
                continue
            _check_point(src, key, node, p, world, d_q)
        if start is not None and goal is not None and len(waypoints) == 0 and np.allclose(start, goal):
            fail(src, get("goal"), "goal", "a goal different from start (use waypoints for a loop)")
        if eps_lo is not None:
            room = world.bounds_hi - world.bounds_lo - 2 * d_q
            with np.errstate(over="ignore"):
                ax = int(np.argmax(eps_lo + eps_hi - room))
                wide = eps_lo[ax] + eps_hi[ax] >= room[ax]
            if wide:
                fail(src, get("eps"), "eps", f"eps_lo + eps_hi smaller than the world box minus 2 d_q on every "
                     f"axis ({room[ax]:.3f} m on NED {'xyz'[ax]})", f"{eps_lo[ax]:.4g} + {eps_hi[ax]:.4g} m")

    limits = from_node(Limits, get("limits"), src, "limits") if get("limits") else Limits()
    for f in dataclasses.fields(Limits):
        if getattr(limits, f.name) <= 0:
            fail(
                src,
                child(get("limits"), f.name),
                f"limits.{f.name}",
                "a positive number",
                str(getattr(limits, f.name)),
            )
        if getattr(limits, f.name) > MAX_LIMITS[f.name]:
            fail(src, child(get("limits"), f.name), f"limits.{f.name}", f"at most {MAX_LIMITS[f.name]:g}",
                 f"{getattr(limits, f.name):g}")
    planner = (
        from_node(PlannerSettings, get("planner"), src, "planner") if get("planner") else PlannerSettings()
    )
    for f in dataclasses.fields(PlannerSettings):
        v = getattr(planner, f.name)
        if v < 0 or (v == 0 and f.name != "clearance"):
            fail(src, child(get("planner"), f.name), f"planner.{f.name}", "a positive number", str(v))
    if world is not None and kind == MissionKind.QUADROTOR:
        check_grid(src, get("planner"), planner, world)
    connection = (
        from_node(Connection, get("connection"), src, "connection") if get("connection") else Connection()
    )
    check_connection(src, get("connection"), connection)
    logging = (
        from_node(LoggingSettings, get("logging"), src, "logging") if get("logging") else LoggingSettings()
    )
    hold = as_float(get("duration_hold"), src, "duration_hold") if get("duration_hold") else 2.0
    if not 0 <= hold <= MAX_HOLD_S:
        fail(src, get("duration_hold"), "duration_hold", f"a time from 0 to {MAX_HOLD_S:.0f} s", f"{hold:g}")
    cap = as_float(get("max_flight_time"), src, "max_flight_time") if get("max_flight_time") else None
    if cap is not None and not (math.isfinite(cap) and cap > 0):
        fail(src, get("max_flight_time"), "max_flight_time", "a positive time (s)", str(cap))
    tmo = connection.telemetry_timeout
    if tmo is not None and not (math.isfinite(tmo) and tmo > 0):
        fail(src, child(get("connection"), "telemetry_timeout"), "connection.telemetry_timeout",
             "a positive time (s)", str(tmo))
    arm = get("arm")
    if arm is not None and kind != MissionKind.ARM:
        fail(
            src,
            top["arm"][0],
            "arm",
            "no 'arm' section in a quadrotor mission (set kind: arm)",
            "an arm section",
        )
    if kind == MissionKind.ARM and arm is None:
        fail(src, root, "arm", "the required key 'arm' for kind: arm", "it missing")
    return Mission(
        src,
        text,
        version,
        name,
        kind,
        frame,
        seed,
        world,
        start,
        goal,
        waypoints,
        eps_lo,
        eps_hi,
        d_q,
        limits,
        sim,
        controller,
        connection,
        logging,
        hold,
        planner,
        description,
        arm,
        lines,
        max_flight_time=cap,
        envelope=envelope,
        eps_auto=eps_auto,
    )


def _envelope(node: yaml.Node | None, eps: yaml.Node | None, src: str, rate_hz: float, dim: int):
    """(Envelope or None, eps_auto): ``eps: auto`` needs an envelope (quadrotor) to take its bound from."""
    envelope = parse_envelope(node, src, rate_hz) if node is not None else None
    auto = isinstance(eps, yaml.ScalarNode) and eps.value == "auto"
    if auto and (envelope is None or dim != 3):
        fail(src, eps, "eps", "a number, [3] or {lo, hi}; 'auto' needs an envelope section (quadrotor)")
    return envelope, auto


def _check_point(src: str, key: str, node: yaml.Node, p: np.ndarray, world: World, d_q: float) -> None:
    d, j = world.nearest(p[None])
    what = (
        "the world box wall"
        if j[0] == WALL
        else f"obstacle {int(j[0])} ({type(world.obstacles[j[0]]).__name__})"
    )
    shown = np.round(p, 3).tolist()
    if d[0] < 0:
        where = "outside the world box" if j[0] == WALL else f"inside {what} by {-d[0]:.3f} m"
        fail(
            src,
            node,
            key,
            "a point inside the world and outside every obstacle (NED " + str(shown) + ")",
            where,
        )
    if d[0] < d_q:
        fail(
            src,
            node,
            key,
            f"at least d_q = {d_q} m from every obstacle and wall",
            f"{d[0]:.3f} m from {what} (NED {shown})",
        )


def _eps(node: yaml.Node, src: str, dim: int, fr: _Frame) -> tuple[np.ndarray, np.ndarray]:
    """eps: a scalar, a per-axis list, or {lo: .., hi: ..} (each scalar or list); every entry > 0."""
    if isinstance(node, yaml.MappingNode):
        parts = {name: (k, v) for name, k, v in items(node, src, "eps")}
        for name, (k, _) in parts.items():
            if name not in ("lo", "hi"):
                fail(src, k, f"eps.{name}", "'lo' and 'hi'", f"unknown key '{name}'")
        for name in ("lo", "hi"):
            if name not in parts:
                fail(src, node, f"eps.{name}", f"the key '{name}'", "it missing")
        lo = np.array(as_floats(parts["lo"][1], src, "eps.lo", dim, broadcast=True))
        hi = np.array(as_floats(parts["hi"][1], src, "eps.hi", dim, broadcast=True))
        nodes = {"eps.lo": (parts["lo"][1], lo), "eps.hi": (parts["hi"][1], hi)}
    else:
        lo = hi = np.array(as_floats(node, src, "eps", dim, broadcast=True))
        nodes = {"eps": (node, lo)}
    for key, (n, v) in nodes.items():
        if not np.all(v > 0):
            fail(
                src,
                n,
                key,
                "positive bounds (m) on every axis (the safe set -eps_lo < e1 < eps_hi)",
                str(v.tolist()),
            )
    return fr.bounds(lo, hi) if dim == 3 else (lo, hi)


def _world(node: yaml.Node, src: str, dim: int, fr: _Frame, seed: int, keep: np.ndarray) -> World:
    parts = {name: (k, v) for name, k, v in items(node, src, "world")}
    for name, (k, _) in parts.items():
        if name not in ("bounds", "obstacles", "generator"):
            fail(src, k, f"world.{name}", "one of bounds, obstacles, generator", f"unknown key '{name}'")
    if "bounds" not in parts:
        fail(src, node, "world.bounds", "the key 'bounds' ({lo: [...], hi: [...]})", "it missing")
    bnode = parts["bounds"][1]
    b = {name: v for name, _, v in items(bnode, src, "world.bounds")}
    if set(b) != {"lo", "hi"}:
        fail(src, bnode, "world.bounds", "exactly the keys lo and hi", ", ".join(b) or "no keys")
    blo = within_coordinates(src, b["lo"], "world.bounds.lo", as_floats(b["lo"], src, "world.bounds.lo", dim))
    bhi = within_coordinates(src, b["hi"], "world.bounds.hi", as_floats(b["hi"], src, "world.bounds.hi", dim))
    if not all(h > lo for lo, h in zip(blo, bhi, strict=True)):
        fail(src, bnode, "world.bounds", "lo < hi on every axis", f"lo {list(blo)}, hi {list(bhi)}")
    wlo, whi = fr.interval(blo, bhi)
    obstacles: list = []
    if "obstacles" in parts:
        onode = parts["obstacles"][1]
        if not isinstance(onode, yaml.SequenceNode):
            fail(src, onode, "world.obstacles", "a list of obstacles")
        obstacle_count(src, onode, "world.obstacles", len(onode.value))
        obstacles = [_obstacle(v, src, f"world.obstacles[{i}]", dim, fr) for i, v in enumerate(onode.value)]
        for i, (o, v) in enumerate(zip(obstacles, onode.value, strict=True)):
            within_coordinates(src, v, f"world.obstacles[{i}]", np.concatenate(o.aabb()))
    if "generator" in parts:
        gnode = parts["generator"][1]
        if dim != 3:
            fail(src, gnode, "world.generator", "no generator in a 2-D (arm) world", "a generator")
        g = from_node(ForestGenerator, gnode, src, "world.generator")
        if g.type != "forest":
            fail(src, gnode, "world.generator.type", "'forest'", repr(g.type))
        for key in ("radius", "height", "sphere_radius"):
            lo, hi = getattr(g, key)
            if not 0 < lo <= hi:
                fail(
                    src,
                    child(gnode, key),
                    f"world.generator.{key}",
                    "a range [lo, hi] with 0 < lo <= hi",
                    f"[{lo}, {hi}]",
                )
        for key in ("n_cylinders", "n_boxes", "n_spheres"):
            if getattr(g, key) < 0:
                fail(src, gnode, f"world.generator.{key}", "a count >= 0", str(getattr(g, key)))
        obstacle_count(src, child(gnode, "n_cylinders"), "world.generator",
                       len(obstacles) + g.n_cylinders + g.n_boxes + g.n_spheres)
        half_lo, half_hi = fr.sizes(g.box_half_lo), fr.sizes(g.box_half_hi)
        if not (np.all(half_lo > 0) and np.all(half_hi >= half_lo)):
            fail(
                src,
                gnode,
                "world.generator.box_half_lo",
                "0 < box_half_lo <= box_half_hi on each axis",
                f"{list(g.box_half_lo)} / {list(g.box_half_hi)}",
            )
        gen = random_world(
            seed if g.seed is None else g.seed,
            wlo,
            whi,
            g.n_cylinders,
            g.n_boxes,
            g.radius,
            n_spheres=g.n_spheres,
            height_range=g.height,
            box_half_range=(tuple(half_lo), tuple(half_hi)),
            sphere_radius_range=g.sphere_radius,
            keep_clear=keep,
            clearance=g.clearance,
            keep_columns=np.asarray(keep[:2], float) if len(keep) >= 2 else None,
        )
        obstacles += list(gen.obstacles)
    return World(wlo, whi, tuple(obstacles))


OBSTACLE_KEYS = {
    "box": ("lo", "hi", "center", "size"),
    "sphere": ("center", "radius"),
    "cylinder": ("center", "radius", "z"),
}


def _obstacle(node: yaml.Node, src: str, key: str, dim: int, fr: _Frame):
    parts = {name: (k, v) for name, k, v in items(node, src, key)}
    if "type" not in parts:
        fail(src, node, f"{key}.type", "a type: box, sphere or cylinder", "no type")
    tnode = parts.pop("type")[1]
    kind = convert(str, tnode, src, f"{key}.type")
    if kind not in OBSTACLE_KEYS or (kind == "cylinder" and dim != 3):
        fail(src, tnode, f"{key}.type", "box, sphere or cylinder (cylinder in 3-D only)", repr(kind))
    for name, (k, _) in parts.items():
        if name not in OBSTACLE_KEYS[kind]:
            fail(
                src,
                k,
                f"{key}.{name}",
                f"one of {', '.join(OBSTACLE_KEYS[kind])} for a {kind}",
                f"unknown key '{name}'",
            )

    def need(name: str) -> yaml.Node:
        if name not in parts:
            fail(src, node, f"{key}.{name}", f"the key '{name}' for a {kind}", "it missing")
        return parts[name][1]

    def positive(name: str) -> float:
        v = as_float(need(name), src, f"{key}.{name}")
        if v <= 0:
            fail(src, parts[name][1], f"{key}.{name}", "a positive length (m)", str(v))
        return v

    conv = fr if dim == 3 else _Frame(Frame.PLANE)
    if kind == "box":
        if "lo" in parts or "hi" in parts:
            lo = as_floats(need("lo"), src, f"{key}.lo", dim)
            hi = as_floats(need("hi"), src, f"{key}.hi", dim)
        else:
            c = np.array(as_floats(need("center"), src, f"{key}.center", dim))
            s = np.array(as_floats(need("size"), src, f"{key}.size", dim, broadcast=True))
            if not np.all(s > 0):
                fail(src, parts["size"][1], f"{key}.size", "positive sizes (m)", str(s.tolist()))
            lo, hi = c - s / 2, c + s / 2
        if not all(h > lo_ for lo_, h in zip(lo, hi, strict=True)):
            fail(src, node, key, "a box with lo < hi on every axis", f"lo {list(lo)}, hi {list(hi)}")
        return Box(*conv.interval(lo, hi))
    if kind == "sphere":
        return Sphere(conv.point(as_floats(need("center"), src, f"{key}.center", dim)), positive("radius"))
    cxy = as_floats(need("center"), src, f"{key}.center", 2)
    r = positive("radius")
    z = as_floats(need("z"), src, f"{key}.z", 2)
    if not z[1] > z[0]:
        fail(src, parts["z"][1], f"{key}.z", "[z_lo, z_hi] with z_lo < z_hi", str(list(z)))
    a, b = conv.interval((cxy[0], cxy[1], z[0]), (cxy[0], cxy[1], z[1]))
    return Cylinder(a[:2], r, a[2], b[2])


def _sim(node: yaml.Node | None, src: str, seed: int, fr: _Frame) -> SimConfig:
    base = dataclasses.replace(SimConfig(), seed=seed)
    if node is None:
        return base
    cfg = from_node(SimConfig, node, src, "sim", base=base)
    check_sim(src, node, cfg)
    if not 10.0 <= cfg.rate_hz <= 10_000.0:  # the controller's sample time and the physics step
        fail(src, child(node, "rate_hz"), "sim.rate_hz", "a rate from 10 to 10000 Hz", f"{cfg.rate_hz:g}")
    if cfg.vehicle.mass <= 0 or cfg.vehicle.radius <= 0:
        fail(
            src,
            child(node, "vehicle"),
            "sim.vehicle",
            "positive mass and radius",
            f"{cfg.vehicle.mass}, {cfg.vehicle.radius}",
        )
    for i, g in enumerate(cfg.disturbances.gusts):
        if g.shape not in GUST_SHAPES:
            fail(src, node, f"sim.disturbances.gusts[{i}].shape", " or ".join(map(repr, GUST_SHAPES)),
                 repr(g.shape))
    if fr.enu:  # world-frame vectors of the disturbances; torques are body FRD and stay
        d = cfg.disturbances
        vec = lambda v: tuple(float(x) for x in fr.point(v))  # noqa: E731
        d = Disturbances(
            wind=vec(d.wind),
            gusts=tuple(dataclasses.replace(g, velocity=vec(g.velocity)) for g in d.gusts),
            pushes=tuple(dataclasses.replace(p, force=vec(p.force)) for p in d.pushes),
            payload=d.payload,
            mass_scale=d.mass_scale,
            inertia_scale=d.inertia_scale,
            motor_efficiency=d.motor_efficiency,
            motor_tau=d.motor_tau,
        )
        cfg = dataclasses.replace(cfg, disturbances=d)
    return cfg


def _controller(node: yaml.Node | None, src: str) -> ControllerConfig:
    if node is None:
        return ControllerConfig()
    parts = {name: v for name, _, v in items(node, src, "controller")}
    preset = "default"
    if "preset" in parts:
        preset = convert(str, parts["preset"], src, "controller.preset")
        if preset not in PRESETS:
            fail(src, parts["preset"], "controller.preset", " or ".join(repr(p) for p in PRESETS))
    cfg = from_node(ControllerConfig, node, src, "controller", base=controller_preset(preset))
    if cfg.mode not in MODES:
        fail(src, parts.get("mode"), "controller.mode", " or ".join(repr(m) for m in MODES), repr(cfg.mode))
    g = cfg.position
    checks = (
        (("position", "L2"), g.L2, 1.0, "every entry > 1 (Theorem 1 needs L2 - I > 0)"),
        (("position", "L1"), g.L1, 0.0, "every entry > 0 (P^-1 L1 must be positive definite)"),
        (("position", "gbar"), g.gbar, 0.0, "every entry > 0 (gbar must share the sign of g, Lemma 1)"),
        (("vehicle", "mass"), (cfg.vehicle.mass,), 0.0, "a positive mass (kg)"),
    )
    for path, values, floor, expected in checks:
        if any(v <= floor for v in values):
            found = str(list(values)) if len(values) > 1 else str(values[0])
            fail(src, child(node, *path), "controller." + ".".join(path), expected, found)
    return cfg
