"""Where a lockstep flight runs: the companion and the simulator it starts share one CPU core, unless this
machine hands a step over to another core about as fast.

In lockstep the two processes take turns: the simulator waits for the setpoint, the companion for the
telemetry, so neither needs a core while the other computes. Two cores buy the overlap of the companion's work
after its setpoint (the log records, the ground truth: 35-60 us a step of paper_world_1) with the simulator's
step, and cost a wake-up of the other core at every hand-over, twice a step. What that wake-up costs depends on
the machine. On a virtual machine whose idle vCPUs halt at once (cpuidle-haltpoll with ``guest_halt_poll_ns``
0, as on this project's 2-core VM) it is the host rescheduling a halted vCPU: a UDP round trip between two
processes took 72-76 us across the two cores and 6 us on one, and paper_world_1 flew 2.4-2.6x real time placed by
the scheduler against 3.7-3.9x on one core. With the guest's halt polling on (200 us, the kernel's default), the
round trip took 10-22 us across and the same flight 4.5-6.0x across against 3.8-4.7x on one core.

So ``shared_core(measure=True)`` (`spgc fly`'s default) times both round trips first (``handover_us``, about
60 ms) and shares one CPU unless the round trip across cores costs less than ``HANDOVER_GAIN_US`` more: it then
leaves both processes to the scheduler, as ``--separate-cores`` does. One CPU is the idlest allowed (by
/proc/stat over ``SAMPLE_S``): the calling thread is pinned to it, so that the simulator started from it inherits
it, and the thread's CPU set is restored afterwards. It never raises: where the platform has no CPU affinity,
or only one CPU is allowed, the placement says why; where the measurement fails, one CPU is shared and the
placement says why.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Any

SAMPLE_S = 0.05
"""How long the CPUs' idle time is sampled to choose the idlest (s)."""
HANDOVER_GAIN_US = 30.0
"""A round trip across cores may cost up to this much more than on one CPU (us) for the two cores to be worth it:
a round trip is a step's two hand-overs, and the companion's work after its setpoint, which two cores overlap
with the simulator's step, is 35-60 us a step (paper_world_1 logged against unlogged on this project's VM)."""


@dataclass(frozen=True)
class Placement:
    """The CPU a lockstep flight and its simulator ran on, or why the scheduler placed them."""

    requested: bool  # False: not asked for (real time, in-process, --connect, --separate-cores)
    cpu: int | None = None  # the shared CPU; None: wherever the scheduler puts each process
    allowed: tuple[int, ...] = ()  # the CPUs this thread could run on before
    reason: str = ""  # why no CPU is shared although asked for, or why sharing one was not measured
    one_us: float | None = None  # measured: the median UDP round trip on one CPU (us); None: not measured
    across_us: float | None = None  # and across two CPUs

    def text(self) -> str:
        """One line for the run's output."""
        measured = ("" if self.one_us is None or self.across_us is None else
                    f"a UDP round trip took {self.one_us:.0f} us on one CPU, {self.across_us:.0f} us across two")
        where = (f"the companion and the simulator share CPU {self.cpu}" if self.cpu is not None else
                 "the companion and the simulator run on any CPU")
        if measured:
            return f"{where}: {measured}"
        return f"{where} ({self.reason})" if self.reason else where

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


def _no_share(why: str, allowed: tuple[int, ...] = ()) -> Placement:
    return Placement(True, None, allowed, why)


ECHO_IDLE_S = 3.0
"""The probe's echo child exits after this long without a datagram: it cannot outlive a probe whose process died."""
_ECHO = ("import socket\ns = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)\ns.bind(('127.0.0.1', 0))\n"
         f"s.settimeout({ECHO_IDLE_S})\nprint(s.getsockname()[1], flush=True)\nwhile True:\n    try:\n"
         "        data, addr = s.recvfrom(64)\n    except TimeoutError:\n        break\n"
         "    if data == b'x':\n        break\n    s.sendto(data, addr)\n")


def handover_us(cpu: int, other: int, rounds: int = 4, per_round: int = 50) -> tuple[float, float]:
    """The median UDP round trip (us) between this thread on ``cpu`` and an echo child on ``cpu``, and on
    ``other``: ``rounds`` rounds of ``per_round`` trips each way, interleaved (the first trips of a round, after
    the child moved, not counted). The thread's CPU set is restored; the child always stopped. Raises OSError
    where a CPU set cannot be set, or the child gives no port within 5 s or no answer within 2 s."""
    child = subprocess.Popen([sys.executable, "-c", _ECHO], stdout=subprocess.PIPE, text=True)
    mine = os.sched_getaffinity(0)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    trips: dict[int, list[float]] = {cpu: [], other: []}
    try:
        assert child.stdout is not None
        if not select.select([child.stdout], [], [], 5.0)[0]:
            raise TimeoutError("the echo child gave no port in 5 s")
        sock.settimeout(2.0)
        sock.connect(("127.0.0.1", int(child.stdout.readline())))
        os.sched_setaffinity(0, {cpu})
        for _ in range(rounds):
            for where, times in trips.items():
                os.sched_setaffinity(child.pid, {where})
                for k in range(per_round + 5):
                    t0 = time.perf_counter_ns()
                    sock.send(b"p")
                    sock.recv(64)
                    if k >= 5:
                        times.append((time.perf_counter_ns() - t0) / 1e3)
    except (ValueError, TimeoutError) as exc:  # no port printed, or no answer
        raise OSError(f"the round-trip probe failed: {exc or 'no answer'}") from exc
    finally:
        with contextlib.suppress(OSError):
            sock.send(b"x")
        sock.close()
        os.sched_setaffinity(0, mine)
        try:
            child.wait(2.0)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
        if child.stdout is not None:
            child.stdout.close()
    return statistics.median(trips[cpu]), statistics.median(trips[other])


def share_one_cpu(one_us: float, across_us: float) -> bool:
    """Whether a lockstep pair is faster on one CPU, by the round trips ``handover_us`` measured: unless the one
    across cores costs less than HANDOVER_GAIN_US more."""
    return across_us - one_us >= HANDOVER_GAIN_US


@contextlib.contextmanager
def shared_core(enabled: bool = True, measure: bool = False) -> Iterator[Placement]:
    """The block runs on one CPU (``enabled``), and so does every process it starts; the calling thread's CPU
    set is restored after. With ``measure``, only where ``share_one_cpu`` says so by ``handover_us`` (the
    other CPU timed: the next idlest); else the block runs where it is. Yields the placement."""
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
    before = _idle_ticks()
    time.sleep(SAMPLE_S)
    after = _idle_ticks()
    cpu = idlest(allowed, before, after)
    one_us = across_us = None
    why = ""
    if measure:
        try:
            one_us, across_us = handover_us(cpu, idlest(allowed - {cpu}, before, after))
        except OSError as exc:  # one CPU, as without the measurement
            why = f"not measured: {exc}"
        else:
            if not share_one_cpu(one_us, across_us):
                yield Placement(True, None, shown, "", one_us, across_us)
                return
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError as exc:
        yield _no_share(f"sched_setaffinity failed: {exc}", shown)
        return
    try:
        yield Placement(True, cpu, shown, why, one_us, across_us)
    finally:
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, allowed)
