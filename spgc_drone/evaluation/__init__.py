"""Evaluation at scale: controllers side by side, Monte Carlo campaigns, the guarantee's boundary, benchmarks.

- ``ablation``: the acceptance/stress case table of ``spgc demo`` and ``spgc ablation``;
- ``registry``: the controllers a campaign compares (SP-PGC, the P = I ablation, the PX4 cascade, SE(3)),
  each one name away from the others on the same in-process loop;
- ``campaign``: YAML campaign -> cases -> one CSV row per case, resumable, on a ``backends`` pool;
- ``report``: per-controller tables and plots of a campaign's rows; ``sweep``: where SP-PGC's bound holds.
"""

from spgc_drone.evaluation.ablation import EPS, ablation_table, cell, run_case, summary

__all__ = ["EPS", "ablation_table", "cell", "run_case", "summary"]
