"""Geometric front end: occupancy grid of grown obstacle boxes, breadth-first search, line-of-sight shortcut.

Configuration space: obstacles are replaced by their axis-aligned bounding boxes and grown by a margin in
the L-infinity sense (a box stays a box), the world box shrinks by the same margin. Every test here is an
exact interval test on those boxes, so a segment declared free really is free of the grown boxes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # scipy is imported where a grid is searched: a simulator loading a mission never needs it
    import scipy.sparse as sp

MAX_GRID_NODES = 8_000_000
"""Largest search grid (nodes) the front end builds: about 1 GB and a few seconds of search at the limit."""


def grid_nodes(wlo: np.ndarray, whi: np.ndarray, h: float) -> float:
    """Nodes of a regular grid of spacing h over the box [wlo, whi] (a float: it may not fit an int64)."""
    ext = np.asarray(whi, float) - np.asarray(wlo, float)
    return float(np.prod(np.floor(ext / h) + 1.0))


def segments_free(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Slab test: True where segment a_k -> b_k (K, m) misses every box [lo, hi] (n, m); touching = hit."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    if lo.shape[0] == 0:
        return np.ones(a.shape[0], bool)
    # only pairs whose bounding boxes meet can hit: the exact slab test runs on those alone
    k, j = np.nonzero(
        np.all((np.minimum(a, b)[:, None] <= hi[None]) & (np.maximum(a, b)[:, None] >= lo[None]), axis=2)
    )
    if k.size == 0:
        return np.ones(a.shape[0], bool)
    a3, d = a[k], (b - a)[k]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo[j] - a3) / d
        t2 = (hi[j] - a3) / d
    par = np.abs(d) < 1e-12  # parallel to the slab: inside it for all s, or never
    inside = (a3 >= lo[j]) & (a3 <= hi[j])
    tmin = np.where(par, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    tmax = np.where(par, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    enter = tmin.max(axis=1)
    leave = tmax.min(axis=1)
    hit = (enter <= leave) & (leave >= 0.0) & (enter <= 1.0)
    out = np.ones(a.shape[0], bool)
    out[k[hit]] = False
    return out


def gap_lines(
    lo: np.ndarray, hi: np.ndarray, wlo: np.ndarray, whi: np.ndarray, h: float, anchor: np.ndarray | None = None
) -> list[np.ndarray]:
    """Per axis, grid lines that cross every free gap narrower than h between two facing boxes (or a wall).

    A passage narrower than the grid spacing holds no grid node unless a grid line happens to fall in it. Each
    gap needs one line through its middle half (a quarter of its width from either face); gaps that a regular
    line through ``anchor`` already crosses need none, and one line serves every gap it crosses (the fewest
    lines that stab all the intervals, greedy by right end), so only the bottlenecks add lines.
    """
    m = wlo.shape[0]
    out = []
    for ax in range(m):
        others = np.arange(m) != ax
        below = np.concatenate([hi[:, ax], [wlo[ax]]])  # faces looking up along ax
        above = np.concatenate([lo[:, ax], [whi[ax]]])  # faces looking down
        gap = above[None, :] - below[:, None]  # (from, to)
        facing = (gap > 0) & (gap < h)
        n = lo.shape[0]
        if n:  # box-to-box gaps count only where the two boxes overlap across ax (they face each other)
            cross = np.all((lo[:, None, others] < hi[None, :, others]) & (hi[:, None, others] > lo[None, :, others]),
                           axis=2)
            facing[:n, :n] &= cross
        i, k = np.nonzero(facing)
        a, b = below[i], above[k]
        qa, qb = a + 0.25 * (b - a), b - 0.25 * (b - a)
        if anchor is not None:
            covered = anchor[ax] + np.ceil((qa - anchor[ax]) / h) * h <= qb
            qa, qb = qa[~covered], qb[~covered]
        lines, last = [], -np.inf
        for x0, x1 in zip(qa[np.argsort(qb)], np.sort(qb), strict=True):
            if x0 > last:  # not crossed by the last line: a new line at this interval's right end
                last = x1
                lines.append(x1)
        out.append(np.array(lines))
    return out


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
    """Rectilinear grid over the shrunk world, with closed-box occupancy.

    Lines every h along each axis, aligned so that ``anchor`` is a node, plus optional ``extra`` lines per axis
    (gap_lines: the middles of passages narrower than h).
    """

    def __init__(
        self,
        wlo: np.ndarray,
        whi: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        h: float,
        anchor: np.ndarray,
        extra: list[np.ndarray] | None = None,
    ) -> None:
        self.h = h
        self.coords = []
        for ax in range(wlo.shape[0]):
            k0 = np.ceil((wlo[ax] - anchor[ax]) / h - 1e-9)
            k1 = np.floor((whi[ax] - anchor[ax]) / h + 1e-9)
            c = anchor[ax] + h * np.arange(k0, k1 + 1)
            if extra is not None:
                c = np.union1d(c, extra[ax])
            self.coords.append(c[(c > wlo[ax]) & (c < whi[ax])])  # strict inside of the world
        self.shape = tuple(c.size for c in self.coords)
        free = np.ones(self.shape, bool)
        if lo.shape[0]:
            i0 = np.stack([np.searchsorted(c, lo[:, ax] - 1e-9, "left") for ax, c in enumerate(self.coords)], 1)
            i1 = np.stack([np.searchsorted(c, hi[:, ax] + 1e-9, "right") for ax, c in enumerate(self.coords)], 1)
            keep = np.all(i1 > i0, axis=1)
            i0, i1 = i0[keep], i1[keep]
            # box counts per node by inclusion-exclusion at the 2^m corners, then one cumsum per axis
            m = len(self.shape)
            count = np.zeros(tuple(n + 1 for n in self.shape), np.int32)
            for corner in np.ndindex(*(2,) * m):
                idx = tuple(np.where(np.array(corner, bool)[ax], i1[:, ax], i0[:, ax]) for ax in range(m))
                np.add.at(count, idx, (-1) ** sum(corner))
            for ax in range(m):
                np.cumsum(count, axis=ax, out=count)
            free = count[tuple(slice(0, n) for n in self.shape)] == 0
        self.free = free
        self._graph: sp.csr_matrix | None = None
        self._labels: np.ndarray | None = None

    def point_of(self, flat: np.ndarray) -> np.ndarray:
        idx = np.unravel_index(flat, self.shape)
        return np.stack([c[i] for c, i in zip(self.coords, idx, strict=True)], axis=-1)

    def flat(self, idx: np.ndarray) -> int:
        return int(np.ravel_multi_index(tuple(idx), self.shape))

    @property
    def graph(self) -> sp.csr_matrix:
        if self._graph is None:
            import scipy.sparse as sp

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

    @property
    def labels(self) -> np.ndarray:
        """Connected component of every node (6-neighbourhood; 0 = occupied), flat."""
        if self._labels is None:
            from scipy import ndimage

            self._labels = ndimage.label(self.free)[0].reshape(-1)
        return self._labels

    def path(self, src: int, dst: int) -> np.ndarray | None:
        """Fewest-steps node path (flat ids) from src to dst, or None when dst is not reachable."""
        if self.labels[src] != self.labels[dst]:  # a labelling pass is far cheaper than a failed search
            return None
        from scipy.sparse.csgraph import breadth_first_order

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
    m = p.shape[0]
    base = np.array([np.searchsorted(c, p[ax], "right") - 1 for ax, c in enumerate(grid.coords)])
    offs = np.stack(np.meshgrid(*[np.arange(-1, 3)] * m, indexing="ij"), -1).reshape(-1, m)
    cand = base + offs
    cand = cand[np.all((cand >= 0) & (cand < np.array(grid.shape)), axis=1)]
    cand = cand[grid.free[tuple(cand.T)]]
    if cand.shape[0] == 0:
        return None
    pts = np.stack([c[cand[:, ax]] for ax, c in enumerate(grid.coords)], axis=-1)
    ok = segments_free(np.repeat(p[None], cand.shape[0], axis=0), pts, lo, hi)
    for k in np.argsort(np.linalg.norm(pts - p, axis=1)):
        if ok[k]:
            return grid.flat(cand[k])
    return None


def find_path(
    points: np.ndarray,
    wlo: np.ndarray,
    whi: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    h: float,
    gaps: bool = False,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Shortcut polyline through the given points (start, waypoints..., goal) in the free space of the boxes.

    ``gaps``: add grid lines through every passage narrower than h (gap_lines), for narrow slots and windows.
    Returns (polyline (K, m), fixed (K,) True at the given points), or None if some leg has no grid path.
    """
    extra = gap_lines(lo, hi, wlo, whi, h, anchor=points[0]) if gaps else None
    if extra is not None and np.prod([np.floor((whi[ax] - wlo[ax]) / h) + 1 + len(e) for ax, e in enumerate(extra)]) > (
        MAX_GRID_NODES
    ):
        extra = None  # more bottlenecks than the node budget holds: the regular grid alone
    grid = Grid(wlo, whi, lo, hi, h, anchor=points[0], extra=extra)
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
