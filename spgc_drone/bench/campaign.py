"""Campaign benchmark: cases per minute through the whole pipeline (world, plan, fly, row) on the batched
path, against the case-by-case path on a small sample of the same cases in the same run; and tracking of
SP-PGC against each baseline on the same cases (median worst-axis max |e|)."""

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


def _timed(cases: int, duration: float, tmp: Path, batched: bool):
    """(spec, rows, wall s, CPU s of this process) of a serial bench campaign of ``cases`` worlds x its controllers."""
    from spgc_drone.evaluation.backends import SerialBackend
    from spgc_drone.evaluation.campaign import run_campaign
    from spgc_drone.evaluation.spec import load_campaign

    tag = "batched" if batched else "each"
    path = tmp / f"bench_{tag}_{cases}.yaml"
    path.write_text(SPEC.format(cases=cases, duration=duration))
    spec = load_campaign(path)
    t0, c0 = time.perf_counter(), time.process_time()
    rows = run_campaign(spec, tmp / f"out_{tag}_{cases}", SerialBackend(), progress=None, batched=batched)
    return spec, rows, time.perf_counter() - t0, time.process_time() - c0


def run(quick: bool = False) -> list[dict]:
    cases, sample, duration = (8, 2, 2.0) if quick else (64, 4, 4.0)
    with tempfile.TemporaryDirectory() as tmp:
        spec, rows, wall, cpu = _timed(cases, duration, Path(tmp), batched=True)
        _, old, old_wall, old_cpu = _timed(sample, duration, Path(tmp), batched=False)
    per_min = 60.0 * len(rows) / wall
    old_per_min = 60.0 * len(old) / old_wall
    note = (f"{len(rows)} cases ({cases} worlds x {len(spec.controllers)} controllers), {duration:g} s flights "
            "at 1 kHz, one process; "
            f"CPU {60.0 * len(rows) / cpu:.0f} cases/min batched vs {60.0 * len(old) / old_cpu:.0f} case by case; "
            f"baseline: the case-by-case path on the first {sample} worlds, same run")
    out = [{"area": "campaign", "name": "campaign throughput, one core (batched)", "value": per_min,
            "unit": "cases/min", "baseline": old_per_min, "ratio": per_min / old_per_min, "note": note}]
    flown = [r for r in rows if r.status == "flown"]
    med = {c: float(np.median([r.max_e for r in flown if r.controller == c]) * 1e3)
           for c in spec.controllers if any(r.controller == c for r in flown)}
    for c in ("spgc-no-barrier", "px4", "se3", "indi", "px4-tuned", "se3-tuned", "indi-tuned"):
        if c in med and "spgc" in med:
            out.append({"area": "campaign", "name": f"tracking: median max|e| spgc vs {c}", "value": med["spgc"],
                        "unit": "mm", "baseline": med[c], "ratio": med["spgc"] / med[c] if med[c] else None,
                        "note": f"same {cases} cases; ratio < 1: SP-PGC tracks closer"})
    return out
