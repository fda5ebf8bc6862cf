"""PNG figures of a run (headless: matplotlib Figure objects with the Agg canvas, no pyplot state).

- errors:   each axis of the error against its bounds over time, as the paper's Fig. 3 / Fig. 6
- tracking: setpoint p_d against the flown (ground-truth) position, per axis
- views:    top and side views of the world: obstacles, planned and flown paths, the tube
- controls: the position loop's u and du, and the attitude loop's thrust and torques

Long logs are reduced to a min/max envelope per pixel column, so a one-sample spike still shows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spgc_drone.log.reader import RunLog
from spgc_drone.log.report import (
    TOPIC_POSITION,
    TOPIC_REFERENCE,
    TOPIC_TRUTH,
    TOPIC_TUBE,
    _hold,
    _interp,
    axis_names,
    tracking_window,
)

_MAX_POINTS = 4000
# the columns the figures draw, in two passes (a long log holds one set at a time)
PLOT_FIELDS = {
    TOPIC_TRUTH: ("p",),
    TOPIC_REFERENCE: ("p_d",),
    TOPIC_POSITION: ("e1", "eps_lo", "eps_hi"),
    TOPIC_TUBE: ("k_lo", "k_hi"),
}
CONTROL_FIELDS = {TOPIC_POSITION: ("u", "du"), "/control/attitude": ("thrust", "tau")}


def _figure(rows: int, cols: int = 1, size: tuple[float, float] = (9.0, 7.0)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=110, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def envelope(t: np.ndarray, y: np.ndarray, n: int = _MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to about n points keeping each bin's min and max (honest decimation)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if len(t) <= n:
        return t, y
    bins = n // 2
    edges = np.linspace(0, len(t), bins + 1).astype(int)
    lo = np.minimum.reduceat(y, edges[:-1])
    hi = np.maximum.reduceat(y, edges[:-1])
    tb = t[edges[:-1]]
    return np.repeat(tb, 2), np.column_stack([lo, hi]).ravel()


def _error(run: RunLog) -> tuple[np.ndarray, np.ndarray, str] | None:
    if run.has(TOPIC_TRUTH) and run.has(TOPIC_REFERENCE):
        truth, ref = run.series(TOPIC_TRUTH), run.series(TOPIC_REFERENCE)
        if "p" in truth and "p_d" in ref and len(ref["t"]):
            sel = (truth["t"] >= ref["t"][0]) & (truth["t"] <= ref["t"][-1])
            t = truth["t"][sel]
            return t, truth["p"][sel] - _interp(ref["t"], ref["p_d"], t), "true e = p - p_d"
    if run.has(TOPIC_POSITION) and "e1" in run.series(TOPIC_POSITION):
        pos = run.series(TOPIC_POSITION)
        return pos["t"], pos["e1"], "measured e1"
    return None


def plot_errors(run: RunLog, path: str | Path) -> Path | None:
    """Each axis of e against -eps_lo and +eps_hi (and the tube), as the paper's Fig. 3 / Fig. 6."""
    err = _error(run)
    if err is None:
        return None
    t, e, label = err
    m = e.shape[1]
    names = axis_names(m, run.metadata.get("kind"))
    pos = run.series(TOPIC_POSITION) if run.has(TOPIC_POSITION) else None
    tube = run.series(TOPIC_TUBE) if run.has(TOPIC_TUBE) else None
    w0, w1, _ = tracking_window(run)
    fig, axes = _figure(m, 1, (9.0, 2.3 * m + 0.8))
    unit = "m"  # task-space position error, drone and arm alike
    for k in range(m):
        ax = axes[k, 0]
        ax.axvspan(w0, w1, color="0.93", zorder=0, label="tracking window")
        ax.plot(*envelope(t, e[:, k]), color="C0", lw=1.0, label=label, zorder=3)
        if pos is not None and "e1" in pos and label != "measured e1":
            ax.plot(*envelope(pos["t"], pos["e1"][:, k]), color="C1", lw=0.8, alpha=0.8, label="measured e1")
        if pos is not None and "eps_lo" in pos:
            ax.plot(
                *envelope(pos["t"], -pos["eps_lo"][:, k]),
                color="C3",
                lw=1.2,
                ls="--",
                label="bound -eps_lo, +eps_hi",
            )
            ax.plot(*envelope(pos["t"], pos["eps_hi"][:, k]), color="C3", lw=1.2, ls="--")
        elif "eps_lo" in run.metadata:
            lo = np.broadcast_to(np.asarray(run.metadata["eps_lo"], float), (m,))[k]
            hi = np.broadcast_to(np.asarray(run.metadata["eps_hi"], float), (m,))[k]
            ax.axhline(-lo, color="C3", ls="--", lw=1.2, label="bound -eps_lo, +eps_hi")
            ax.axhline(hi, color="C3", ls="--", lw=1.2)
        if tube is not None and "k_lo" in tube:
            ax.plot(
                *envelope(tube["t"], -tube["k_lo"][:, k]),
                color="C2",
                lw=0.8,
                ls=":",
                label="tube -k_lo, +k_hi",
            )
            ax.plot(*envelope(tube["t"], tube["k_hi"][:, k]), color="C2", lw=0.8, ls=":")
        # scale to the bound (what the guarantee is about); a wide tube runs off the axes
        sel = (t >= w0) & (t <= w1)
        peak = float(np.abs(e[sel if sel.any() else slice(None), k]).max()) if len(t) else 0.0
        bound = _bound_scale(run, pos, k, m)
        top = 1.5 * max(bound, peak, 1e-9)
        ax.set_ylim(-top, top)
        ax.set_ylabel(f"e {names[k]} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("t [s]")
    title = run.metadata.get("name") or run.metadata.get("mission_name", "")
    fig.suptitle(f"Tracking error against its bound: {title}")
    fig.savefig(path)
    return Path(path)


def _bound_scale(run: RunLog, pos: dict | None, k: int, m: int) -> float:
    if pos is not None and "eps_lo" in pos and len(pos["eps_lo"]):
        return float(max(np.max(pos["eps_lo"][:, k]), np.max(pos["eps_hi"][:, k])))
    if "eps_lo" in run.metadata:
        lo = np.broadcast_to(np.asarray(run.metadata["eps_lo"], float), (m,))[k]
        hi = np.broadcast_to(np.asarray(run.metadata["eps_hi"], float), (m,))[k]
        return float(max(lo, hi))
    return 0.0


def _tube_boxes(ref: dict, tube: dict, view: str) -> list[tuple[float, float, float, float]]:
    """Distinct (x0, y0, width, height) rectangles of the tube in a view, to the centimetre."""
    step = max(1, len(tube["t"]) // 300)
    p_at = _interp(ref["t"], ref["p_d"], tube["t"][::step])
    lo, hi = tube["k_lo"][::step], tube["k_hi"][::step]
    if view == "top":  # horizontal east (y), vertical north (x)
        boxes = np.column_stack(
            [p_at[:, 1] - lo[:, 1], p_at[:, 0] - lo[:, 0], lo[:, 1] + hi[:, 1], lo[:, 0] + hi[:, 0]]
        )
    else:  # horizontal north (x), vertical altitude (-z)
        boxes = np.column_stack(
            [p_at[:, 0] - lo[:, 0], -(p_at[:, 2] + hi[:, 2]), lo[:, 0] + hi[:, 0], lo[:, 2] + hi[:, 2]]
        )
    return [tuple(b) for b in np.unique(np.round(boxes, 2), axis=0).tolist()]


def plot_tracking(run: RunLog, path: str | Path) -> Path | None:
    """Setpoint p_d against the flown position (ground truth), per axis."""
    if not run.has(TOPIC_REFERENCE):
        return None
    ref = run.series(TOPIC_REFERENCE)
    truth = run.series(TOPIC_TRUTH) if run.has(TOPIC_TRUTH) else None
    m = ref["p_d"].shape[1]
    names = axis_names(m, run.metadata.get("kind"))
    fig, axes = _figure(m, 1, (9.0, 2.2 * m + 0.8))
    for k in range(m):
        ax = axes[k, 0]
        ax.plot(*envelope(ref["t"], ref["p_d"][:, k]), color="C0", lw=1.2, label="setpoint p_d")
        if truth is not None and "p" in truth:
            ax.plot(*envelope(truth["t"], truth["p"][:, k]), color="C1", lw=0.9, ls="--", label="flown p (truth)")
        ax.set_ylabel(names[k])
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle("Setpoint versus measurement")
    fig.savefig(path)
    return Path(path)


def _draw_obstacles(ax, world: dict, view: str) -> None:
    from matplotlib.patches import Circle, Rectangle

    style = {"facecolor": "0.6", "edgecolor": "0.3", "alpha": 0.7}
    for ob in world.get("obstacles", []):
        kind = ob["type"]
        if kind == "box":
            lo, hi = np.asarray(ob["lo"], float), np.asarray(ob["hi"], float)
            if view == "top":  # horizontal east (y), vertical north (x)
                ax.add_patch(Rectangle((lo[1], lo[0]), hi[1] - lo[1], hi[0] - lo[0], **style))
            else:  # horizontal north (x), vertical altitude (-z)
                ax.add_patch(Rectangle((lo[0], -hi[2]), hi[0] - lo[0], hi[2] - lo[2], **style))
        elif kind == "cylinder":
            (cx, cy), r = ob["center_xy"], float(ob["radius"])
            if view == "top":
                ax.add_patch(Circle((cy, cx), r, **style))
            else:
                ax.add_patch(
                    Rectangle((cx - r, -float(ob["z_hi"])), 2 * r, float(ob["z_hi"]) - float(ob["z_lo"]), **style)
                )
        elif kind == "sphere":
            c, r = np.asarray(ob["center"], float), float(ob["radius"])
            ax.add_patch(Circle((c[1], c[0]) if view == "top" else (c[0], -c[2]), r, **style))


def _near_path(world: dict, ref: dict | None, truth: dict | None, margin: float = 1.0) -> dict:
    """The obstacles whose east extent comes within `margin` of the flight's (for the side view)."""
    pts = [d[key] for d, key in ((ref, "p_d"), (truth, "p")) if d is not None and key in d and len(d[key])]
    if not pts:
        return world
    y = np.concatenate([p[:, 1] for p in pts])
    y_lo, y_hi = float(y.min()) - margin, float(y.max()) + margin
    keep = []
    for ob in world.get("obstacles", []):
        if ob["type"] == "box":
            a, b = ob["lo"][1], ob["hi"][1]
        elif ob["type"] == "cylinder":
            a, b = ob["center_xy"][1] - ob["radius"], ob["center_xy"][1] + ob["radius"]
        elif ob["type"] == "sphere":
            a, b = ob["center"][1] - ob["radius"], ob["center"][1] + ob["radius"]
        else:
            continue
        if b >= y_lo and a <= y_hi:
            keep.append(ob)
    return {**world, "obstacles": keep}


def plot_views(run: RunLog, path: str | Path) -> Path | None:
    """Top (north up, east right) and side (north against altitude) views: obstacles, paths, tube."""
    ref = run.series(TOPIC_REFERENCE) if run.has(TOPIC_REFERENCE) else None
    truth = run.series(TOPIC_TRUTH) if run.has(TOPIC_TRUTH) else None
    if ref is None and truth is None:
        return None
    dims = (ref["p_d"] if ref is not None else truth["p"]).shape[1]
    if dims != 3:
        return None
    world = run.world or {}
    tube = run.series(TOPIC_TUBE) if run.has(TOPIC_TUBE) and ref is not None else None
    fig, axes = _figure(1, 2, (12.0, 5.5))
    for ax, view in zip(axes[0], ("top", "side"), strict=True):
        _draw_obstacles(ax, _near_path(world, ref, truth) if view == "side" else world, view)
        h, v = (1, 0) if view == "top" else (0, 2)
        sign = 1.0 if view == "top" else -1.0
        if tube is not None and "k_lo" in tube:
            from matplotlib.patches import Rectangle

            boxes = _tube_boxes(ref, tube, view)
            few = len(boxes) <= 30  # a corridor of boxes: outline each; a smooth tube: a light swept band
            for i, (x0, y0, w, hgt) in enumerate(boxes):
                ax.add_patch(
                    Rectangle(
                        (x0, y0),
                        w,
                        hgt,
                        facecolor="C2",
                        alpha=0.12 if few else 0.03,
                        edgecolor="C2" if few else "none",
                        lw=0.6,
                        label="tube" if i == 0 else None,
                    )
                )
        if ref is not None:  # at most ~20k points a line: a long log's path would overflow the renderer
            step_d = max(1, len(ref["t"]) // 20000)
            ax.plot(ref["p_d"][::step_d, h], sign * ref["p_d"][::step_d, v], color="C0", lw=1.2, label="planned p_d")
        if truth is not None and "p" in truth:
            step = max(1, len(truth["t"]) // 20000)
            ax.plot(
                truth["p"][::step, h],
                sign * truth["p"][::step, v],
                color="C1",
                lw=0.9,
                ls="--",
                label="flown (truth)",
            )
        if "bounds_lo" in world:
            lo, hi = np.asarray(world["bounds_lo"], float), np.asarray(world["bounds_hi"], float)
            if view == "top":
                ax.set_xlim(lo[1], hi[1])
                ax.set_ylim(lo[0], hi[0])
            else:
                ax.set_xlim(lo[0], hi[0])
                ax.set_ylim(-hi[2], -lo[2])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("east y [m]" if view == "top" else "north x [m]")
        ax.set_ylabel("north x [m]" if view == "top" else "altitude -z [m]")
        ax.set_title("top view" if view == "top" else "side view (obstacles within 1 m of the flight's east range)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.savefig(path)
    return Path(path)


def plot_controls(run: RunLog, path: str | Path) -> Path | None:
    """Position-loop input u and increment du; attitude-loop thrust and torques if recorded."""
    if not run.has(TOPIC_POSITION):
        return None
    pos = run.series(TOPIC_POSITION)
    att = run.series("/control/attitude") if run.has("/control/attitude") else None
    rows = 2 + (2 if att is not None else 0)
    fig, axes = _figure(rows, 1, (9.0, 2.2 * rows + 0.6))
    m = pos["u"].shape[1] if "u" in pos else 0
    names = axis_names(m, run.metadata.get("kind"))
    for row, key in enumerate(("u", "du")):
        ax = axes[row, 0]
        if key in pos:
            for k in range(pos[key].shape[1]):
                ax.plot(*envelope(pos["t"], pos[key][:, k]), lw=0.9, label=f"{key} {names[k]}")
            ax.legend(loc="upper right", fontsize=7, ncol=3)
        ax.set_ylabel(key)
        ax.grid(True, alpha=0.3)
    if att is not None:
        if "thrust" in att:
            thrust = np.asarray(att["thrust"], float).reshape(len(att["t"]), -1)
            axes[2, 0].plot(*envelope(att["t"], thrust[:, 0]), color="C0", lw=0.9)
        axes[2, 0].set_ylabel("thrust")
        if "tau" in att:
            for k in range(att["tau"].shape[1]):
                axes[3, 0].plot(*envelope(att["t"], att["tau"][:, k]), lw=0.9, label=f"tau {'xyz'[k % 3]}")
            axes[3, 0].legend(loc="upper right", fontsize=7, ncol=3)
        axes[3, 0].set_ylabel("tau")
        for r in (2, 3):
            axes[r, 0].grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle("Control inputs")
    fig.savefig(path)
    return Path(path)


def plot_run(run: RunLog, out_dir: str | Path, prefix: str | None = None) -> list[Path]:
    """All figures of a run into out_dir as <prefix>_{errors,tracking,views,controls}.png.

    Raises ValueError (and creates nothing) if the log holds nothing to plot."""
    if not any(run.has(t) for t in (TOPIC_TRUTH, TOPIC_REFERENCE, TOPIC_POSITION)):
        why = "" if run.complete else f"; the log is truncated: {run.stopped}"
        raise ValueError(
            f"{run.path}: nothing to plot: no {TOPIC_TRUTH}, {TOPIC_REFERENCE} or {TOPIC_POSITION} messages{why}"
        )
    run.load(PLOT_FIELDS)  # one pass over the chunks, only the plotted columns
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    prefix = prefix or run.path.stem
    made = []
    for name, fn in (
        ("errors", plot_errors),
        ("tracking", plot_tracking),
        ("views", plot_views),
        ("controls", plot_controls),
    ):
        if name == "controls":
            run.release()
            run.load(CONTROL_FIELDS)
        p = fn(run, out_dir / f"{prefix}_{name}.png")
        if p is not None:
            made.append(p)
    return made


def plot_compare(runs: list[RunLog], labels: list[str], path: str | Path) -> Path | None:
    """The error of each run, per axis, on shared axes with the first run's bounds."""
    errs = [_error(r) for r in runs]
    if not any(errs):
        return None
    m = max(e[1].shape[1] for e in errs if e is not None)
    names = axis_names(m, runs[0].metadata.get("kind"))
    fig, axes = _figure(m, 1, (9.0, 2.3 * m + 0.8))
    for idx, (err, label) in enumerate(zip(errs, labels, strict=True)):
        if err is None:
            continue
        t, e, _ = err
        for k in range(min(m, e.shape[1])):
            axes[k, 0].plot(*envelope(t, e[:, k]), color=f"C{idx}", lw=0.9, label=label)
    first = runs[0]
    if first.has(TOPIC_POSITION) and "eps_lo" in first.series(TOPIC_POSITION):
        pos = first.series(TOPIC_POSITION)
        for k in range(m):
            lo = _hold(pos["t"], pos["eps_lo"], pos["t"])[:, k]
            axes[k, 0].plot(*envelope(pos["t"], -lo), color="C3", ls="--", lw=1.0)
            axes[k, 0].plot(*envelope(pos["t"], pos["eps_hi"][:, k]), color="C3", ls="--", lw=1.0)
    for k in range(m):
        axes[k, 0].set_ylabel(f"e {names[k]}")
        axes[k, 0].grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle("Runs compared: tracking error")
    fig.savefig(path)
    return Path(path)
