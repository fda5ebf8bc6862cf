"""Safe box corridor around a free polyline: one axis-aligned box per piece, grown face by face.

Each box B is free of the grown obstacle boxes A+ = AABB(O) + [-M, M]^m (disjoint interiors) and lies in the
shrunk world; consecutive boxes share their junction point. Since boxes commute with box inflation,
B + [-M, M]^m is then free of every real obstacle and inside the world (see certificate.py).
"""

from __future__ import annotations

import numpy as np


class CorridorError(RuntimeError):
    """A segment could not be covered by free boxes (the front end handed over a non-free segment)."""


def boxes_free(blo: np.ndarray, bhi: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """True where box [blo, bhi] (K, m) has no interior overlap with any box [lo, hi] (n, m)."""
    if lo.shape[0] == 0:
        return np.ones(blo.shape[0], bool)
    overlap = (blo[:, None] < hi[None]) & (bhi[:, None] > lo[None])
    return ~np.all(overlap, axis=2).any(axis=1)


def _seed_boxes(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, depth: int = 0) -> list:
    blo, bhi = np.minimum(a, b), np.maximum(a, b)
    if boxes_free(blo[None], bhi[None], lo, hi)[0]:
        return [(a, b, blo, bhi)]
    if depth > 12:
        raise CorridorError(
            f"cannot cover segment {a.round(3).tolist()} -> {b.round(3).tolist()} with free boxes"
        )
    mid = 0.5 * (a + b)
    return _seed_boxes(a, mid, lo, hi, depth + 1) + _seed_boxes(mid, b, lo, hi, depth + 1)


def inflate(
    blo: np.ndarray,
    bhi: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    wlo: np.ndarray,
    whi: np.ndarray,
    step: float = 0.5,
    reach: float = 3.0,
    passes: int = 6,
) -> tuple[np.ndarray, np.ndarray]:
    """Grow free boxes face by face (round robin) up to ``reach`` per face, stopping at boxes and walls.

    blo, bhi: one box (m,) or K boxes (K, m), grown independently (all at once: one array operation per face
    for the whole corridor instead of one per box).
    """
    single = blo.ndim == 1
    blo, bhi = np.atleast_2d(blo).astype(float), np.atleast_2d(bhi).astype(float)
    start_lo, start_hi = blo.copy(), bhi.copy()
    m = blo.shape[1]
    axes = np.arange(m)
    for _ in range(passes):
        grew = False
        for ax in range(m):
            others = axes != ax
            # obstacles overlapping a box's cross-section (open intervals) can block it along this axis, (K, n)
            cross = np.all(
                (lo[None, :, others] < bhi[:, None, others]) & (hi[None, :, others] > blo[:, None, others]), axis=2
            )
            up = cross & (lo[None, :, ax] >= bhi[:, None, ax])
            stop_up = np.where(up, lo[None, :, ax], np.inf).min(axis=1, initial=np.inf)
            new_hi = np.minimum.reduce([np.full(len(bhi), whi[ax]), bhi[:, ax] + step, start_hi[:, ax] + reach,
                                        stop_up])
            down = cross & (hi[None, :, ax] <= blo[:, None, ax])
            stop_down = np.where(down, hi[None, :, ax], -np.inf).max(axis=1, initial=-np.inf)
            new_lo = np.maximum.reduce([np.full(len(blo), wlo[ax]), blo[:, ax] - step, start_lo[:, ax] - reach,
                                        stop_down])
            grew |= bool(np.any(new_hi > bhi[:, ax] + 1e-9) or np.any(new_lo < blo[:, ax] - 1e-9))
            bhi[:, ax], blo[:, ax] = np.maximum(new_hi, bhi[:, ax]), np.minimum(new_lo, blo[:, ax])
        if not grew:
            break
    return (blo[0], bhi[0]) if single else (blo, bhi)


def build_corridor(
    path: np.ndarray, fixed: np.ndarray, lo: np.ndarray, hi: np.ndarray, wlo: np.ndarray, whi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Boxes along a free polyline -> (junction points (S+1, m), fixed (S+1,), box lo (S, m), box hi)."""
    pts, fx, slos, shis = [path[0]], [bool(fixed[0])], [], []
    for k in range(path.shape[0] - 1):
        pieces = _seed_boxes(path[k], path[k + 1], lo, hi)
        for i, (_, b, slo, shi) in enumerate(pieces):
            slos.append(slo)
            shis.append(shi)
            pts.append(b)
            fx.append(bool(fixed[k + 1]) if i == len(pieces) - 1 else False)
    blo, bhi = inflate(np.array(slos), np.array(shis), lo, hi, wlo, whi)
    return np.array(pts), np.array(fx), blo, bhi
