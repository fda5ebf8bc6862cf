"""Plots that do not mislead, on real MCAP files: legends list what is drawn, axes carry units, the views cut
obstacles at the band flown, campaign plots show the factors varied, and the Foxglove layout names real data."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.lines import Line2D

from spgc_drone.cli import main
from spgc_drone.log import plots as P  # noqa: N812
from spgc_drone.log.foxglove_layout import foxglove_layout
from spgc_drone.log.reader import open_log
from spgc_drone.log.synthetic import write_synthetic_run

D_Q = 0.27  # write_synthetic_run's vehicle radius
# The synthetic path: a circle of radius 3 m around the origin at altitude 2 + 0.1 t (NED z = -2 - 0.1 t).
SPHERE_ALT = 3.3
SLICE_WORLD = {
    "bounds_lo": [-6.0, -6.0, -9.0],
    "bounds_hi": [6.0, 6.0, 0.0],
    "obstacles": [
        # a pillar from the floor to 8 m on the path at (0, 3): solid at the flown altitude
        {"type": "box", "lo": [-0.5, 2.5, -8.0], "hi": [0.5, 3.5, 0.0]},
        # a block from 5 to 8 m above the path at (3, 0): the flight passes under it
        {"type": "box", "lo": [2.5, -0.5, -8.0], "hi": [3.5, 0.5, -5.0]},
        # a ball at 6 m over the centre, far from the path: outside every band, not drawn from above
        {"type": "sphere", "center": [0.0, 0.0, -6.0], "radius": 0.7},
        # a ball on the path at (-3, 0) reaching from 2.3 to 4.3 m: cut at the flown altitude
        {"type": "sphere", "center": [-3.0, 0.0, -SPHERE_ALT], "radius": 1.0},
    ],
}


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    """A real MCAP log: the synthetic circle flown through SLICE_WORLD for one full turn at 100 Hz."""
    src = write_synthetic_run(tmp_path_factory.mktemp("log"), 12.6, 100.0, mavlink=False, world=SLICE_WORLD)
    run = open_log(src.path)
    run.load(P.PLOT_FIELDS)
    return src, run


def _inside(ax, artist) -> bool:
    """Drawn inside the axes (display coordinates, after a draw): the test's own reading of 'visible'."""
    box = ax.get_window_extent()
    if isinstance(artist, Line2D):
        pts = artist.get_transform().transform(artist.get_xydata())
        return bool(np.any((pts[:, 0] >= box.x0 - 1) & (pts[:, 0] <= box.x1 + 1)
                           & (pts[:, 1] >= box.y0 - 1) & (pts[:, 1] <= box.y1 + 1)))
    ext = artist.get_window_extent()
    return ext.x1 >= box.x0 and ext.x0 <= box.x1 and ext.y1 >= box.y0 and ext.y0 <= box.y1


def _check_legends(fig) -> list[str]:
    """Every legend entry names an artist drawn inside its axes, and every labelled artist drawn is listed."""
    fig.canvas.draw()
    legends = [(ax, ax.get_legend()) for ax in fig.axes if ax.get_legend() is not None]
    legends += [(fig.axes, lg) for lg in fig.legends]
    listed_all = []
    for owner, legend in legends:
        axes = owner if isinstance(owner, list) else [owner]
        listed = [t.get_text() for t in legend.get_texts()]
        drawn = {str(a.get_label()) for ax in axes for a in [*ax.lines, *ax.patches, *ax.collections]
                 if not str(a.get_label()).startswith("_") and _inside(ax, a)}
        assert sorted(listed) == sorted(drawn), (listed, drawn)
        listed_all += listed
    return listed_all


def _check_units(fig) -> None:
    """Every axis that shows tick labels has a label with its unit in brackets."""
    fig.canvas.draw()
    for ax in fig.axes:
        if not ax.axison or not (ax.lines or ax.patches or ax.collections):
            continue
        for label, ticks in ((ax.get_xlabel(), ax.get_xticklabels()), (ax.get_ylabel(), ax.get_yticklabels())):
            if any(t.get_visible() and t.get_text() for t in ticks):
                assert "[" in label and "]" in label, (ax.get_title(), label)


