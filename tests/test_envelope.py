"""The attainable bound: the envelope section, the falsification search and `eps: auto`.

The search tests fly short tracks on the batched in-process plant with small budgets (a CI-sized search, not the
README's); the claim they check is the one the product makes: no case found by a fresh search with another seed
breaks the bound the first search set.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from sim.physics.wind import GustShape, gust_factor
from spgc_drone.evaluation.envelope import (
    EnvelopeCase,
    attainable_bound,
    cache_path,
    decode,
    falsify,
    resolve_eps,
    save_bound,
    search_space,
    sim_of,
    target_for,
)
from spgc_drone.log.metadata import collect_metadata
from spgc_drone.mission import MissionError, mission_from_text

ROOT = Path(__file__).resolve().parents[1]
AUTO = (ROOT / "missions" / "paper_world_1_auto.yaml").read_text()


def small(text: str = AUTO, log_dir: str = "logs", **search) -> str:
    """The paper-world auto mission with a CI-sized search: 1.5 s of the track, 1 kHz only, a few flights."""
    settings = {"method": "de", "budget": 8, "seed": 0, "margin": 0.25, "duration": 1.5, "rounds": 2, **search}
    body = ", ".join(f"{k}: {v}" for k, v in settings.items())
    text = text.replace("control_rate_hz: [500, 1000]", "control_rate_hz: [1000]")
    text = text.replace("logging: {dir: logs}", f"logging: {{dir: {log_dir}}}")
    return text.split("  search:")[0] + f"  search: {{{body}}}\n"


def test_auto_mission_loads_unresolved_with_its_envelope():
    m = mission_from_text(AUTO, "auto.yaml")
    assert m.eps_auto and m.eps_lo is None and m.eps_hi is None
    assert m.envelope.wind.speed == (0.0, 3.0) and m.envelope.control_rate_hz == (500.0, 1000.0)
    assert m.envelope.gust.shapes == ("one_minus_cos", "ramp")


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("eps: auto ", "eps: automatic ", "eps"),
        ("  motor_tau: [0.02, 0.05]", "  motor_tau: [0.05, 0.02]", "envelope.motor_tau"),
        ("    shapes: [one_minus_cos, ramp]", "    shapes: [one_minus_cos, square]", "envelope.gust.shapes[1]"),
        ("  control_rate_hz: [500, 1000]", "  control_rate_hz: [500, 300]", "envelope.control_rate_hz"),
        ("budget: 256", "budget: 2", "envelope.search.budget"),
        ("  mass_scale: [0.85, 1.15]", "  mass_skale: [0.85, 1.15]", "envelope.mass_skale"),
    ],
)
def test_bad_envelope_is_refused_with_file_line_and_key(old, new, key):
    assert old in AUTO
    text = AUTO.replace(old, new)
    with pytest.raises(MissionError) as err:
        mission_from_text(text, "auto.yaml")
    line = next(i for i, t in enumerate(text.splitlines(), 1) if new.strip() in t)
    assert err.value.key == key and err.value.line == line, str(err.value)


def test_auto_needs_an_envelope():
    text = AUTO.split("envelope:")[0]
    with pytest.raises(MissionError) as err:
        mission_from_text(text, "auto.yaml")
    assert err.value.key == "eps" and "envelope" in str(err.value)


@pytest.mark.parametrize("shape", ["one_minus_cos", "ramp"])
def test_gust_rise_time_gives_the_stated_peak_rate(shape):
    case = EnvelopeCase(gust_speed=3.0, gust_rate=5.0, gust_shape=shape, gust_t=1.0)
    g = sim_of(case, mission_from_text(AUTO, "a").sim).disturbances.gusts[0]
    t = np.linspace(0.9, 1.0 + g.duration + 0.1, 20001)
    v = 3.0 * np.array([gust_factor(GustShape(shape), g.t_start, g.duration, x) for x in t])
    peak = np.max(np.abs(np.diff(v) / np.diff(t)))
    assert peak == pytest.approx(5.0, rel=2e-3)
    assert v[-1] == pytest.approx(3.0)


def test_search_space_holds_only_what_varies_and_decodes_inside_the_envelope():
    env = mission_from_text(AUTO, "a").envelope
    no_gust = dataclasses.replace(env, gust=dataclasses.replace(env.gust, speed=(0.0, 0.0)))
    dims, fixed = search_space(no_gust, 10.0)
    names = {d.name for d in dims}
    assert "gust_t" not in names and "gust_heading" not in names and fixed["gust_speed"] == 0.0
    dims, fixed = search_space(env, 10.0)
    rng = np.random.default_rng(0)
    base = mission_from_text(AUTO, "a").sim
    for u in rng.random((50, len(dims))):
        c = decode(dims, fixed, u, 7)
        assert 0.0 <= c.wind_speed <= 3.0 and 0.85 <= c.mass_scale <= 1.15 and 0.02 <= c.motor_tau <= 0.05
        assert c.control_rate_hz in (500.0, 1000.0) and 0.0 <= c.gust_t <= 10.0
        assert math.isclose(math.hypot(*sim_of(c, base).disturbances.wind[:2]),
                            c.wind_speed, abs_tol=1e-12)


@pytest.fixture(scope="module")
def found(tmp_path_factory):
    """One CI-sized search of the paper world's envelope (seed 0), its bound saved for eps: auto."""
    log_dir = tmp_path_factory.mktemp("envelope")
    mission = mission_from_text(small(log_dir=str(log_dir)), "auto.yaml")
    result = attainable_bound(mission)
    save_bound(mission, result)
    return mission, result


