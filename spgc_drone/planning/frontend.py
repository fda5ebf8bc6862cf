"""Geometric front end: occupancy grid of grown obstacle boxes, breadth-first search, line-of-sight shortcut.

Configuration space: obstacles are replaced by their axis-aligned bounding boxes and grown by a margin in
the L-infinity sense (a box stays a box), the world box shrinks by the same margin. Every test here is an
exact interval test on those boxes, so a segment declared free really is free of the grown boxes.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order


def segments_free(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Slab test: True where segment a_k -> b_k (K, m) misses every box [lo, hi] (n, m); touching = hit."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    if lo.shape[0] == 0:
        return np.ones(a.shape[0], bool)
    d = (b - a)[:, None, :]  # (K, 1, m)
    a3 = a[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo[None] - a3) / d
        t2 = (hi[None] - a3) / d
    par = np.abs(d) < 1e-12  # parallel to the slab: inside it for all s, or never
    inside = (a3 >= lo[None]) & (a3 <= hi[None])
    tmin = np.where(par, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    tmax = np.where(par, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    enter = tmin.max(axis=2)
    leave = tmax.min(axis=2)
    hit = (enter <= leave) & (leave >= 0.0) & (enter <= 1.0)
    return ~hit.any(axis=1)


def points_free(
    p: np.ndarray, lo: np.ndarray, hi: np.ndarray, wlo: np.ndarray, whi: np.ndarray
) -> np.ndarray:
    """True where points (K, m) are outside every closed box and strictly inside the world box [wlo, whi]."""
    p = np.atleast_2d(p)
    inw = np.all((p > wlo) & (p < whi), axis=1)
    if lo.shape[0] == 0:
        return inw
    inbox = np.all((p[:, None] >= lo[None]) & (p[:, None] <= hi[None]), axis=2).any(axis=1)
    return inw & ~inbox


class Grid:
    """Regular grid over the shrunk world, aligned so that ``anchor`` is a node, with closed-box occupancy."""

    def __init__(
        self, wlo: np.ndarray, whi: np.ndarray, lo: np.ndarray, hi: np.ndarray, h: float, anchor: np.ndarray
    ) -> None:
        self.h = h
        k0 = np.ceil((wlo - anchor) / h - 1e-9)
        k1 = np.floor((whi - anchor) / h + 1e-9)
        self.origin = anchor + k0 * h
        self.shape = tuple(int(v) for v in np.maximum(k1 - k0 + 1, 1))
        free = np.ones(self.shape, bool)
        # strict inside of the world: drop nodes exactly on the shrunk wall
        for ax in range(len(self.shape)):
            coords = self.origin[ax] + h * np.arange(self.shape[ax])
            bad = (coords <= wlo[ax]) | (coords >= whi[ax])
            idx = [slice(None)] * len(self.shape)
            idx[ax] = bad
            free[tuple(idx)] = False
        i0 = np.ceil((lo - self.origin) / h - 1e-9).astype(int)
        i1 = np.floor((hi - self.origin) / h + 1e-9).astype(int) + 1
        for a, b in zip(i0, i1, strict=True):
            sl = tuple(slice(max(x, 0), max(y, 0)) for x, y in zip(a, b, strict=True))
            free[sl] = False
        self.free = free
        self._graph = None

    def node_of(self, p: np.ndarray) -> np.ndarray:
        return np.rint((p - self.origin) / self.h).astype(int)

    def point_of(self, flat: np.ndarray) -> np.ndarray:
        return self.origin + self.h * np.stack(np.unravel_index(flat, self.shape), axis=-1)

    def flat(self, idx: np.ndarray) -> int:
        return int(np.ravel_multi_index(tuple(idx), self.shape))

    def in_grid(self, idx: np.ndarray) -> bool:
        return bool(np.all(idx >= 0) and np.all(idx < np.array(self.shape)))

    @property
    def graph(self) -> sp.csr_matrix:
        if self._graph is None:
            n = self.free.size
            ids = np.arange(n).reshape(self.shape)
            rows, cols = [], []
            for ax in range(self.free.ndim):
                a = [slice(None)] * self.free.ndim
                b = [slice(None)] * self.free.ndim
                a[ax], b[ax] = slice(0, -1), slice(1, None)
                ok = self.free[tuple(a)] & self.free[tuple(b)]
                rows.append(ids[tuple(a)][ok])
                cols.append(ids[tuple(b)][ok])
            r, c = np.concatenate(rows), np.concatenate(cols)
            self._graph = sp.csr_matrix((np.ones(r.size, np.int8), (r, c)), shape=(n, n))
        return self._graph

    def path(self, src: int, dst: int) -> np.ndarray | None:
        """Fewest-steps node path (flat ids) from src to dst, or None when dst is not reachable."""
        _, pred = breadth_first_order(self.graph, src, directed=False, return_predecessors=True)
        if dst != src and pred[dst] < 0:
            return None
        out = [dst]
        while out[-1] != src:
            out.append(int(pred[out[-1]]))
        return np.array(out[::-1])


def _turning_points(p: np.ndarray) -> np.ndarray:
    if p.shape[0] <= 2:
        return p
    d = np.diff(p, axis=0)
    keep = np.any(np.abs(d[1:] - d[:-1]) > 1e-9, axis=1)
    return np.vstack([p[:1], p[1:-1][keep], p[-1:]])


def shortcut(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Greedy line-of-sight shortcut of a free polyline p (K, m) against boxes [lo, hi]."""
    p = _turning_points(p)
    out, i = [p[0]], 0
    while i < p.shape[0] - 1:
        cand = np.arange(i + 1, p.shape[0])
        ok = segments_free(np.repeat(p[i : i + 1], cand.size, axis=0), p[cand], lo, hi)
        ok[0] = True  # consecutive points of a free path are connected by construction
        i = int(cand[np.nonzero(ok)[0].max()])
        out.append(p[i])
    return np.array(out)


