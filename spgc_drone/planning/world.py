"""Obstacle geometry and the bounded world, in NED (or in the plane for the arm, m = 2).

All shapes are solid. Distances are exact Euclidean distances to the real shapes (not to bounding boxes);
the planner uses bounding boxes only where that is conservative (see ``Box.aabb`` users in corridor.py).
A World of dimension m = 2 (the arm's plane) holds boxes and spheres (discs) only; cylinders need m = 3.
The floor and the ceiling are the world box's z faces, so they count as obstacles like every wall.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

WALL = -1  # obstacle index reported when the nearest surface is a world-box wall (floor/ceiling included)
_LIPSCHITZ_SLACK = 1e-6  # m: signed_distance_local's bound, widened past any rounding of distances ~1e3 m


def _vec(x, name: str, dim: int | None = None) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if dim is not None and a.shape != (dim,):
        raise ValueError(f"{name}: expected {dim} numbers, found {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite numbers, found {a.tolist()}")
    return a


@dataclass(frozen=True, eq=False)
class Box:
    """Axis-aligned box [lo, hi] (m,)."""

    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self) -> None:
        lo, hi = _vec(self.lo, "box lo"), _vec(self.hi, "box hi")
        if lo.shape != hi.shape or not np.all(hi > lo):
            raise ValueError(f"box: expected lo < hi on every axis, found lo={lo.tolist()} hi={hi.tolist()}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def dim(self) -> int:
        return self.lo.shape[0]

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        return self.lo, self.hi


@dataclass(frozen=True, eq=False)
class Sphere:
    """Ball (disc when m = 2) of given centre (m,) and radius."""

    center: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec(self.center, "sphere center"))
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"sphere radius: expected a positive number, found {self.radius}")
        object.__setattr__(self, "radius", float(self.radius))

    @property
    def dim(self) -> int:
        return self.center.shape[0]

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        return self.center - self.radius, self.center + self.radius


@dataclass(frozen=True, eq=False)
class Cylinder:
    """Vertical (NED z) solid cylinder: disc (center_xy (2,), radius) over z in [z_lo, z_hi]."""

    center_xy: np.ndarray
    radius: float
    z_lo: float
    z_hi: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_xy", _vec(self.center_xy, "cylinder center", 2))
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"cylinder radius: expected a positive number, found {self.radius}")
        if not (self.z_hi > self.z_lo):
            raise ValueError(f"cylinder: expected z_lo < z_hi, found z_lo={self.z_lo} z_hi={self.z_hi}")
        for k in ("radius", "z_lo", "z_hi"):
            object.__setattr__(self, k, float(getattr(self, k)))

    @property
    def dim(self) -> int:
        return 3

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        c, r = self.center_xy, self.radius
        return np.array([c[0] - r, c[1] - r, self.z_lo]), np.array([c[0] + r, c[1] + r, self.z_hi])


Obstacle = Box | Sphere | Cylinder


def _sdf_from_parts(d: np.ndarray) -> np.ndarray:
    """Signed distance of a product of sets from per-factor signed distances d (..., k)."""
    return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(axis=-1), 0.0)


@dataclass(frozen=True, eq=False)
class World:
    """World box [bounds_lo, bounds_hi] with solid obstacles inside. NED for m = 3."""

    bounds_lo: np.ndarray
    bounds_hi: np.ndarray
    obstacles: tuple[Obstacle, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        lo, hi = _vec(self.bounds_lo, "world bounds lo"), _vec(self.bounds_hi, "world bounds hi")
        if lo.shape != hi.shape or lo.shape[0] not in (2, 3) or not np.all(hi > lo):
            raise ValueError(
                f"world bounds: expected lo < hi in 2 or 3 axes, found {lo.tolist()}, {hi.tolist()}"
            )
        object.__setattr__(self, "bounds_lo", lo)
        object.__setattr__(self, "bounds_hi", hi)
        obstacles = tuple(self.obstacles)
        for i, o in enumerate(obstacles):
            if o.dim != lo.shape[0]:
                raise ValueError(
                    f"obstacle {i}: {type(o).__name__} of dimension {o.dim} in a {lo.shape[0]}-D world"
                )
        object.__setattr__(self, "obstacles", obstacles)

    @property
    def dim(self) -> int:
        return self.bounds_lo.shape[0]

    # -- packed arrays, one group per shape, so every query is vectorised over obstacles ---------------
    @cached_property
    def _groups(self) -> dict[str, tuple[np.ndarray, ...]]:
        idx: dict[str, list[int]] = {"box": [], "sphere": [], "cylinder": []}
        for i, o in enumerate(self.obstacles):
            idx[{Box: "box", Sphere: "sphere", Cylinder: "cylinder"}[type(o)]].append(i)
        m = self.dim
        ob = [o for o in self.obstacles if isinstance(o, Box)]  # in the order of idx's lists
        os_ = [o for o in self.obstacles if isinstance(o, Sphere)]
        oc = [o for o in self.obstacles if isinstance(o, Cylinder)]
        return {
            "box": (
                np.array(idx["box"], int),
                np.array([o.lo for o in ob]).reshape(-1, m),
                np.array([o.hi for o in ob]).reshape(-1, m),
            ),
            "sphere": (
                np.array(idx["sphere"], int),
                np.array([o.center for o in os_]).reshape(-1, m),
                np.array([o.radius for o in os_]),
            ),
            "cylinder": (
                np.array(idx["cylinder"], int),
                np.array([o.center_xy for o in oc]).reshape(-1, 2),
                np.array([o.radius for o in oc]),
                np.array([[o.z_lo, o.z_hi] for o in oc]).reshape(-1, 2),
            ),
        }

    @cached_property
    def aabbs(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding boxes of all obstacles, (n, m) lo and hi (conservative covers)."""
        m = self.dim
        lo = np.array([o.aabb()[0] for o in self.obstacles]).reshape(-1, m)
        hi = np.array([o.aabb()[1] for o in self.obstacles]).reshape(-1, m)
        return lo, hi

    def _box_distances(self, qlo: np.ndarray, qhi: np.ndarray,
                       keep: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances from query boxes (N, m) to every obstacle, (N, n_obs), and to the walls, (N,).

        Exact Euclidean distance when disjoint; when overlapping, minus the smallest overlap depth (an
        indication of how much, used only in messages). Points are boxes with lo == hi. ``keep`` (n_obs,
        bool): only those obstacles' columns are computed (the same numbers), the others are +inf.
        """
        n = qlo.shape[0]
        if keep is None:
            out = np.empty((n, len(self.obstacles)))
            g = self._groups
        else:
            out = np.full((n, len(self.obstacles)), np.inf)
            g = {kind: tuple(a[keep[group[0]]] for a in group) for kind, group in self._groups.items()}
        ib, blo, bhi = g["box"]
        if ib.size:
            # per-axis gap between intervals; positive = separated along that axis
            d = np.maximum(blo[None] - qhi[:, None], qlo[:, None] - bhi[None])
            out[:, ib] = _sdf_from_parts(d)
        isp, c, r = g["sphere"]
        if isp.size:
            near = np.clip(c[None], qlo[:, None], qhi[:, None])
            inside = np.all((c[None] >= qlo[:, None]) & (c[None] <= qhi[:, None]), axis=-1)
            d = np.linalg.norm(c[None] - near, axis=-1) - r[None]
            out[:, isp] = np.where(inside, -r[None], d)
        ic, cxy, cr, cz = g["cylinder"]
        if ic.size:
            near = np.clip(cxy[None], qlo[:, None, :2], qhi[:, None, :2])
            d_xy = np.linalg.norm(cxy[None] - near, axis=-1) - cr[None]
            d_z = np.maximum(cz[None, :, 0] - qhi[:, None, 2], qlo[:, None, 2] - cz[None, :, 1])
            out[:, ic] = _sdf_from_parts(np.stack([d_xy, d_z], axis=-1))
        walls = np.minimum(qlo - self.bounds_lo, self.bounds_hi - qhi).min(axis=1)
        return out, walls

    def box_distance(self, qlo: np.ndarray, qhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance from each query box [qlo, qhi] (N, m) to the nearest obstacle or wall, and which.

        Returns (distance (N,), obstacle_index (N,)) with index WALL (-1) for a world-box wall.
        """
        qlo = np.atleast_2d(np.asarray(qlo, float))
        qhi = np.atleast_2d(np.asarray(qhi, float))
        return self._nearest_of(*self._box_distances(qlo, qhi))

    @staticmethod
    def _nearest_of(per: np.ndarray, walls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if per.shape[1] == 0:
            return walls, np.full(walls.shape, WALL)
        j = per.argmin(axis=1)
        d = per[np.arange(per.shape[0]), j]
        use_wall = walls < d
        return np.where(use_wall, walls, d), np.where(use_wall, WALL, j)

    def nearest(self, points: np.ndarray, keep: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (N,) from points (N, m) to the nearest obstacle surface or wall, and its index
        (``keep``: among those obstacles and the walls only, see ``_box_distances``)."""
        p = np.atleast_2d(np.asarray(points, float))
        d, j = self._nearest_of(*self._box_distances(p, p, keep))
        # a point is a degenerate box; the box formula is exact outside, the SDF is needed inside
        inside = d < 0
        if np.any(inside):
            d = d.copy()
            d[inside] = self._point_sdf(p[inside]).min(axis=1)
        return d, j

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Metres from each point (N, m) to the nearest obstacle surface or world wall; negative inside."""
        return self.nearest(points)[0]

    def signed_distance_local(self, points: np.ndarray) -> np.ndarray:
        """``signed_distance`` of points that lie close together (a flight's consecutive samples): the same
        numbers, computed for the obstacles that can be nearest to one of them only.

        Why that is exact: every distance here is an exact signed distance function, so 1-Lipschitz. The
        points lie within h (half the diagonal of their bounding box) of its centre c; with D the least
        distance from c to an obstacle or a wall, each point has one within D + h, and an obstacle o farther
        than D + 2h from c is farther than D + h from every point: never the nearest, so leaving it out
        changes no minimum (the slack covers the rounding of the bound). Walls are always kept."""
        p = np.atleast_2d(np.asarray(points, float))
        if p.shape[0] < 2 or not self.obstacles:
            return self.signed_distance(p)
        lo, hi = p.min(axis=0), p.max(axis=0)
        h = 0.5 * float(np.linalg.norm(hi - lo))
        at_c = self._point_sdf((0.5 * (lo + hi))[None])[0]  # obstacles, then the walls
        keep = at_c[:-1] <= float(at_c.min()) + 2.0 * h + _LIPSCHITZ_SLACK
        return self.nearest(p, None if keep.all() else keep)[0]

    def _point_sdf(self, p: np.ndarray) -> np.ndarray:
        n = len(self.obstacles)
        out = np.empty((p.shape[0], n + 1))
        g = self._groups
        ib, blo, bhi = g["box"]
        if ib.size:
            out[:, ib] = _sdf_from_parts(np.maximum(blo[None] - p[:, None], p[:, None] - bhi[None]))
        isp, c, r = g["sphere"]
        if isp.size:
            out[:, isp] = np.linalg.norm(p[:, None] - c[None], axis=-1) - r[None]
        ic, cxy, cr, cz = g["cylinder"]
        if ic.size:
            d_xy = np.linalg.norm(p[:, None, :2] - cxy[None], axis=-1) - cr[None]
            d_z = np.maximum(cz[None, :, 0] - p[:, None, 2], p[:, None, 2] - cz[None, :, 1])
            out[:, ic] = _sdf_from_parts(np.stack([d_xy, d_z], axis=-1))
        out[:, n] = np.minimum(p - self.bounds_lo, self.bounds_hi - p).min(axis=1)
        return out

    def nearest_point(self, point: np.ndarray, index: int) -> np.ndarray:
        """Closest point of obstacle `index` (or of the wall set for WALL) to one point (m,)."""
        p = np.asarray(point, float)
        if index == WALL:
            gaps = np.concatenate([p - self.bounds_lo, self.bounds_hi - p])
            k = int(gaps.argmin())
            q = p.copy()
            q[k % self.dim] = (self.bounds_lo if k < self.dim else self.bounds_hi)[k % self.dim]
            return q
        o = self.obstacles[index]
        if isinstance(o, Box):
            return np.clip(p, o.lo, o.hi)
        if isinstance(o, Sphere):
            v = p - o.center
            nv = np.linalg.norm(v)
            return o.center + (v / nv * o.radius if nv > 0 else 0.0)
        v = p[:2] - o.center_xy
        nv = np.linalg.norm(v)
        xy = o.center_xy + (v * min(1.0, o.radius / nv) if nv > 0 else 0.0)
        return np.array([xy[0], xy[1], np.clip(p[2], o.z_lo, o.z_hi)])


def random_world(
    seed: int,
    bounds_lo,
    bounds_hi,
    n_cylinders: int = 12,
    n_boxes: int = 12,
    radius_range: tuple[float, float] = (0.2, 0.6),
    *,
    n_spheres: int = 0,
    height_range: tuple[float, float] = (4.0, 6.0),
    box_half_range: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (0.3, 0.3, 0.5),
        (1.5, 1.5, 2.5),
    ),
    sphere_radius_range: tuple[float, float] = (0.3, 1.0),
    keep_clear: np.ndarray | None = None,
    clearance: float = 1.5,
    max_tries: int = 200,
    keep_columns: np.ndarray | None = None,
    column_clearance: float = 0.4,
) -> World:
    """Seeded random forest (NED): vertical cylinders and boxes standing on the floor, plus floating spheres.

    The floor is the world's largest z (NED, z down). Heights are clipped to the world height. Obstacles whose
    exact distance to any ``keep_clear`` point (start, goal, waypoints) is below ``clearance`` are redrawn
    (up to ``max_tries`` times each, then dropped), so the same seed always gives the same world. So are
    obstacles closer than ``column_clearance`` to the vertical column from a ``keep_columns`` point (start,
    goal) down to the floor: the take-off and the landing fly those columns.
    """
    lo, hi = _vec(bounds_lo, "bounds lo", 3), _vec(bounds_hi, "bounds hi", 3)
    rng = np.random.default_rng(seed)
    clear = np.zeros((0, 3)) if keep_clear is None else np.atleast_2d(np.asarray(keep_clear, float))
    floor, height = hi[2], hi[2] - lo[2]
    columns = np.zeros((0, 3))
    if keep_columns is not None and np.size(keep_columns):
        tops = np.atleast_2d(np.asarray(keep_columns, float))
        z = np.linspace(0.0, 1.0, 64)[None, :, None]
        bottoms = np.concatenate([tops[:, :2], np.full((len(tops), 1), floor)], axis=1)
        columns = (tops[:, None] + z * (bottoms - tops)[:, None]).reshape(-1, 3)
    hlo, hhi = np.asarray(box_half_range[0], float), np.asarray(box_half_range[1], float)

    def draw(kind: str) -> Obstacle:
        if kind == "cylinder":
            r = rng.uniform(*radius_range)
            c = rng.uniform(lo[:2] + r, np.maximum(hi[:2] - r, lo[:2] + r))  # inside the world box
            h = min(rng.uniform(*height_range), height)
            return Cylinder(c, r, floor - h, floor + 0.0)
        if kind == "box":
            half = rng.uniform(hlo, hhi)
            c = rng.uniform(lo[:2] + half[:2], np.maximum(hi[:2] - half[:2], lo[:2] + half[:2]))
            top = floor - min(2.0 * half[2], height)
            return Box(
                np.array([c[0] - half[0], c[1] - half[1], top]),
                np.array([c[0] + half[0], c[1] + half[1], floor]),
            )
        r = rng.uniform(*sphere_radius_range)
        return Sphere(rng.uniform(lo + r, hi - r), r)

    obstacles: list[Obstacle] = []
    for kind, count in (("cylinder", n_cylinders), ("box", n_boxes), ("sphere", n_spheres)):
        for _ in range(count):
            for _ in range(max_tries):
                o = draw(kind)
                if clear.shape[0] == 0 and columns.shape[0] == 0:
                    obstacles.append(o)
                    break
                one = World(lo, hi, (o,))
                d = one._point_sdf(clear)[:, 0] if clear.shape[0] else np.full(1, np.inf)
                dc = one._point_sdf(columns)[:, 0] if columns.shape[0] else np.full(1, np.inf)
                if d.min() >= clearance and dc.min() >= column_clearance:
                    obstacles.append(o)
                    break
    return World(lo, hi, tuple(obstacles))