def test_search_reports_both_methods_and_a_bound_above_every_flight(found):
    mission, res = found
    first = res.rounds[0]
    assert set(first.methods) == {"de", "random"}
    assert len(first.methods["random"].flown) == 8 and 5 <= len(first.methods["de"].flown) <= 8
    every = [f for r in res.rounds for f in r.flown]
    assert not res.lost
    assert res.eps == pytest.approx(max(0.005, 1.25 * max(float(f.max_abs_e.max()) for f in every)))
    assert float(res.closest.max_abs_e.max()) == pytest.approx(res.worst_axis.max())
    assert len(res.rounds) == 2 and res.rounds[1].eps[0] < 0.05  # round 2 flew at the smaller bound


def test_fresh_search_with_another_seed_does_not_break_the_bound(found):
    mission, res = found
    eps = res.eps
    target = target_for(mission, eps, mission.envelope.search.duration)
    fresh = falsify(target, mission.envelope, budget=8, seed=1)
    assert fresh.flown and not any(f.lost for f in fresh.flown)
    assert fresh.closest().score(target.eps) < 1.0, (fresh.closest(), eps)


def test_eps_auto_resolves_from_the_saved_search_and_is_logged(found):
    mission, res = found
    resolved = resolve_eps(mission)
    assert np.allclose(resolved.eps_lo, res.eps) and np.allclose(resolved.eps_hi, res.eps)
    meta = collect_metadata(resolved)
    rec = meta["envelope_search"]
    assert rec["eps"] == pytest.approx(res.eps) and rec["envelope"]["wind"]["speed"] == [0.0, 3.0]
    assert rec["rounds"][0]["methods"]["de"]["flights"] >= 5 and rec["seed"] == 0
    other = mission_from_text(small(log_dir=str(Path(rec["cache"]).parents[1]), seed=5), "auto.yaml")
    assert cache_path(other) != Path(rec["cache"])  # another mission text: another search


def test_two_factor_map_finds_the_boundary_and_draws_it(tmp_path):
    from spgc_drone.evaluation.envelope_map import draw_map, run_map

    mission = mission_from_text((ROOT / "missions" / "paper_world_1.yaml").read_text(), "pw1.yaml")
    res = run_map(mission, ("mass", "gust"), grid=2, per_cell=1, duration=1.0, seed=0)
    assert res.x.values == (0.6, 1.6) and res.y.values == (0.0, 18.0)
    assert np.all(res.ratio[0] < 1.0) and not res.lost[0].any()  # no gust: inside the bound at either mass
    assert res.lost[1, 0] or res.ratio[1, 0] > 1.0  # an 18 m/s step gust on the light vehicle breaks it
    out = tmp_path / "map.png"
    draw_map(res, str(out))
    assert out.stat().st_size > 10_000 and "18" in res.table()


def test_the_shipped_bound_is_used_only_for_the_mission_text_it_names(tmp_path):
    import dataclasses

    from spgc_drone.evaluation.envelope import _shipped_record, resolve_eps
    from spgc_drone.mission import load_mission

    mission = load_mission("missions/paper_world_1_auto.yaml")
    resolved = resolve_eps(mission)  # no search: the shipped record names this text
    assert resolved.envelope_search["cache"] == "missions/paper_world_1_auto.bound.json"
    assert 0.0 < resolved.eps_hi[0] < 0.05
    edited = dataclasses.replace(mission, text=mission.text + "\n# edited\n")
    assert _shipped_record(edited) is None
