"""A real-time flight on a busy machine: the real-time policy (SCHED_RR) against the nice value only.

Two busy loops run beside the flight at the flight's own nice value, as another flight stack or a build raised
as far would: niced only, the companion shares the CPU with them and waits behind them; under SCHED_RR it runs
as soon as its datagram arrives. Both flights fly paper_world_1 in real time at 250 Hz in the same run, the
default (SCHED_RR where permitted) first and ``--nice-only`` second; the rows give the longest control period,
the measurement samples the companion skipped, and the worst error, with the nice-only flight as the baseline.
"""

from __future__ import annotations

import contextlib
import os
import tempfile

from spgc_drone.bench.fly import MISSION, bench_flight, busy_loops
from spgc_drone.companion.priority import NICE_FLOOR, RAISE_BY


def _at_flight_nice() -> None:
    with contextlib.suppress(OSError):  # the row's note says at which nice the loops ran
        os.setpriority(os.PRIO_PROCESS, 0, max(NICE_FLOOR, os.getpriority(os.PRIO_PROCESS, 0) - RAISE_BY))


@contextlib.contextmanager
def busy_loops_at_flight_nice(n: int):
    """n processes spinning at the nice value a flight raises itself to, for as long as the block runs; yields
    their nice values."""
    with busy_loops(n, preexec_fn=_at_flight_nice) as procs:
        yield [os.getpriority(os.PRIO_PROCESS, p.pid) for p in procs]


def _fly(tmp: str, realtime_policy: bool) -> dict:
    from spgc_drone.companion.run import FlyRequest
    from spgc_drone.log.reader import open_log
    from spgc_drone.log.report import safety_report

    out = bench_flight(FlyRequest(mission=str(MISSION), quiet=True, log_dir=tmp, lockstep=False, priority=True,
                                  realtime_policy=realtime_policy),
                       "real time, " + ("the real-time policy" if realtime_policy else "--nice-only"))
    if out.log_path is None or out.priority is None:
        raise RuntimeError(f"the bench's real-time flight did not fly: {out.error}")
    report = safety_report(open_log(out.log_path))
    cp = report.control
    if cp is None or cp.received is None or cp.used is None or not report.axes:
        raise RuntimeError(f"the bench's real-time log {out.log_path} has no control periods or errors")
    return {"policy": out.priority.text().split(" (")[0], "max_period_ms": cp.max * 1e3,
            "skipped": cp.received - cp.used, "max_e_mm": max(a.max_abs_e for a in report.axes) * 1e3,
            "verdict": report.verdict}


def run(quick: bool = False) -> list[dict]:
    with tempfile.TemporaryDirectory() as tmp, busy_loops_at_flight_nice(2) as nices:
        rr = _fly(tmp, True)
        nice = _fly(tmp, False)
    beside = f"two busy loops at nice {sorted(set(nices))} beside it"
    note = (f"{rr['policy']} ({rr['verdict']}) against --nice-only ({nice['verdict']}), same run; paper_world_1 "
            f"in real time at 250 Hz, {beside}")
    rows = []
    for key, name, unit in (("max_period_ms", "longest control period", "ms"),
                            ("skipped", "measurement samples skipped", "samples"),
                            ("max_e_mm", "worst max|e| over the judged flight", "mm")):
        base = nice[key]
        rows.append({"area": "realtime", "name": f"real time, {beside}: {name}", "value": rr[key], "unit": unit,
                     "baseline": base, "ratio": rr[key] / base if base else float("nan"), "note": note})
    return rows