def connect(grid: Grid, p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> int | None:
    """A free grid node next to point p whose straight segment to p is free (nearest first), or None."""
    base = np.floor((p - grid.origin) / grid.h).astype(int)
    m = p.shape[0]
    offs = np.stack(np.meshgrid(*[np.arange(-1, 3)] * m, indexing="ij"), -1).reshape(-1, m)
    cand = [base + o for o in offs]
    cand = [c for c in cand if grid.in_grid(c) and grid.free[tuple(c)]]
    if not cand:
        return None
    pts = grid.origin + grid.h * np.array(cand)
    order = np.argsort(np.linalg.norm(pts - p, axis=1))
    ok = segments_free(np.repeat(p[None], len(cand), axis=0), pts, lo, hi)
    for k in order:
        if ok[k]:
            return grid.flat(cand[k])
    return None


def find_path(
    points: np.ndarray, wlo: np.ndarray, whi: np.ndarray, lo: np.ndarray, hi: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """Shortcut polyline through the given points (start, waypoints..., goal) in the free space of the boxes.

    Returns (polyline (K, m), fixed (K,) True at the given points), or None if some leg has no grid path.
    """
    grid = Grid(wlo, whi, lo, hi, h, anchor=points[0])
    legs, fixed = [points[:1]], [True]
    for a, b in zip(points[:-1], points[1:], strict=True):
        if segments_free(a[None], b[None], lo, hi)[0]:
            leg = np.array([a, b])
        else:
            na, nb = connect(grid, a, lo, hi), connect(grid, b, lo, hi)
            if na is None or nb is None:
                return None
            nodes = grid.path(na, nb)
            if nodes is None:
                return None
            leg = shortcut(np.vstack([a, grid.point_of(nodes), b]), lo, hi)
        legs.append(leg[1:])
        fixed += [False] * (leg.shape[0] - 2) + [True]
    return np.vstack(legs), np.array(fixed)
