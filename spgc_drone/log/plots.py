"""PNG figures of a run (headless: matplotlib Figure objects with the Agg canvas, no pyplot state).

- errors:   each axis of the error against its bounds over time, as the paper's Fig. 3 / Fig. 6
- tracking: setpoint p_d against the flown (ground-truth) position, per axis
- views:    top and two side views: obstacles cut at the band flown near them, planned and flown paths,
            the certified tube (the eps box grown by d_q, swept along p_d)
- controls: the position loop's u and du, and the attitude loop's thrust and torques

Every axis carries its unit, and a legend lists only the labelled artists that show inside its axes.
Each figure has a builder (errors_figure, ...) returning the matplotlib Figure, and a plot_* that saves it.

Long logs are reduced to a min/max envelope per pixel column, so a one-sample spike still shows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spgc_drone.log import plots_stream
from spgc_drone.log.evidence import (
    TOPIC_POSITION,
    TOPIC_REFERENCE,
    TOPIC_TRUTH,
    TOPIC_TUBE,
    _hold,
    _interp,
    axis_names,
    tracking_window,
)
from spgc_drone.log.reader import RunLog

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
    """Rows of time series on one shared time axis (its ticks and label [s] on the bottom row)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=110, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True)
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


def _shown(ax, artist) -> bool:
    """Whether an artist puts anything inside the axes' view (a legend lists only what is drawn)."""
    from matplotlib.lines import Line2D

    if not artist.get_visible():
        return False
    ax.get_xlim(), ax.get_ylim()  # apply a pending autoscale before reading the data transform
    box = ax.bbox
    if isinstance(artist, Line2D):
        xy = artist.get_xydata()
        if len(xy) == 0:
            return False
        pts = artist.get_transform().transform(xy)
        inside = (
            (pts[:, 0] >= box.x0 - 0.5)
            & (pts[:, 0] <= box.x1 + 0.5)
            & (pts[:, 1] >= box.y0 - 0.5)
            & (pts[:, 1] <= box.y1 + 0.5)
        )
        return bool(inside.any())
    ext = artist.get_window_extent()
    return bool(ext.x1 >= box.x0 and ext.x0 <= box.x1 and ext.y1 >= box.y0 and ext.y0 <= box.y1)


def _legend(ax, owner=None, **kwargs):
    """A legend of the labelled artists that show inside the axes (one Axes or a list, for a legend of the
    figure `owner`); none if nothing labelled shows."""
    seen: dict[str, object] = {}
    for one in ax if isinstance(ax, list) else [ax]:
        for artist in [*one.lines, *one.patches, *one.collections]:
            label = str(artist.get_label())
            if label.startswith("_") or label in seen or not _shown(one, artist):
                continue
            seen[label] = artist
    if not seen:
        return None
    return (owner or ax).legend(list(seen.values()), list(seen.keys()), **kwargs)


def _error(run: RunLog) -> tuple[np.ndarray, np.ndarray, str] | None:
    if run.has(plots_stream.ERROR):  # a long log's error, computed while it was streamed
        err = run.series(plots_stream.ERROR)
        return err["t"], err["e"], "true e = p - p_d"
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


