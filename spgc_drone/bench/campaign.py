"""Campaign benchmark: cases per minute through the whole pipeline (world, plan, fly, row), and tracking of
SP-PGC against each baseline on the same cases (median worst-axis max |e|), all in one run."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

SPEC = """\
version: 1
name: bench
seed: 11
sampling: random
cases: {cases}
controllers: [spgc, spgc-no-barrier, px4, se3, indi, px4-tuned, se3-tuned, indi-tuned]
duration: {duration}
uncertainty:
  mass_scale: {{lo: 0.9, hi: 1.1}}
  wind_speed: {{lo: 0.0, hi: 3.0}}
  gust_speed: {{lo: 0.0, hi: 2.0}}
  noise_scale: [0.0, 1.0]
"""


def run(quick: bool = False) -> list[dict]:
    from spgc_drone.evaluation.backends import SerialBackend
    from spgc_drone.evaluation.campaign import run_campaign
    from spgc_drone.evaluation.spec import load_campaign

    cases, duration = (3, 2.0) if quick else (8, 4.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.yaml"
        path.write_text(SPEC.format(cases=cases, duration=duration))
        spec = load_campaign(path)
        t0 = time.perf_counter()
        rows = run_campaign(spec, Path(tmp) / "out", SerialBackend(), progress=None)
        wall = time.perf_counter() - t0
    flown = [r for r in rows if r.status == "flown"]
    per_min = 60.0 * len(rows) / wall
    note = (f"{len(rows)} cases ({cases} worlds x {len(spec.controllers)} controllers), {duration:g} s flights at "
            "1 kHz, one process")
    out = [{"area": "campaign", "name": "campaign throughput, one core", "value": per_min, "unit": "cases/min",
            "note": note}]
    med = {c: float(np.median([r.max_e for r in flown if r.controller == c]) * 1e3)
           for c in spec.controllers if any(r.controller == c for r in flown)}
    for c in ("spgc-no-barrier", "px4", "se3", "indi", "px4-tuned", "se3-tuned", "indi-tuned"):
        if c in med and "spgc" in med:
            out.append({"area": "campaign", "name": f"tracking: median max|e| spgc vs {c}", "value": med["spgc"],
                        "unit": "mm", "baseline": med[c], "ratio": med["spgc"] / med[c] if med[c] else None,
                        "note": f"same {cases} cases; ratio < 1: SP-PGC tracks closer"})
    return out
