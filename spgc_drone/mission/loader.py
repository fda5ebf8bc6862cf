"""load_mission(path): YAML text -> validated Mission, converting the declared frame to NED once."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sim.params import Disturbances, SimConfig
from sim.physics.wind import GustShape
from spgc_drone.control.config import PRESETS, ControllerConfig, ControlMode, controller_preset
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
from spgc_drone.planning.tvbound import CorridorBound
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
    "bound",
)
MODES = tuple(mode.value for mode in ControlMode)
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
            _put_line(out, sub, k)
            _index_lines(v, sub, out, seen)
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            _put_line(out, f"{key}[{i}]", v)
            _index_lines(v, f"{key}[{i}]", out, seen)


def _put_line(out: dict[str, int], key: str, node: yaml.Node) -> None:
    line = line_of(node)
    if line is not None:  # a composed node always has its mark
        out[key] = line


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

    Raises MissionError (source, line, key, expected, found), as ``load_mission`` does for a file. The sections
    are checked in document order of dependence (header, sim, controller, body, world, settings), so the first
    error a file has is the one reported.
    """
    doc = _Document(text, source)
    version, name, description, kind, frame, seed = _header(doc, default_name)
    fr = _Frame(frame)
    dim = 2 if kind == MissionKind.ARM else 3
    src = doc.src
    sim = _sim(doc.get("sim"), src, seed, fr)
    controller = _controller(doc.get("controller"), src)
    d_q = _d_q(doc, sim, dim)
    envelope, eps_auto = _envelope(doc.get("envelope"), doc.get("eps"), src, sim.rate_hz, dim)
    if eps_auto or (kind == MissionKind.ARM and doc.get("eps") is None):
        eps_lo = eps_hi = None  # the arm case carries its own bounds in its gains; auto: set by the search
    else:
        eps_lo, eps_hi = _eps(doc.required("eps"), src, dim, fr)
    start, goal, waypoints = _points(doc, kind, fr, dim)
    world = None
    if doc.get("world") or kind == MissionKind.QUADROTOR:
        keep = [p for p in (start, goal) if p is not None] + list(waypoints)
        world = _world(doc.required("world"), src, dim, fr, seed, np.array(keep).reshape(-1, dim))
        _check_in_world(doc, world, start, goal, waypoints, d_q, eps_lo, eps_hi)
    limits = _limits(doc)
    planner = _planner(doc, world, kind)
    connection = doc.section(Connection, "connection")
    check_connection(src, doc.get("connection"), connection, sim.rate_hz)
    logging = doc.section(LoggingSettings, "logging")
    hold, cap = _times(doc, connection)
    arm = _arm(doc, kind)
    bound = _bound(doc.get("bound"), src, kind, eps_lo)
    return Mission(src, text, version, name, kind, frame, seed, world, start, goal, waypoints, eps_lo, eps_hi,
                   d_q, limits, sim, controller, connection, logging, hold, planner, description, arm,
                   doc.lines, max_flight_time=cap, envelope=envelope, eps_auto=eps_auto, bound=bound)