def errors_figure(run: RunLog):
    """Each axis of e against -eps_lo and +eps_hi (and the tube if it fits the axes), as the paper's Fig. 3 / 6.

    The true error is solid; the controller's measured e1 is drawn dashed on top, so it shows where the two
    coincide. The axes are scaled to the bound; a tube (corridor) wider than that is named in a note instead
    of a legend entry for lines that are off the axes."""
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
        ax.plot(*envelope(t, e[:, k]), color="C0", lw=1.6, label=label, zorder=3)
        if pos is not None and "e1" in pos and label != "measured e1":
            ax.plot(*envelope(pos["t"], pos["e1"][:, k]), color="C1", lw=0.9, ls="--", label="measured e1",
                    zorder=4)
        if pos is not None and "eps_lo" in pos:
            ax.plot(*envelope(pos["t"], -pos["eps_lo"][:, k]), color="C3", lw=1.2, ls="--",
                    label="bound -eps_lo, +eps_hi")
            ax.plot(*envelope(pos["t"], pos["eps_hi"][:, k]), color="C3", lw=1.2, ls="--")
        elif "eps_lo" in run.metadata:
            lo = np.broadcast_to(np.asarray(run.metadata["eps_lo"], float), (m,))[k]
            hi = np.broadcast_to(np.asarray(run.metadata["eps_hi"], float), (m,))[k]
            ax.axhline(-lo, color="C3", ls="--", lw=1.2, label="bound -eps_lo, +eps_hi")
            ax.axhline(hi, color="C3", ls="--", lw=1.2)
        # scale to the bound (what the guarantee is about); a wide tube runs off the axes
        sel = (t >= w0) & (t <= w1)
        peak = float(np.abs(e[sel if sel.any() else slice(None), k]).max()) if len(t) else 0.0
        bound = _bound_scale(run, pos, k, m)
        top = 1.5 * max(bound, peak, 1e-9)
        if tube is not None and "k_lo" in tube and len(tube["t"]):
            k_lo, k_hi = tube["k_lo"][:, k], tube["k_hi"][:, k]
            if min(float(k_lo.min()), float(k_hi.min())) < top:
                ax.plot(*envelope(tube["t"], -k_lo), color="C2", lw=0.8, ls=":", label="tube -k_lo, +k_hi")
                ax.plot(*envelope(tube["t"], k_hi), color="C2", lw=0.8, ls=":")
            else:
                ax.text(0.01, 0.03, f"tube k_lo, k_hi >= {min(float(k_lo.min()), float(k_hi.min())):.2f} m "
                        "(off the axes)", transform=ax.transAxes, fontsize=7, color="C2")
        ax.set_ylim(-top, top)
        ax.set_ylabel(f"e {names[k]} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    _legend(axes[0, 0], loc="upper right", fontsize=7, ncol=3)
    title = run.metadata.get("name") or run.metadata.get("mission_name", "")
    fig.suptitle(f"Tracking error against its bound: {title}")
    return fig


def plot_errors(run: RunLog, path: str | Path) -> Path | None:
    """errors_figure into a PNG."""
    return _save(errors_figure(run), path)


def _save(fig, path: str | Path) -> Path | None:
    if fig is None:
        return None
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


def _position_unit(run: RunLog) -> tuple[str, str]:
    """(unit of u, unit of a position coordinate): the drone's u is a thrust vector, the arm's joint torques."""
    return ("N m" if run.metadata.get("kind") == "arm" else "N"), "m"


def tracking_figure(run: RunLog):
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
        ax.set_ylabel(f"{names[k]} [m]" + (" (NED: down)" if names[k] == "z" and m == 3 else ""))
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    _legend(axes[0, 0], loc="upper right", fontsize=8)
    fig.suptitle("Setpoint versus measurement")
    return fig


def plot_tracking(run: RunLog, path: str | Path) -> Path | None:
    """tracking_figure into a PNG."""
    return _save(tracking_figure(run), path)


# Views in display coordinates c = (north x, east y, altitude -z): (horizontal, vertical, depth) indices.
VIEWS = {
    "top": (1, 0, 2),
    "side_north": (0, 2, 1),
    "side_east": (1, 2, 0),
}
_AXIS_LABEL = ("north x [m]", "east y [m]", "altitude -z [m]")


def _display(p: np.ndarray) -> np.ndarray:
    """NED points (N, 3) to (north, east, altitude)."""
    return np.column_stack([p[:, 0], p[:, 1], -p[:, 2]])


def _solid(ob: dict) -> tuple[str, dict] | None:
    """An obstacle in display coordinates: ('box', lo, hi) | ('cylinder', centre (n, e), r, alt range) | ball."""
    kind = ob["type"]
    if kind == "box":
        lo, hi = np.asarray(ob["lo"], float), np.asarray(ob["hi"], float)
        return "box", {"lo": np.array([lo[0], lo[1], -hi[2]]), "hi": np.array([hi[0], hi[1], -lo[2]])}
    if kind == "cylinder":
        (cx, cy), r = ob["center_xy"], float(ob["radius"])
        return "cylinder", {"c": np.array([cx, cy]), "r": r, "a": (-float(ob["z_hi"]), -float(ob["z_lo"]))}
    if kind == "sphere":
        c = np.asarray(ob["center"], float)
        return "sphere", {"c": np.array([c[0], c[1], -c[2]]), "r": float(ob["radius"])}
    return None


def _footprint(solid: tuple[str, dict], h: int, v: int) -> tuple:
    """The whole obstacle projected on the view plane: ('rect', h0, v0, h1, v1) or ('circle', ch, cv, r)."""
    kind, s = solid
    if kind == "box":
        return "rect", s["lo"][h], s["lo"][v], s["hi"][h], s["hi"][v]
    if kind == "sphere":
        return "circle", s["c"][h], s["c"][v], s["r"]
    if v == 0 and h == 1:  # cylinder seen from above
        return "circle", s["c"][1], s["c"][0], s["r"]
    return "rect", s["c"][h] - s["r"], s["a"][0], s["c"][h] + s["r"], s["a"][1]


def _slice(solid: tuple[str, dict], h: int, v: int, d: int, band: tuple[float, float]) -> tuple | None:
    """The part of the obstacle whose depth coordinate lies in band, projected on the view plane; None if empty.

    Boxes and the extruded direction of a cylinder keep their footprint when they reach into the band; a ball
    (and a cylinder seen from the side) is cut where it comes nearest the band: a disc (strip) of the radius
    (half-width) at the band's depth closest to the centre."""
    kind, s = solid
    b0, b1 = band
    if kind == "box":
        return _footprint(solid, h, v) if s["hi"][d] >= b0 and s["lo"][d] <= b1 else None
    if kind == "sphere":
        c = s["c"][d]
        gap = float(np.clip(c, b0, b1)) - c
        if abs(gap) >= s["r"]:
            return None
        return "circle", s["c"][h], s["c"][v], float(np.sqrt(s["r"] ** 2 - gap**2))
    if d == 2:  # cylinder cut by an altitude band: its disc, if the band meets its height range
        return _footprint(solid, h, v) if s["a"][1] >= b0 and s["a"][0] <= b1 else None
    c = s["c"][d]
    gap = float(np.clip(c, b0, b1)) - c
    if abs(gap) >= s["r"]:
        return None
    w = float(np.sqrt(s["r"] ** 2 - gap**2))
    return "rect", s["c"][h] - w, s["a"][0], s["c"][h] + w, s["a"][1]


def _within(shape: tuple, ph: np.ndarray, pv: np.ndarray, grow: float) -> np.ndarray:
    """Which points (ph, pv) lie within `grow` of a view-plane shape."""
    if shape[0] == "rect":
        _, h0, v0, h1, v1 = shape
        dh = np.maximum(np.maximum(h0 - ph, ph - h1), 0.0)
        dv = np.maximum(np.maximum(v0 - pv, pv - v1), 0.0)
        return np.hypot(dh, dv) <= grow
    _, ch, cv, r = shape
    return np.hypot(ph - ch, pv - cv) <= r + grow


def _patch(shape: tuple, **style):
    from matplotlib.patches import Circle, Rectangle

    if shape[0] == "rect":
        _, h0, v0, h1, v1 = shape
        return Rectangle((h0, v0), h1 - h0, v1 - v0, **style)
    _, ch, cv, r = shape
    return Circle((ch, cv), r, **style)


SLICED = "obstacle, cut at the flown band"
AWAY = "obstacle only outside the flown band (outline)"


def _depth_gap(solid: tuple[str, dict], d: int, depth: np.ndarray) -> np.ndarray:
    """How far each depth coordinate lies from where the obstacle is thickest along the depth axis."""
    kind, s = solid
    if kind == "box":
        lo, hi = s["lo"][d], s["hi"][d]
    elif kind == "sphere":
        lo = hi = s["c"][d]
    elif d == 2:
        lo, hi = s["a"]
    else:
        lo = hi = s["c"][d]
    return np.abs(np.clip(depth, lo, hi) - depth)


def view_obstacles(world: dict, flown: np.ndarray, view: str, reach: float) -> list[tuple[str, tuple]]:
    """The obstacles of a view as (SLICED or AWAY, view-plane shape), cut where the vehicle flew.

    flown is (N, 3) in display coordinates; reach is how far the vehicle's body may be from a point of it
    (d_q, plus eps for a reference). The points that decide an obstacle are those crossing it in the picture
    (within reach of its projection), else those passing close by (within 2 reach). The cut is taken at the
    depth of the one of them nearest the obstacle in depth, +- reach: drawn filled if the obstacle is solid
    there, else its projection is an outline (the flight passed over, under or beside it). So where the path
    is drawn across a filled obstacle, the flight did cross its projection within reach of a depth where it
    is solid. An obstacle the flight never comes near is cut at the depth band of the whole flight (+- reach)
    and left out if that is empty."""
    h, v, d = VIEWS[view]
    out = []
    if len(flown) == 0:
        return out
    whole = (float(flown[:, d].min()) - reach, float(flown[:, d].max()) + reach)
    for ob in world.get("obstacles", []):
        solid = _solid(ob)
        if solid is None:
            continue
        foot = _footprint(solid, h, v)
        near = _within(foot, flown[:, h], flown[:, v], reach)
        if not near.any():
            near = _within(foot, flown[:, h], flown[:, v], 2.0 * reach)
        if near.any():
            depth = flown[near, d]
            at = float(depth[int(np.argmin(_depth_gap(solid, d, depth)))])
            cut = _slice(solid, h, v, d, (at - reach, at + reach))
            out.append((SLICED, cut) if cut is not None else (AWAY, foot))
        else:
            cut = _slice(solid, h, v, d, whole)
            if cut is not None:
                out.append((SLICED, cut))
    return out


def _eps_at(run: RunLog, t: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """eps_lo, eps_hi (N, 3) at times t: the logged (possibly time-varying) bound, else the mission's."""
    pos = run.series(TOPIC_POSITION) if run.has(TOPIC_POSITION) else None
    if pos is not None and "eps_lo" in pos and len(pos["t"]):
        return _hold(pos["t"], pos["eps_lo"], t), _hold(pos["t"], pos["eps_hi"], t)
    if "eps_lo" in run.metadata:
        lo = np.broadcast_to(np.asarray(run.metadata["eps_lo"], float), (3,))
        hi = np.broadcast_to(np.asarray(run.metadata.get("eps_hi", run.metadata["eps_lo"]), float), (3,))
        return np.tile(lo, (len(t), 1)), np.tile(hi, (len(t), 1))
    return None


def certified_tube(p_d: np.ndarray, eps_lo: np.ndarray, eps_hi: np.ndarray, d_q: float, view: str):
    """The certified tube in a view: the eps box around p_d(t) grown by d_q, swept along p_d, as one
    matplotlib Path (the union of the boxes, rasterised at a few mm and traced), or None.

    p_d, eps_lo, eps_hi are NED (N, 3); the box is [p_d - eps_lo - d_q, p_d + eps_hi + d_q] per axis (a box
    around the eps box grown by the ball of radius d_q, so it covers the certified set)."""
    import contourpy
    from matplotlib.path import Path as MplPath

    h, v, _ = VIEWS[view]
    c = _display(p_d)
    lo = np.column_stack([eps_lo[:, 0], eps_lo[:, 1], eps_hi[:, 2]]) + d_q  # altitude = -z swaps the sides
    hi = np.column_stack([eps_hi[:, 0], eps_hi[:, 1], eps_lo[:, 2]]) + d_q
    if len(c) == 0:
        return None
    h0, h1 = float((c[:, h] - lo[:, h]).min()), float((c[:, h] + hi[:, h]).max())
    v0, v1 = float((c[:, v] - lo[:, v]).min()), float((c[:, v] + hi[:, v]).max())
    half = float(min(lo[:, [h, v]].min(), hi[:, [h, v]].min()))
    res = max(half / 10.0, max(h1 - h0, v1 - v0) / 2000.0, 1e-4)
    # keep a sample whenever the reference has moved half a cell (or the bound changed)
    step = np.r_[0.0, np.hypot(np.diff(c[:, h]), np.diff(c[:, v]))]
    keep = np.flatnonzero(np.diff(np.floor(np.cumsum(step) / (0.5 * res)), prepend=-1.0) > 0)
    keep = np.union1d(keep, np.flatnonzero(np.any(np.diff(lo, axis=0, prepend=lo[:1] - 1) != 0, axis=1)))
    nh, nv = int(np.ceil((h1 - h0) / res)) + 4, int(np.ceil((v1 - v0) / res)) + 4
    mask = np.zeros((nv, nh), float)
    # grid node i sits at h0 + (i - 1) res; mark the nodes within half a cell of each box, so the traced
    # outline (half-way between nodes) lies outside the box by at most one cell: it never under-draws
    for i in keep:
        a0 = int(np.ceil((c[i, h] - lo[i, h] - 0.5 * res - h0) / res)) + 1
        a1 = int(np.floor((c[i, h] + hi[i, h] + 0.5 * res - h0) / res)) + 1
        b0 = int(np.ceil((c[i, v] - lo[i, v] - 0.5 * res - v0) / res)) + 1
        b1 = int(np.floor((c[i, v] + hi[i, v] + 0.5 * res - v0) / res)) + 1
        mask[b0 : b1 + 1, a0 : a1 + 1] = 1.0
    xs = h0 + (np.arange(nh) - 1) * res
    ys = v0 + (np.arange(nv) - 1) * res
    gen = contourpy.contour_generator(xs, ys, mask, fill_type=contourpy.FillType.OuterCode)
    polys, codes = gen.filled(0.5, 1.5)
    if not polys:
        return None
    return MplPath(np.concatenate(polys), np.concatenate(codes))


def views_figure(run: RunLog):
    """Top view (north up, east right) and two side views (north and east against altitude) of a run.

    Obstacles are cut at the band the vehicle flew near each of them (view_obstacles); the green region is
    the certified tube (certified_tube), not the planner's corridor."""
    ref = run.series(TOPIC_REFERENCE) if run.has(TOPIC_REFERENCE) else None
    truth = run.series(TOPIC_TRUTH) if run.has(TOPIC_TRUTH) else None
    if ref is None and truth is None:
        return None
    dims = (ref["p_d"] if ref is not None else truth["p"]).shape[1]
    if dims != 3:
        return None
    paths = []
    if ref is not None and "p_d" in ref:
        step_d = max(1, len(ref["t"]) // 20000)  # a long log's full path would overflow the renderer
        paths.append(("planned p_d", ref["p_d"][::step_d], {"color": "C0", "lw": 1.4}))
    if truth is not None and "p" in truth:
        step = max(1, len(truth["t"]) // 20000)
        paths.append(("flown (truth)", truth["p"][::step], {"color": "C1", "lw": 0.9, "ls": "--"}))
    eps = _eps_at(run, ref["t"]) if ref is not None else None
    tube = (ref["p_d"], eps[0], eps[1]) if eps is not None else None
    return draw_views(run.world or {}, paths, tube, float(run.metadata.get("d_q", 0.0)))


def draw_views(world: dict, paths: list[tuple[str, np.ndarray, dict]],
               tube: tuple[np.ndarray, np.ndarray, np.ndarray] | None, d_q: float, title: str = "",
               cut_by: np.ndarray | None = None):
    """The three views of a world (world_to_dict form): obstacles cut where the vehicle goes (view_obstacles
    on the NED points cut_by, default all paths), the certified tube of (p_d, eps_lo, eps_hi) grown by d_q,
    and each (label, NED points, line style) path. Returns the Figure; its first axes is the top view."""
    from matplotlib.figure import Figure
    from matplotlib.patches import PathPatch

    shown = [(label, _display(np.asarray(p, float)), style) for label, p, style in paths]
    flown = np.concatenate([p for _, p, _ in shown]) if shown else np.zeros((0, 3))
    if cut_by is not None:
        flown = _display(np.asarray(cut_by, float))
    reach = d_q + (float(max(np.max(tube[1]), np.max(tube[2]))) if tube is not None and len(tube[0]) else 0.0)
    fig = Figure(figsize=(13.0, 7.2), dpi=110, layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.15))
    axes = {"top": fig.add_subplot(grid[:, 0]), "side_north": fig.add_subplot(grid[0, 1]),
            "side_east": fig.add_subplot(grid[1, 1])}
    titles = {
        "top": "top view: obstacles cut at the altitudes flown near them",
        "side_north": "side view from the east: cut at the east positions flown",
        "side_east": "side view from the south: cut at the north positions flown",
    }
    b_lo = _display(np.asarray(world["bounds_lo"], float)[None]) if "bounds_lo" in world else None
    b_hi = _display(np.asarray(world["bounds_hi"], float)[None]) if "bounds_hi" in world else None
    for view, ax in axes.items():
        h, v, _ = VIEWS[view]
        for kind, shape in view_obstacles(world, flown, view, reach):
            if kind == SLICED:
                ax.add_patch(_patch(shape, facecolor="0.6", edgecolor="0.3", alpha=0.75, label=SLICED))
            else:
                ax.add_patch(_patch(shape, facecolor="none", edgecolor="0.45", ls=":", lw=0.8, label=AWAY))
        if tube is not None:
            region = certified_tube(tube[0], tube[1], tube[2], d_q, view)
            if region is not None:
                ax.add_patch(PathPatch(region, facecolor="C2", alpha=0.25, edgecolor="C2", lw=0.6,
                                       label="certified tube: eps box + d_q along p_d"))
        for label, p, style in shown:
            ax.plot(p[:, h], p[:, v], label=label, **style)
        if b_lo is not None:
            lo, hi = np.minimum(b_lo[0], b_hi[0]), np.maximum(b_lo[0], b_hi[0])
            ax.set_xlim(lo[h], hi[h])
            ax.set_ylim(lo[v], hi[v])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(_AXIS_LABEL[h])
        ax.set_ylabel(_AXIS_LABEL[v])
        ax.set_title(titles[view], fontsize=9)
        ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    _legend(list(axes.values()), fig, loc="outside lower center", fontsize=8, ncol=5)
    return fig


def plot_views(run: RunLog, path: str | Path) -> Path | None:
    """views_figure into a PNG."""
    return _save(views_figure(run), path)


def controls_figure(run: RunLog):
    """Position-loop input u and increment du; attitude-loop thrust and torques if recorded."""
    if not run.has(TOPIC_POSITION):
        return None
    pos = run.series(TOPIC_POSITION)
    att = run.series("/control/attitude") if run.has("/control/attitude") else None
    rows = 2 + (2 if att is not None else 0)
    fig, axes = _figure(rows, 1, (9.0, 2.2 * rows + 0.6))
    m = pos["u"].shape[1] if "u" in pos else 0
    names = axis_names(m, run.metadata.get("kind"))
    u_unit, _ = _position_unit(run)
    what = {"u": f"u [{u_unit}]", "du": f"du [{u_unit} per step]"}
    for row, key in enumerate(("u", "du")):
        ax = axes[row, 0]
        if key in pos:
            for k in range(pos[key].shape[1]):
                ax.plot(*envelope(pos["t"], pos[key][:, k]), lw=0.9, label=f"{key} {names[k]}")
        ax.set_ylabel(what[key])
        ax.grid(True, alpha=0.3)
    if att is not None:
        if "thrust" in att:
            thrust = np.asarray(att["thrust"], float).reshape(len(att["t"]), -1)
            axes[2, 0].plot(*envelope(att["t"], thrust[:, 0]), color="C0", lw=0.9, label="collective thrust")
        axes[2, 0].set_ylabel("thrust [N]")
        if "tau" in att:
            for k in range(att["tau"].shape[1]):
                axes[3, 0].plot(*envelope(att["t"], att["tau"][:, k]), lw=0.9, label=f"tau {'xyz'[k % 3]}")
        axes[3, 0].set_ylabel("body torque tau [N m]")
        for r in (2, 3):
            axes[r, 0].grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    for r in range(rows):
        _legend(axes[r, 0], loc="upper right", fontsize=7, ncol=3)
    fig.suptitle("Control inputs")
    return fig


def plot_controls(run: RunLog, path: str | Path) -> Path | None:
    """controls_figure into a PNG."""
    return _save(controls_figure(run), path)


def plot_run(run: RunLog, out_dir: str | Path, prefix: str | None = None) -> list[Path]:
    """All figures of a run into out_dir as <prefix>_{errors,tracking,views,controls}.png.

    Raises ValueError (and creates nothing) if the log holds nothing to plot."""
    if not any(run.has(t) for t in (TOPIC_TRUTH, TOPIC_REFERENCE, TOPIC_POSITION)):
        why = "" if run.complete else f"; the log is truncated: {run.stopped}"
        raise ValueError(
            f"{run.path}: nothing to plot: no {TOPIC_TRUTH}, {TOPIC_REFERENCE} or {TOPIC_POSITION} messages{why}"
        )
    long = plots_stream.is_long(run, PLOT_FIELDS) or plots_stream.is_long(run, CONTROL_FIELDS)
    if long:  # reduced while streamed: bounded memory (spgc_drone.log.plots_stream)
        run = plots_stream.reduced(run, PLOT_FIELDS, error=True)  # type: ignore[assignment]
    else:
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
        if name == "controls" and long:
            run = plots_stream.reduced(run._run, CONTROL_FIELDS)  # type: ignore[attr-defined]
        elif name == "controls":
            run.release()
            run.load(CONTROL_FIELDS)
        p = fn(run, out_dir / f"{prefix}_{name}.png")
        if p is not None:
            made.append(p)
    return made


def compare_figure(runs: list[RunLog], labels: list[str]):
    """The error of each run, per axis, on shared axes with the first run's bounds (a long run reduced while
    streamed, spgc_drone.log.plots_stream)."""
    runs = [plots_stream.reduced(r, PLOT_FIELDS, error=True) if plots_stream.is_long(r, PLOT_FIELDS) else r
            for r in runs]  # type: ignore[misc]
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
            # later runs thinner on top, so a run that coincides with another still shows
            axes[k, 0].plot(*envelope(t, e[:, k]), color=f"C{idx}", lw=max(2.6 - 0.7 * idx, 0.8), label=label)
    first = runs[0]
    if first.has(TOPIC_POSITION) and "eps_lo" in first.series(TOPIC_POSITION):
        pos = first.series(TOPIC_POSITION)
        for k in range(m):
            lo = _hold(pos["t"], pos["eps_lo"], pos["t"])[:, k]
            axes[k, 0].plot(*envelope(pos["t"], -lo), color="C3", ls="--", lw=1.0,
                            label=f"bound of {labels[0]}: -eps_lo, +eps_hi")
            axes[k, 0].plot(*envelope(pos["t"], pos["eps_hi"][:, k]), color="C3", ls="--", lw=1.0)
    for k in range(m):
        axes[k, 0].set_ylabel(f"e {names[k]} [m]")
        axes[k, 0].grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    _legend(axes[0, 0], loc="upper right", fontsize=8)
    fig.suptitle("Runs compared: tracking error")
    return fig


def plot_compare(runs: list[RunLog], labels: list[str], path: str | Path) -> Path | None:
    """compare_figure into a PNG."""
    return _save(compare_figure(runs, labels), path)