def test_run_figures_list_only_what_is_drawn_with_units(run_log, tmp_path):
    _, run = run_log
    for build in (P.errors_figure, P.tracking_figure, P.views_figure, P.controls_figure):
        fig = build(run)
        assert fig is not None
        _check_legends(fig)
        _check_units(fig)
    fig = P.compare_figure([run, run], ["a", "b"])
    assert set(_check_legends(fig)) == {"a", "b", "bound of a: -eps_lo, +eps_hi"}
    _check_units(fig)


def test_error_plot_draws_measured_e1_on_top_and_names_an_off_scale_tube(run_log):
    _, run = run_log
    fig = P.errors_figure(run)
    listed = _check_legends(fig)
    assert "measured e1" in listed and "true e = p - p_d" in listed
    ax = fig.axes[0]
    line = {ln.get_label(): ln for ln in ax.lines}
    assert line["measured e1"].get_zorder() > line["true e = p - p_d"].get_zorder()
    # the synthetic tube is 4 eps wide, the axes 1.5 eps: no legend entry, a note instead
    assert "tube -k_lo, +k_hi" not in listed
    assert any("off the axes" in t.get_text() for t in ax.texts)


def test_top_view_draws_obstacles_cut_at_the_flown_band(run_log):
    src, run = run_log
    fig = P.views_figure(run)
    top = fig.axes[0]
    assert top.get_xlabel() == "east y [m]" and top.get_ylabel() == "north x [m]"
    filled = [p for p in top.patches if p.get_label() == P.SLICED]
    outlined = [p for p in top.patches if p.get_label() == P.AWAY]
    # pillar and the cut ball filled, the block over the path outlined, the high far ball absent
    assert len(filled) == 2 and len(outlined) == 1
    assert outlined[0].get_facecolor()[3] == 0  # an outline: not filled
    assert math.isclose(outlined[0].get_x(), -0.5) and math.isclose(outlined[0].get_y(), 2.5)  # (east, north)
    ball = next(p for p in filled if hasattr(p, "get_radius"))
    # expected cut: at the flown altitude nearest the ball's centre among the points crossing it in the
    # picture (within r + reach of its centre), reach = d_q + eps (the certified set's half-width)
    reach = D_Q + 0.05
    p = np.concatenate([src.p_d, src.p])
    near = np.hypot(p[:, 0] + 3.0, p[:, 1]) <= 1.0 + reach
    alt = -p[near, 2]
    gap = max(float(np.min(np.abs(alt - SPHERE_ALT))) - reach, 0.0)
    assert gap > 0.1  # the test means something: the flight stays below the ball's equator
    assert ball.get_radius() == pytest.approx(math.sqrt(1.0 - gap**2), abs=1e-9)
    assert ball.get_radius() < 0.99


def test_side_views_cut_the_lateral_band_and_the_tube_is_the_eps_box_grown_by_d_q(run_log):
    src, run = run_log
    fig = P.views_figure(run)
    side = fig.axes[1]  # north against altitude, cut along east
    assert side.get_xlabel() == "north x [m]" and side.get_ylabel() == "altitude -z [m]"
    # the far ball at 6 m over the centre: the path comes within d_q of its side projection nowhere
    # near its east position (the circle is at east +-3 when north is 0), so it is an outline or absent
    shapes = P.view_obstacles(SLICE_WORLD, P._display(np.concatenate([src.p_d, src.p])), "side_north",
                              D_Q + 0.05)
    assert [k for k, _ in shapes].count(P.SLICED) == sum(p.get_label() == P.SLICED for p in side.patches)
    tube = [p for p in side.patches if p.get_label().startswith("certified tube")]
    assert len(tube) == 1
    ext = tube[0].get_path().get_extents()
    half = 0.05 + D_Q
    cell = half / 10  # the outline is traced on a grid: never inside the box, at most one cell outside
    assert src.p_d[:, 0].min() - half - cell <= ext.x0 <= src.p_d[:, 0].min() - half
    assert src.p_d[:, 0].max() + half <= ext.x1 <= src.p_d[:, 0].max() + half + cell
    assert -src.p_d[:, 2].max() - half - cell <= ext.y0 <= -src.p_d[:, 2].max() - half
    assert -src.p_d[:, 2].min() + half <= ext.y1 <= -src.p_d[:, 2].min() + half + cell
    # the corridor (/tube k = 4 eps) is not what is drawn: it would reach 0.2 m past p_d, not 0.05 + d_q
    assert abs(ext.x1 - (src.p_d[:, 0].max() + 0.2)) > 0.05


