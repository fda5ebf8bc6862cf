"""Where a lockstep flight runs: the companion and the simulator it starts share one CPU core.

In lockstep the two processes take turns: the simulator waits for the setpoint, the companion for the
telemetry, so neither needs a core while the other computes. Two cores buy only the overlap of the companion's
log writing with the simulator's step, and cost a wake-up of an idle core at every hand-over, twice a step. On a
virtual machine that wake-up is the host rescheduling a halted vCPU: a UDP round trip between two processes
took 130 us across the two cores of this project's 2-core VM and 7 us on one core, where a hand-over is a
context switch and each process finds its caches warm. Sharing one core also leaves the other cores to the
machine's other work.

``shared_core()`` pins the calling thread to the idlest allowed CPU (by /proc/stat over ``SAMPLE_S``), so that
the simulator started from it inherits the same CPU, and restores the thread's CPU set afterwards. It never
raises: where the platform has no CPU affinity, or only one CPU is allowed, the flight runs where it is and
the placement says why.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Any

SAMPLE_S = 0.05
"""How long the CPUs' idle time is sampled to choose the idlest (s)."""


@dataclass(frozen=True)
class Placement:
    """The CPU a lockstep flight and its simulator ran on, or why the scheduler placed them."""

    requested: bool  # False: not asked for (real time, in-process, --connect, --separate-cores)
    cpu: int | None = None  # the shared CPU; None: wherever the scheduler puts each process
    allowed: tuple[int, ...] = ()  # the CPUs this thread could run on before
    reason: str = ""  # why no CPU is shared although asked for

    def text(self) -> str:
        """One line for the run's output."""
        if self.cpu is not None:
            return f"the companion and the simulator share CPU {self.cpu}"
        if not self.requested:
            return "the companion and the simulator run on any CPU"
        return f"the companion and the simulator run on any CPU ({self.reason})"

    def to_dict(self) -> dict[str, Any]:
        """For the log's metadata (``placement``)."""
        return {**asdict(self), "allowed": list(self.allowed), "text": self.text()}


def _idle_ticks() -> dict[int, int]:
    """Each CPU's idle + iowait ticks since boot (/proc/stat), or {} where it cannot be read."""
    ticks: dict[int, int] = {}
    try:
        with open("/proc/stat", encoding="ascii") as f:
            for line in f:
                if line.startswith("cpu") and line[3:4].isdigit():
                    fields = line.split()
                    ticks[int(fields[0][3:])] = int(fields[4]) + int(fields[5])
    except (OSError, ValueError, IndexError):
        return {}
    return ticks


def idlest(allowed: set[int], before: dict[int, int], after: dict[int, int]) -> int:
    """The allowed CPU whose idle ticks grew most from ``before`` to ``after``; ties (and CPUs missing from
    either) go to the highest number, away from CPU 0, which takes most interrupts."""
    return max(allowed, key=lambda cpu: (after.get(cpu, 0) - before.get(cpu, 0), cpu))


def idlest_cpu(allowed: set[int], sample_s: float = SAMPLE_S) -> int:
    """The allowed CPU that was idle longest over the next ``sample_s`` seconds (``idlest``)."""
    before = _idle_ticks()
    time.sleep(sample_s)
    return idlest(allowed, before, _idle_ticks())


def _no_share(why: str, allowed: tuple[int, ...] = ()) -> Placement:
    return Placement(True, None, allowed, why)


@contextlib.contextmanager
def shared_core(enabled: bool = True) -> Iterator[Placement]:
    """The block runs on one CPU (``enabled``), and so does every process it starts; the calling thread's CPU
    set is restored after. Yields the placement."""
    if not enabled:
        yield Placement(False)
        return
    if not hasattr(os, "sched_setaffinity"):
        yield _no_share("this platform sets no CPU affinity")
        return
    allowed = os.sched_getaffinity(0)
    shown = tuple(sorted(allowed))
    if len(allowed) < 2:
        yield _no_share("only one CPU is allowed", shown)
        return
    cpu = idlest_cpu(allowed)
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError as exc:
        yield _no_share(f"sched_setaffinity failed: {exc}", shown)
        return
    try:
        yield Placement(True, cpu, shown)
    finally:
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, allowed)