class _Document:
    """A mission document's top-level keys (key node, value node), with its source name for errors."""

    def __init__(self, text: str, source: str) -> None:
        self.src = src = source
        try:
            root = compose(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            raise MissionError(
                src, mark.line + 1 if mark else None, "", "valid YAML", str(getattr(exc, "problem", exc))
            ) from exc
        if root is None:
            raise MissionError(src, None, "", "a mission mapping", "an empty file")
        self.root: yaml.Node = root
        self.top = {name: (k, v) for name, k, v in items(root, src, "")}
        for name, (k, _) in self.top.items():
            if name not in TOP_KEYS:
                fail(src, k, name, "one of " + ", ".join(TOP_KEYS), f"unknown key '{name}'")
        self.lines: dict[str, int] = {}
        _index_lines(root, "", self.lines)

    def get(self, name: str) -> yaml.Node | None:
        return self.top[name][1] if name in self.top else None

    def required(self, name: str) -> yaml.Node:
        if name not in self.top:
            fail(self.src, self.root, name, f"the required key '{name}'", "it missing")
        return self.top[name][1]

    def section(self, cls, name: str):
        """A section mapped onto its dataclass ``cls``, or ``cls()`` when absent (or empty)."""
        node = self.get(name)
        return from_node(cls, node, self.src, name) if node else cls()

    def optional(self, tp, name: str, default):
        """The key converted to ``tp``, or ``default`` when absent (or empty)."""
        node = self.get(name)
        return convert(tp, node, self.src, name) if node else default


def _header(doc: _Document, default_name: str) -> tuple[int, str, str, MissionKind, Frame, int]:
    """version, name, description, kind, frame (checked against the kind) and seed."""
    src = doc.src
    version = convert(int, doc.required("version"), src, "version")
    if version != SCHEMA_VERSION:
        fail(src, doc.get("version"), "version", f"schema version {SCHEMA_VERSION}", str(version))
    name = doc.optional(str, "name", default_name)
    description = doc.optional(str, "description", "")
    kind = doc.optional(MissionKind, "kind", MissionKind.QUADROTOR)
    default_frame = Frame.PLANE if kind == MissionKind.ARM else None
    if doc.get("frame") is None and default_frame is None:
        fail(src, doc.root, "frame", "the required key 'frame' (ned or enu)", "it missing")
    frame = doc.optional(Frame, "frame", default_frame)
    if kind == MissionKind.QUADROTOR and frame == Frame.PLANE:
        fail(src, doc.get("frame"), "frame", "'ned' or 'enu' for a quadrotor mission")
    if kind == MissionKind.ARM and frame != Frame.PLANE:
        fail(src, doc.get("frame"), "frame", "'plane' for an arm mission")
    seed = doc.optional(int, "seed", 0)
    return version, name, description, kind, frame, seed


def _d_q(doc: _Document, sim: SimConfig, dim: int) -> float:
    """The vehicle radius the certificate uses: the simulated body's own (one body, one radius)."""
    src, node = doc.src, doc.get("d_q")
    d_q = as_float(node, src, "d_q") if node else (sim.vehicle.radius if dim == 3 else 0.0)
    if d_q < 0 or (dim == 3 and d_q == 0):
        fail(src, node, "d_q", "a positive vehicle radius (m)", str(d_q))
    if dim == 3 and d_q != sim.vehicle.radius:  # one body: the plan's certificate must cover the simulated one
        fail(src, node, "d_q", f"the vehicle's radius sim.vehicle.radius = {sim.vehicle.radius} m (set "
             "both to the same value; planner.margin adds clearance)", f"{d_q} m")
    return d_q


def _points(doc: _Document, kind: MissionKind, fr: _Frame, dim: int):
    """start, goal (None when absent) and the waypoints (K, dim), in NED."""
    src = doc.src

    def point(name: str, node: yaml.Node) -> np.ndarray:
        return fr.point(as_floats(node, src, name, dim))

    start_node, goal_node = doc.get("start"), doc.get("goal")
    start = point("start", start_node) if start_node else None
    goal = point("goal", goal_node) if goal_node else None
    wp_node = doc.get("waypoints")
    if wp_node is not None and not isinstance(wp_node, yaml.SequenceNode):
        fail(src, wp_node, "waypoints", "a list of points")
    waypoints = np.zeros((0, dim))
    if wp_node is not None:
        waypoints = np.array([point(f"waypoints[{i}]", v) for i, v in enumerate(wp_node.value)]).reshape(-1, dim)
    if kind == MissionKind.QUADROTOR:
        doc.required("start")
        doc.required("goal")
    return start, goal, waypoints


def _check_in_world(doc: _Document, world: World, start, goal, waypoints, d_q: float, eps_lo, eps_hi) -> None:
    """Every point clear of the obstacles by d_q, start != goal, and a safe set that fits in the world box."""
    src = doc.src
    wp_node = doc.get("waypoints")
    wp_nodes = wp_node.value if isinstance(wp_node, yaml.SequenceNode) else []
    named = [("start", start, doc.get("start")), ("goal", goal, doc.get("goal"))]
    named += [(f"waypoints[{i}]", w, wp_nodes[i]) for i, w in enumerate(waypoints)]
    for key, p, node in named:
        if p is not None:
            _check_point(src, key, node, p, world, d_q)
    if start is not None and goal is not None and len(waypoints) == 0 and np.allclose(start, goal):
        fail(src, doc.get("goal"), "goal", "a goal different from start (use waypoints for a loop)")
    if eps_lo is None:
        return
    room = world.bounds_hi - world.bounds_lo - 2 * d_q
    with np.errstate(over="ignore"):
        ax = int(np.argmax(eps_lo + eps_hi - room))
        wide = eps_lo[ax] + eps_hi[ax] >= room[ax]
    if wide:
        fail(src, doc.get("eps"), "eps", f"eps_lo + eps_hi smaller than the world box minus 2 d_q on every "
             f"axis ({room[ax]:.3f} m on NED {'xyz'[ax]})", f"{eps_lo[ax]:.4g} + {eps_hi[ax]:.4g} m")


def _limits(doc: _Document) -> Limits:
    src, node = doc.src, doc.get("limits")
    limits = doc.section(Limits, "limits")
    for f in dataclasses.fields(Limits):
        value = getattr(limits, f.name)
        if value <= 0:
            fail(src, child(node, f.name), f"limits.{f.name}", "a positive number", str(value))
        if value > MAX_LIMITS[f.name]:
            fail(src, child(node, f.name), f"limits.{f.name}", f"at most {MAX_LIMITS[f.name]:g}", f"{value:g}")
    return limits


def _planner(doc: _Document, world: World | None, kind: MissionKind) -> PlannerSettings:
    src, node = doc.src, doc.get("planner")
    planner = doc.section(PlannerSettings, "planner")
    for f in dataclasses.fields(PlannerSettings):
        v = getattr(planner, f.name)
        if v < 0 or (v == 0 and f.name != "clearance"):
            fail(src, child(node, f.name), f"planner.{f.name}", "a positive number", str(v))
    if world is not None and kind == MissionKind.QUADROTOR:
        check_grid(src, node, planner, world)
    return planner


def _times(doc: _Document, connection: Connection) -> tuple[float, float | None]:
    """duration_hold, max_flight_time (None: the default) and positive connection timeouts."""
    src, hold_node, cap_node = doc.src, doc.get("duration_hold"), doc.get("max_flight_time")
    hold = as_float(hold_node, src, "duration_hold") if hold_node else 2.0
    if not 0 <= hold <= MAX_HOLD_S:
        fail(src, hold_node, "duration_hold", f"a time from 0 to {MAX_HOLD_S:.0f} s", f"{hold:g}")
    cap = as_float(cap_node, src, "max_flight_time") if cap_node else None
    if cap is not None and not (math.isfinite(cap) and cap > 0):
        fail(src, cap_node, "max_flight_time", "a positive time (s)", str(cap))
    for key in ("telemetry_timeout", "measurement_timeout"):
        tmo = getattr(connection, key)
        if tmo is not None and not (math.isfinite(tmo) and tmo > 0):
            fail(src, child(doc.get("connection"), key), f"connection.{key}", "a positive time (s)", str(tmo))
    return hold, cap


def _arm(doc: _Document, kind: MissionKind) -> yaml.Node | None:
    """The raw ``arm`` section: required for kind arm, refused otherwise."""
    arm = doc.get("arm")
    if arm is not None and kind != MissionKind.ARM:
        fail(doc.src, doc.top["arm"][0], "arm", "no 'arm' section in a quadrotor mission (set kind: arm)",
             "an arm section")
    if kind == MissionKind.ARM and arm is None:
        fail(doc.src, doc.root, "arm", "the required key 'arm' for kind: arm", "it missing")
    return arm


BOUND_EXPECTED = "'constant' or 'corridor', or {type: corridor, rate: m/s > 0, window: s > 0, eps_max: m}"


def _bound(node: yaml.Node | None, src: str, kind: MissionKind, eps_lo) -> CorridorBound | None:
    """``bound``: constant (eps all along, the default) or corridor (eps(t) from the planner's k(t), eps the floor)."""
    if node is None or (isinstance(node, yaml.ScalarNode) and node.value == "constant"):
        return None
    if isinstance(node, yaml.ScalarNode):
        if node.value != "corridor":
            fail(src, node, "bound", BOUND_EXPECTED)
        values: dict[str, float] = {}
    else:
        parts = {name: (k, v) for name, k, v in items(node, src, "bound")}
        if "type" not in parts or parts["type"][1].value != "corridor":
            fail(src, parts["type"][1] if "type" in parts else node, "bound.type", "'corridor'")
        values = {}
        for name, (k, v) in parts.items():
            if name == "type":
                continue
            if name not in ("rate", "window", "eps_max"):
                fail(src, k, f"bound.{name}", BOUND_EXPECTED, f"unknown key '{name}'")
            values[name] = as_float(v, src, f"bound.{name}")
            if values[name] <= 0.0:
                fail(src, v, f"bound.{name}", "a positive number")
        if eps_lo is not None and "eps_max" in values and values["eps_max"] < float(np.max(eps_lo)):
            fail(src, parts["eps_max"][1], "bound.eps_max", "at least eps (the bound's floor)")
    if kind != MissionKind.QUADROTOR:
        fail(src, node, "bound", "'constant': a corridor bound needs the planner's corridor (kind quadrotor)")
    return CorridorBound(**values)


def _envelope(node: yaml.Node | None, eps: yaml.Node | None, src: str, rate_hz: float, dim: int):
    """(Envelope or None, eps_auto): ``eps: auto`` needs an envelope (quadrotor) to take its bound from."""
    envelope = parse_envelope(node, src, rate_hz) if node is not None else None
    auto = isinstance(eps, yaml.ScalarNode) and eps.value == "auto"
    if auto and (envelope is None or dim != 3):
        fail(src, eps, "eps", "a number, [3] or {lo, hi}; 'auto' needs an envelope section (quadrotor)")
    return envelope, auto


def _check_point(src: str, key: str, node: yaml.Node | None, p: np.ndarray, world: World, d_q: float) -> None:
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
    wlo, whi = _bounds(parts["bounds"][1], src, dim, fr)
    obstacles: list = []
    if "obstacles" in parts:
        obstacles = _obstacles(parts["obstacles"][1], src, dim, fr, wlo, whi)
    if "generator" in parts:
        obstacles += _generated(parts["generator"][1], src, dim, fr, seed, keep, wlo, whi, len(obstacles))
    return World(wlo, whi, tuple(obstacles))


def _bounds(bnode: yaml.Node, src: str, dim: int, fr: _Frame) -> tuple[np.ndarray, np.ndarray]:
    """world.bounds {lo, hi} as a NED interval."""
    b = {name: v for name, _, v in items(bnode, src, "world.bounds")}
    if set(b) != {"lo", "hi"}:
        fail(src, bnode, "world.bounds", "exactly the keys lo and hi", ", ".join(b) or "no keys")
    blo = within_coordinates(src, b["lo"], "world.bounds.lo", as_floats(b["lo"], src, "world.bounds.lo", dim))
    bhi = within_coordinates(src, b["hi"], "world.bounds.hi", as_floats(b["hi"], src, "world.bounds.hi", dim))
    if not all(h > lo for lo, h in zip(blo, bhi, strict=True)):
        fail(src, bnode, "world.bounds", "lo < hi on every axis", f"lo {list(blo)}, hi {list(bhi)}")
    return fr.interval(blo, bhi)


def _shown(v: np.ndarray) -> list[float]:
    """A point as errors print it: to the millimetre, and no -0.0."""
    return (np.round(v, 3) + 0.0).tolist()


def _obstacles(onode: yaml.Node, src: str, dim: int, fr: _Frame, wlo: np.ndarray, whi: np.ndarray) -> list:
    """world.obstacles: a list of obstacles, each within the coordinate range and reaching into the world box
    (one wholly outside can never be met: a typo or the wrong frame, which would fly through it)."""
    if not isinstance(onode, yaml.SequenceNode):
        fail(src, onode, "world.obstacles", "a list of obstacles")
    obstacle_count(src, onode, "world.obstacles", len(onode.value))
    obstacles = [_obstacle(v, src, f"world.obstacles[{i}]", dim, fr) for i, v in enumerate(onode.value)]
    for i, (o, v) in enumerate(zip(obstacles, onode.value, strict=True)):
        within_coordinates(src, v, f"world.obstacles[{i}]", np.concatenate(o.aabb()))
        lo, hi = o.aabb()
        if np.any(lo >= whi) or np.any(hi <= wlo):
            fail(src, v, f"world.obstacles[{i}]",
                 f"an obstacle reaching into the world box (NED {_shown(wlo)} .. {_shown(whi)})",
                 f"it wholly outside, at NED {_shown(lo)} .. {_shown(hi)} (a typo, or the other frame?)")
    return obstacles


def _generator(gnode: yaml.Node, src: str, dim: int, n_listed: int) -> ForestGenerator:
    """world.generator, checked: a forest with sane ranges and counts."""
    if dim != 3:
        fail(src, gnode, "world.generator", "no generator in a 2-D (arm) world", "a generator")
    g = from_node(ForestGenerator, gnode, src, "world.generator")
    if g.type != "forest":
        fail(src, gnode, "world.generator.type", "'forest'", repr(g.type))
    for key in ("radius", "height", "sphere_radius"):
        lo, hi = getattr(g, key)
        if not 0 < lo <= hi:
            fail(src, child(gnode, key), f"world.generator.{key}", "a range [lo, hi] with 0 < lo <= hi",
                 f"[{lo}, {hi}]")
    for key in ("n_cylinders", "n_boxes", "n_spheres"):
        if getattr(g, key) < 0:
            fail(src, gnode, f"world.generator.{key}", "a count >= 0", str(getattr(g, key)))
    obstacle_count(src, child(gnode, "n_cylinders"), "world.generator",
                   n_listed + g.n_cylinders + g.n_boxes + g.n_spheres)
    return g


def _generated(gnode: yaml.Node, src: str, dim: int, fr: _Frame, seed: int, keep: np.ndarray, wlo: np.ndarray,
               whi: np.ndarray, n_listed: int) -> list:
    """The obstacles of world.generator (a random forest kept clear of the mission's points)."""
    g = _generator(gnode, src, dim, n_listed)
    half_lo, half_hi = fr.sizes(g.box_half_lo), fr.sizes(g.box_half_hi)
    if not (np.all(half_lo > 0) and np.all(half_hi >= half_lo)):
        fail(src, gnode, "world.generator.box_half_lo", "0 < box_half_lo <= box_half_hi on each axis",
             f"{list(g.box_half_lo)} / {list(g.box_half_hi)}")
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
    return list(gen.obstacles)


OBSTACLE_KEYS = {
    "box": ("lo", "hi", "center", "size"),
    "sphere": ("center", "radius"),
    "cylinder": ("center", "radius", "z"),
}


class _ObstacleNode:
    """One obstacle's keys, with the lookups that name ``key`` (world.obstacles[i]) in errors."""

    def __init__(self, node: yaml.Node, src: str, key: str, kind: str, parts: dict, dim: int) -> None:
        self.node, self.src, self.key, self.kind, self.parts, self.dim = node, src, key, kind, parts, dim

    def need(self, name: str) -> yaml.Node:
        if name not in self.parts:
            fail(self.src, self.node, f"{self.key}.{name}", f"the key '{name}' for a {self.kind}", "it missing")
        return self.parts[name][1]

    def floats(self, name: str, n: int | None = None, broadcast: bool = False) -> tuple:
        return as_floats(self.need(name), self.src, f"{self.key}.{name}", n or self.dim, broadcast=broadcast)

    def positive(self, name: str) -> float:
        v = as_float(self.need(name), self.src, f"{self.key}.{name}")
        if v <= 0:
            fail(self.src, self.parts[name][1], f"{self.key}.{name}", "a positive length (m)", str(v))
        return v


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
            fail(src, k, f"{key}.{name}", f"one of {', '.join(OBSTACLE_KEYS[kind])} for a {kind}",
                 f"unknown key '{name}'")
    ob = _ObstacleNode(node, src, key, kind, parts, dim)
    conv = fr if dim == 3 else _Frame(Frame.PLANE)
    if kind == "box":
        return _box(ob, conv)
    if kind == "sphere":
        return Sphere(conv.point(ob.floats("center")), ob.positive("radius"))
    return _cylinder(ob, conv)


def _box(ob: _ObstacleNode, conv: _Frame) -> Box:
    """A box given by lo and hi, or by center and size."""
    lo: Any
    hi: Any
    if "lo" in ob.parts or "hi" in ob.parts:
        lo, hi = ob.floats("lo"), ob.floats("hi")
    else:
        c = np.array(ob.floats("center"))
        s = np.array(ob.floats("size", broadcast=True))
        if not np.all(s > 0):
            fail(ob.src, ob.parts["size"][1], f"{ob.key}.size", "positive sizes (m)", str(s.tolist()))
        lo, hi = c - s / 2, c + s / 2
    if not all(h > lo_ for lo_, h in zip(lo, hi, strict=True)):
        fail(ob.src, ob.node, ob.key, "a box with lo < hi on every axis", f"lo {list(lo)}, hi {list(hi)}")
    return Box(*conv.interval(lo, hi))


def _cylinder(ob: _ObstacleNode, conv: _Frame) -> Cylinder:
    """A vertical cylinder: center (x, y), radius and z = [z_lo, z_hi] in the mission frame."""
    cxy = ob.floats("center", 2)
    r = ob.positive("radius")
    z = ob.floats("z", 2)
    if not z[1] > z[0]:
        fail(ob.src, ob.parts["z"][1], f"{ob.key}.z", "[z_lo, z_hi] with z_lo < z_hi", str(list(z)))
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

        def vec(v) -> tuple[float, float, float]:
            x, y, z = (float(c) for c in fr.point(v))
            return x, y, z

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
    if "mode" in parts:
        mode = convert(str, parts["mode"], src, "controller.mode")
        if mode not in MODES:
            fail(src, parts["mode"], "controller.mode", " or ".join(repr(m) for m in MODES), repr(mode))
    cfg = from_node(ControllerConfig, node, src, "controller", base=controller_preset(preset))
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