def test_a_path_crossing_over_an_obstacle_it_also_passes_beside_draws_an_outline():
    # climb beside a ball (1.2 m from its centre, body 0.15 m from it), then cross over it 1.2 m above its top
    climb = np.column_stack([np.zeros(50), np.full(50, 1.0), np.linspace(0.0, 5.0, 50)])
    cruise = np.column_stack([np.zeros(50), np.linspace(1.0, 4.0, 50), np.full(50, 5.0)])
    ball = {"type": "sphere", "center": [0.0, 2.2, -3.05], "radius": 0.78}
    top = P.view_obstacles({"obstacles": [ball]}, np.concatenate([climb, cruise]), "top", 0.32)
    assert [k for k, _ in top] == [P.AWAY]
    beside = P.view_obstacles({"obstacles": [ball]}, climb, "top", 0.32)  # no crossing: the close pass decides
    assert [k for k, _ in beside] == [P.SLICED]


def test_view_obstacles_pure_cases():
    flown = np.column_stack([np.linspace(-5, 5, 201), np.zeros(201), np.full(201, 2.0)])  # north, east, alt
    world = {"obstacles": [
        {"type": "cylinder", "center_xy": [0.0, 0.0], "radius": 0.5, "z_lo": -1.0, "z_hi": 0.0},  # 0-1 m tall
        {"type": "cylinder", "center_xy": [2.0, 0.0], "radius": 0.5, "z_lo": -9.0, "z_hi": 0.0},  # 0-9 m
        {"type": "sphere", "center": [-3.0, 0.0, -2.0], "radius": 0.5},
    ]}
    top = P.view_obstacles(world, flown, "top", 0.2)
    assert [k for k, _ in top] == [P.AWAY, P.SLICED, P.SLICED]  # the low stump is passed over
    assert top[2][1][3] == pytest.approx(0.5)  # the ball cut through its centre keeps its radius
    side = P.view_obstacles(world, flown, "side_north", 0.2)
    assert side[0] == (P.SLICED, ("rect", -0.5, 0.0, 0.5, 1.0))  # seen from the side the stump is beside


