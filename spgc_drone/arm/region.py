"""The arm's restricted working region (a box minus discs) and its certificate for a reference with bound eps.

Section V-A plans the circle under obstacles buffered by eps; here the certificate checks the planned circle
against the real region: min over t of (clearance of p_d(t) per axis) >= eps, sampled densely with the motion
between samples accounted for (speed * dt / 2 is subtracted from every sampled clearance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spgc_drone.arm.case import RegionSpec


def signed_distance(region: RegionSpec, points: np.ndarray) -> np.ndarray:
    """Metres from each (N, 2) point to the nearest wall or disc surface; negative outside the region or in a disc."""
    pts = np.atleast_2d(np.asarray(points, float))
    lo, hi = np.asarray(region.lo, float), np.asarray(region.hi, float)
    d = np.min(np.hstack([pts - lo, hi - pts]), axis=1)
    for disc in region.discs:
        d = np.minimum(d, np.linalg.norm(pts - np.asarray(disc.center, float), axis=1) - disc.radius)
    return d


def box_clearance(region: RegionSpec, points: np.ndarray) -> np.ndarray:
    """Per-axis clearance of the (N, 2) points to the box walls, (N, 2): what a per-axis error bound must respect."""
    pts = np.atleast_2d(np.asarray(points, float))
    return np.minimum(pts - np.asarray(region.lo, float), np.asarray(region.hi, float) - pts)


@dataclass(frozen=True)
class RegionCertificate:
    """Planner-style certificate: ok, min margin (clearance - eps), when and where, and a message."""

    ok: bool
    min_margin: float
    t_worst: float
    p_worst: np.ndarray
    message: str


def certify_region(reference, region: RegionSpec, eps: np.ndarray, duration: float,
                   samples_per_second: float = 200.0) -> RegionCertificate:
    """Check that the eps box around p_d(t) stays inside the region for every t in [0, duration].

    A box wall must be at least eps_i away along its axis; a disc must be at least |eps| away (the corner of
    the error box). ``reference.evaluate(t)`` gives (p, v, a, j).
    """
    eps = np.asarray(eps, float)
    n = max(int(duration * samples_per_second), 2)
    t = np.linspace(0.0, duration, n + 1)
    p, v, _, _ = reference.evaluate(t)
    slack = float(np.max(np.linalg.norm(v, axis=1))) * (t[1] - t[0]) / 2.0
    margin = np.min(box_clearance(region, p) - eps[None, :], axis=1) - slack
    for disc in region.discs:
        gap = np.linalg.norm(p - np.asarray(disc.center, float), axis=1) - disc.radius
        margin = np.minimum(margin, gap - float(np.linalg.norm(eps)) - slack)
    k = int(np.argmin(margin))
    ok = bool(margin[k] >= 0.0)
    verdict = "certified" if ok else "REFUSED"
    msg = (f"working region {verdict}: min margin {margin[k]:+.4f} m (clearance minus eps) "
           f"at t = {t[k]:.2f} s, p_d = ({p[k, 0]:.3f}, {p[k, 1]:.3f})")
    return RegionCertificate(ok, float(margin[k]), float(t[k]), p[k], msg)
