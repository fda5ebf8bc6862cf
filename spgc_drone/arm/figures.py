"""Paper-style arm figures: tool-tip path inside the safe region (Fig. 2b), e_x and e_y with bounds (3, 6).

Plain arrays in, PNG files out (matplotlib Agg), so the same code draws from a fresh ArmRun or from the
series of an MCAP log.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt


def plot_arm(out_dir: str | Path, name: str, t: np.ndarray, p: np.ndarray, p_d: np.ndarray, e1: np.ndarray,
             eps_lo: npt.ArrayLike, eps_hi: npt.ArrayLike, world=None) -> list[Path]:
    """Write ``<name>_path.png`` and ``<name>_error.png`` into out_dir and return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Circle, Rectangle

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    eps_lo, eps_hi = np.asarray(eps_lo, float), np.asarray(eps_hi, float)

    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    if world is not None:
        lo, hi = np.asarray(world.bounds_lo, float), np.asarray(world.bounds_hi, float)
        ax.add_patch(Rectangle((lo[0], lo[1]), *(hi - lo), fill=False, ec="k", lw=1.5, label="working region"))
        for ob in world.obstacles:
            if hasattr(ob, "radius"):
                ax.add_patch(Circle((float(ob.center[0]), float(ob.center[1])), ob.radius, fc="0.4", ec="k"))
            else:
                blo, bhi = np.asarray(ob.lo, float), np.asarray(ob.hi, float)
                ax.add_patch(Rectangle((blo[0], blo[1]), *(bhi - blo), fc="0.4", ec="k"))
    # The safe set D = {p_d - eps_lo < p < p_d + eps_hi}: the union of the eps boxes swept along p_d.
    idx = np.linspace(0, len(p_d) - 1, min(len(p_d), 400)).astype(int)
    boxes = [[(x - eps_lo[0], y - eps_lo[1]), (x + eps_hi[0], y - eps_lo[1]), (x + eps_hi[0], y + eps_hi[1]),
              (x - eps_lo[0], y + eps_hi[1])] for x, y in p_d[idx]]
    ax.add_collection(PolyCollection(boxes, facecolor="0.88", edgecolor="none", label="safe set p_d +/- eps"))
    ax.plot(p_d[:, 0], p_d[:, 1], "r--", lw=1.2, label="p_d (planned)")
    ax.plot(p[:, 0], p[:, 1], "b", lw=1.0, label="tool tip p")
    ax.plot(p[0, 0], p[0, 1], "bo", ms=4)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{name}: tool-tip path in the safe set")
    ax.legend(loc="best", fontsize=8)
    path_png = out / f"{name}_path.png"
    fig.tight_layout()
    fig.savefig(path_png, dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(2, 1, figsize=(7.0, 5.0), sharex=True)
    for i, (ax, label) in enumerate(zip(axes, ("e_x", "e_y"), strict=True)):
        ax.plot(t, e1[:, i], "b", lw=1.0, label=label)
        ax.axhline(eps_hi[i], color="r", ls="--", lw=1.0, label="bounds")
        ax.axhline(-eps_lo[i], color="r", ls="--", lw=1.0)
        ax.set_ylabel(f"{label} [m]")
        ax.grid(True, lw=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{name}: e1 = p - p_d and its bounds")
    err_png = out / f"{name}_error.png"
    fig.tight_layout()
    fig.savefig(err_png, dpi=120)
    plt.close(fig)
    return [path_png, err_png]