def test_cli_writes_pngs_and_a_foxglove_layout_of_existing_topics(run_log, tmp_path, capsys):
    src, _ = run_log
    layout_file = tmp_path / "layout.json"
    assert main(["log", "plot", str(src.path), "-o", str(tmp_path / "fig"), "--foxglove-layout",
                 str(layout_file)]) == 0
    pngs = sorted(p.name.rsplit("_", 1)[1] for p in (tmp_path / "fig").glob("*.png"))
    assert pngs == ["controls.png", "errors.png", "tracking.png", "views.png"]
    layout = json.loads(layout_file.read_text())
    assert set(layout) >= {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    run = open_log(src.path)
    topics = set(run.topics)

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    ids = leaves(layout["layout"])
    assert sorted(ids) == sorted(layout["configById"])
    types = {i.split("!")[0] for i in ids}
    assert types == {"3D", "Plot", "RosOut"}
    for pid, cfg in layout["configById"].items():
        if pid.startswith("3D!"):
            assert set(cfg["topics"]) <= topics and "/scene" in cfg["topics"]
        elif pid.startswith("RosOut!"):
            assert cfg["topicToRender"] == "/events" and "/events" in topics
        else:
            for series in cfg["paths"]:
                topic, field = series["value"].split(".", 1)
                name = field.split("[")[0]
                assert topic in topics and name in run.series(topic), series["value"]
    values = [s["value"] for pid, c in layout["configById"].items() if pid.startswith("Plot!") for s in c["paths"]]
    assert "/control/position.e1[2]" in values and "/control/position.eps_lo[2].@negative" in values


def test_foxglove_layout_names_only_fields_the_log_has(tmp_path):
    from spgc_drone.log.recorder import Recorder

    with Recorder.create(tmp_path, "e_only", {"name": "e_only"}) as rec:  # as a campaign case logs: e1 only
        for k in range(20):
            rec.signal("/control/position", 0.01 * k, e1=[0.001 * k, 0.0, -0.001 * k])
    run = open_log(next(tmp_path.glob("*.mcap")))
    layout = foxglove_layout(run)
    plots = {pid: c for pid, c in layout["configById"].items() if pid.startswith("Plot!")}
    assert len(plots) == 3 and all([s["value"] for s in c["paths"]] == [f"/control/position.e1[{k}]"]
                                   for k, c in enumerate(plots.values()))
    assert not any(pid.startswith(("3D!", "RosOut!")) for pid in layout["configById"])  # no /scene, no /events
    assert layout["layout"]["first"] == "Plot!e1x"
    json.dumps(layout)


def test_campaign_rates_show_the_factors_varied(tmp_path):
    sys.path.insert(0, str(Path(__file__).parent))
    from test_campaign import write

    from spgc_drone.evaluation.campaign import ROWS, read_rows, run_campaign
    from spgc_drone.evaluation.report import rates_figure, varied_factors
    from spgc_drone.evaluation.spec import load_campaign
    from spgc_drone.evaluation.sweep import LABELS

    out = tmp_path / "out"
    run_campaign(load_campaign(write(tmp_path, cases=3)), out, progress=None)
    rows = read_rows(out / ROWS)
    varied, fixed = varied_factors(rows)
    assert set(varied) == {"mass_scale", "wind_speed", "noise_scale", "control_rate_hz"}  # the TINY campaign's
    assert "gust_speed" in fixed and "eps" in fixed
    fig = rates_figure(rows)
    shown = [ax for ax in fig.axes if ax.axison]
    assert sorted(ax.get_xlabel().split("\n")[0] for ax in shown) == sorted(LABELS[f] for f in varied)
    assert "gust" not in " ".join(ax.get_xlabel() for ax in shown)
    assert "held fixed: eps = 0.05 m" in fig._suptitle.get_text() and "gust_speed = 0 m/s" in fig._suptitle.get_text()
    legend = fig.axes[0].get_legend()
    assert sorted(t.get_text() for t in legend.get_texts()) == ["px4", "spgc"]


def test_a_long_log_is_plotted_from_a_streamed_reduction_that_keeps_every_extreme(tmp_path, monkeypatch):
    from spgc_drone.log import plots_stream

    path = write_synthetic_run(tmp_path, 10.0, mavlink=False, violation_at=4.3).path
    monkeypatch.setattr(plots_stream, "BUCKETS", 100)  # 0.1 s buckets: 100 samples each
    red = plots_stream.reduced(open_log(path), P.PLOT_FIELDS, error=True)
    full_t, full_e, _ = P._error(open_log(path))
    t, e, label = P._error(red)
    assert label == "true e = p - p_d" and len(t) < len(full_t) / 5
    assert np.array_equal(e.max(axis=0), full_e.max(axis=0)) and np.array_equal(e.min(axis=0), full_e.min(axis=0))
    at = np.searchsorted(full_t, t)  # every point drawn is a logged sample, in time order
    assert np.all(np.diff(t) > 0) and np.array_equal(full_t[at], t) and np.array_equal(full_e[at], e)
    pos, full_pos = red.series(P.TOPIC_POSITION), open_log(path).series(P.TOPIC_POSITION)
    assert np.array_equal(pos["eps_lo"].max(axis=0), full_pos["eps_lo"].max(axis=0))
    monkeypatch.setattr(plots_stream, "LONG", 1000)  # plot_run and compare take the streamed path
    made = P.plot_run(open_log(path), tmp_path / "figs")
    assert sorted(p.name.rsplit("_", 1)[1] for p in made) == ["controls.png", "errors.png", "tracking.png",
                                                               "views.png"]
    assert P.plot_compare([open_log(path), open_log(path)], ["a", "b"], tmp_path / "cmp.png") is not None
