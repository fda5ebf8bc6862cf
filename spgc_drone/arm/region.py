"""The arm's restricted working region: the mission's 2-D World, certified with the planner's certificate.

Section V-A plans the circle under obstacles buffered by eps. Here the shared certificate
(spgc_drone.planning.certificate.certify) proves that the eps box around p_d(t) stays inside the world box and
clear of every obstacle for all t, with d_q = 0 (the tool tip is a point).
"""

from __future__ import annotations

import numpy as np

from spgc_drone.planning.certificate import Certificate, certify
from spgc_drone.planning.world import World


def certify_region(reference, world: World, eps_lo, eps_hi, duration: float) -> Certificate:
    """The planner's certificate for the arm reference in its 2-D working region (d_q = 0).

    The sampling resolution is a tenth of the smallest bound, so the proved margin loses at most 5 % of eps.
    """
    eps_lo, eps_hi = np.asarray(eps_lo, float), np.asarray(eps_hi, float)
    resolution = 0.1 * float(min(eps_lo.min(), eps_hi.min()))
    return certify(reference, world, eps_lo, eps_hi, 0.0, 0.0, duration, resolution=resolution)


def tip_clearance(world: World | None, points: np.ndarray) -> np.ndarray:
    """Signed distance of each tool-tip point to the region's walls and obstacles (inf without a world)."""
    pts = np.atleast_2d(np.asarray(points, float))
    if world is None:
        return np.full(len(pts), np.inf)
    return world.signed_distance(pts)
