"""The cyclic garbage collector kept out of the flight loop.

CPython's full (generation 2) collection walks every tracked object. The companion holds some 200,000 of
them (the plan, the controller, the logger), so a full collection took 0.26-1.0 s on a loaded 2-core machine,
and in real time the vehicle flies its last command meanwhile. Such a pause fell in the landing of
paper_world_3 (real time at 100 Hz): z reached 131 mm against a 50 mm bound, where lockstep flies 15 mm.

The loop makes almost no reference cycles (a full collection after a flight finds a few dozen objects), so
while the vehicle flies only the young generations are collected, which costs what the last few thousand
allocations cost: what exists at take-off is frozen out of every collection, and no full collection runs
until the flight ends.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

_NEVER = 2**31 - 1
"""A generation-2 threshold no flight reaches (it counts generation-1 collections)."""


LOCKSTEP_YOUNG = 50_000
"""The young generation's threshold of a lockstep flight. A lockstep step has no deadline, so a young collection
may take longer and come less often: the containers one batch of the log holds (a sixth of a second of a 1 kHz
flight) are then freed with their batch before one falls due, instead of walked twice on their way to the old
generation, which took 3-5 us of each step at CPython's 700. A real-time flight keeps the short pauses."""


@contextmanager
def young_collections_only(young_threshold: int | None = None) -> Iterator[None]:
    """Within the block: no automatic full collection, and the objects alive at its start are frozen;
    ``young_threshold``, the young generation's threshold there (None: as it is)."""
    young, middle, old = gc.get_threshold()
    gc.collect()
    gc.freeze()
    gc.set_threshold(young if young_threshold is None else young_threshold, middle, _NEVER)
    try:
        yield
    finally:
        gc.set_threshold(young, middle, old)
        gc.unfreeze()
        gc.collect()
