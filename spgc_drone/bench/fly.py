"""The whole companion: a full mission in lockstep with logging, over UDP (quiet, and beside two busy loops)
and in-process, with the CPU each process spends per control step and what a waiting companion costs. The quiet
UDP flight is also flown without the recorder (the ceiling of any cheaper log over the same transport) and with
its log written in the flight's process instead of a writer process of its own. Before
each flight 2,000 controller steps are timed (machine_step_us) and printed beside its speed: on a shared VM the
machine's own speed drifts by the hour, and a slow flight then shows beside a slow controller step.

Targets: >= 5x real time over UDP on a quiet machine, >= 2x with two busy loops running beside it (the bench
starts and stops them). These fly as `spgc fly` does by default, the companion and its simulator at a raised
priority (spgc_drone.companion.priority) above the busy loops; beside the busy loops, a same-run baseline flies
with --no-priority, interleaved. CPU figures are process CPU time (user + system), which load does not inflate the way
it inflates wall time: the companion's is all it spends over the flight per step, the simulator's its physics
and MAVLink.

A same-run baseline: with ``SPGC_BENCH_FLY_BASELINE=DIR`` (another checkout of this project with its own
``.venv``, e.g. the code before a change), the UDP flights alone and beside the busy loops are flown by both
trees in turn (baseline, this tree, baseline, this tree; once each with --quick), at the same load, and rows
compare the medians.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # imported where a flight runs: the bench's other areas need not load the companion
    from spgc_drone.companion.run import FlyOutcome, FlyRequest

MISSION = Path(__file__).resolve().parents[2] / "missions" / "paper_world_1.yaml"
_BUSY = "while True: pass"


@contextlib.contextmanager
def busy_loops(n: int, preexec_fn=None):
    """n processes spinning on the CPU for as long as the block runs (each started after ``preexec_fn``, e.g.
    at another nice value); always stopped."""
    procs = [subprocess.Popen([sys.executable, "-c", _BUSY], preexec_fn=preexec_fn) for _ in range(n)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()


def bench_flight(request: FlyRequest, how: str) -> FlyOutcome:
    """fly_mission with the report it prints kept out of the bench's table (stdout): one line on stderr instead,
    the flight's speed and its verdict, so each timed flight's evidence is still shown."""
    from spgc_drone.companion.run import fly_mission

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        out = fly_mission(request)
    verdict = next((ln for ln in printed.getvalue().splitlines() if ln.startswith("VERDICT")),
                   "no verdict" if request.record else "not logged, so no verdict")
    f = out.flight
    speed = f"{rate_of(f):.2f}x real time" if f is not None and f.stats.get("wall_s") else "not flown"
    print(f"  flight ({how}): {speed}; {verdict.split(' - ')[0]}", file=sys.stderr, flush=True)
    return out


def machine_step_us() -> float:
    """How fast this machine runs the companion's code right now: the median of 2,000 controller steps (about
    50 ms), taken before each flight. On a shared VM the same flight's speed follows it from hour to hour."""
    from spgc_drone.bench.control import controller_step_ns

    return float(np.median(controller_step_ns(2000))) / 1e3


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def fly(tmp: str, inprocess: bool = False, record: bool = True, priority: bool = False, share_core: bool = True,
        beside: str = "", log_writer: str = "process"):
    """One paper_world_1 flight; (flight result, simulator CPU seconds per step or None in-process).

    ``priority``: as `spgc fly` flies by default, the companion and its simulator raised above the machine's
    other work (the bench's busy loops stay at the bench's own nice); the result's stats hold the nice flown at.
    ``share_core``: as `spgc fly` flies by default, the companion and its simulator on one CPU unless the round
    trips timed first say two are faster (False: --separate-cores). ``log_writer``: as `spgc fly` writes its log,
    in a process of its own ("inline": in the flight's process)."""
    from spgc_drone.companion.run import FlyRequest

    speed = machine_step_us()
    # Busy loops are children too, but they are reaped only after this returns: the delta is the simulator's.
    c0 = _children_cpu()
    how = ("in-process" if inprocess else "UDP lockstep, " + ("measured placement" if share_core else
                                                              "separate cores"))
    how += ("" if record else ", no log") + (", log written inline" if record and log_writer == "inline" else "")
    how += ", raised priority" if priority else ", --no-priority"
    how += f", {beside}" if beside else ""
    out = bench_flight(FlyRequest(mission=str(MISSION), quiet=True, log_dir=tmp, inprocess=inprocess, record=record,
                                  telemetry_timeout=30.0, priority=priority, share_core=share_core,
                                  log_writer=log_writer), how)
    f = out.flight
    if f is None or not f.ok:
        raise RuntimeError(f"the bench flight did not complete: {out.error or getattr(f, 'reason', '')}")
    if out.priority is not None:
        f.stats["nice"] = out.priority.nice
    f.stats["placement"] = out.placement.text() if out.placement is not None else "not placed"
    f.stats["machine_step_us"] = speed
    # The log's writer process is a child too: its CPU time is its own row, not the simulator's.
    writer_s = f.stats.get("writer_cpu_per_step_us", 0.0) * 1e-6
    sim_cpu = None if inprocess else (_children_cpu() - c0) / max(f.samples, 1) - writer_s
    return f, sim_cpu


_OTHER_TREE = """
import json, tempfile
from spgc_drone.bench.fly import fly
with tempfile.TemporaryDirectory() as tmp:
    f, sim_cpu = fly(tmp)
print(json.dumps({"rate": f.sim_time / f.stats["wall_s"], "cpu_us": f.stats["process_cpu_per_step_us"],
                  "sim_us": sim_cpu * 1e6}))
"""


def fly_other_tree(tree: Path) -> dict:
    """The same UDP flight flown by another checkout's code (its own venv, its own simulator)."""
    python = tree / ".venv" / "bin" / "python"
    if not python.exists():
        raise RuntimeError(f"SPGC_BENCH_FLY_BASELINE={tree}: no {python} (the baseline tree needs its venv)")
    done = subprocess.run([str(python), "-c", _OTHER_TREE], cwd=tree, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"the baseline tree's flight failed: {done.stderr.strip()[-500:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def rate_of(f) -> float:
    """A flight's speed: sim seconds per wall second (x real time)."""
    return f.sim_time / f.stats["wall_s"]


def _rate_row(name: str, rate: float, baseline: float, note: str) -> dict:
    """A row comparing two flights' speeds (x real time) of the same run."""
    return {"area": "fly", "name": name, "value": rate, "unit": "x realtime", "baseline": baseline,
            "ratio": rate / baseline, "note": note}


def _flights(n: int) -> str:
    return "1 flight" if n == 1 else f"{n} flights"


def _rates(runs: list) -> str:
    """The rates of (flight, simulator CPU) pairs for a note, each with the controller step timed just before it
    (the machine's speed then)."""
    return ", ".join(f"{rate_of(f):.2f}x ({f.stats['machine_step_us']:.1f} us)" for f, _ in runs)


def _median(runs: list) -> tuple:
    """The median run of (flight, simulator CPU) pairs by rate (the lower middle of an even count)."""
    return sorted(runs, key=lambda r: rate_of(r[0]))[(len(runs) - 1) // 2]


def _this_tree(tmp: str) -> dict:
    f, sim_cpu = fly(tmp)
    return {"rate": rate_of(f), "cpu_us": f.stats["process_cpu_per_step_us"],
            "sim_us": sim_cpu * 1e6}


def baseline_rows(tree: Path, tmp: str, quick: bool) -> list[dict]:
    """This tree against ``tree``, interleaved, alone and beside two busy loops: medians of the rates and CPU."""
    rows = []
    for label, busy in (("alone", 0), ("two busy loops beside it", 2)):
        ours, theirs = [], []
        with busy_loops(busy):
            for _ in range(1 if quick else 2):
                theirs.append(fly_other_tree(tree))
                ours.append(_this_tree(tmp))
        med = {k: (statistics.median(r[k] for r in ours), statistics.median(r[k] for r in theirs))
               for k in ("rate", "cpu_us", "sim_us")}
        rate, base = med["rate"]
        rows.append({"area": "fly", "name": f"paper_world_1 UDP lockstep, {label}: this tree against the baseline",
                     "value": rate, "unit": "x realtime", "baseline": base, "ratio": rate / base,
                     "note": f"interleaved, {_flights(len(ours))} each; rates {[round(r['rate'], 2) for r in ours]} "
                             f"against {[round(r['rate'], 2) for r in theirs]} ({tree})"})
        cpu, cpu_base = med["cpu_us"]
        rows.append({"area": "fly", "name": f"companion CPU per control step, {label}: this tree against the "
                                            "baseline", "value": cpu, "unit": "us", "baseline": cpu_base,
                     "ratio": cpu / cpu_base,
                     "note": f"all the companion's process CPU over the flight per step; simulator "
                             f"{med['sim_us'][0]:.0f} us against {med['sim_us'][1]:.0f} us per step"})
    return rows


def idle_companion_cpu(seconds: float = 1.0) -> float:
    """Fraction of a core a companion uses while the simulator is paused (SIGSTOP) mid-lockstep."""
    import signal

    from spgc_drone.companion.launcher import start_sim
    from spgc_drone.companion.link import MavlinkLink

    sim = start_sim(str(MISSION), lockstep=True)
    link = None
    try:
        link = MavlinkLink(sim.url)
        deadline = time.monotonic() + 60.0
        while not link.receive(0.5):  # the simulator's first telemetry (it repeats it until a setpoint)
            if time.monotonic() > deadline or not sim.alive():
                raise RuntimeError("the simulator sent nothing")
        sim.process.send_signal(signal.SIGSTOP)
        try:
            c0, t0 = time.process_time(), time.monotonic()
            while time.monotonic() - t0 < seconds:
                link.receive(0.05)  # what FlightRunner.run does while it waits for the next sample
            return (time.process_time() - c0) / (time.monotonic() - t0)
        finally:
            sim.process.send_signal(signal.SIGCONT)
    finally:
        if link is not None:
            link.close()
        sim.stop()


def _rows(label: str, f, sim_cpu, target: float) -> list[dict]:
    wall = f.stats["wall_s"]
    rate = rate_of(f)
    rows = [{"area": "fly", "name": f"paper_world_1 {f.sim_time:.0f} s mission, {label}", "value": rate,
             "unit": "x realtime", "baseline": target, "ratio": rate / target,
             "note": f"wall {wall:.1f} s; companion and simulator at nice {f.stats.get('nice', '?')} (the bench and "
                     f"its busy loops at {os.getpriority(os.PRIO_PROCESS, 0)}); the controller step just before: "
                     f"{f.stats['machine_step_us']:.1f} us; {f.stats['placement']}; baseline = the {target:g}x "
                     "target"}]
    cpu = f.stats["process_cpu_per_step_us"]
    wall_step = wall / max(f.samples, 1) * 1e6
    rows.append({"area": "fly", "name": f"companion CPU per control step, {label}", "value": cpu, "unit": "us",
                 "baseline": wall_step, "ratio": cpu / wall_step,
                 "note": f"process CPU; baseline: wall time per step (ratio = busy fraction); control, commands "
                         f"and logging take {f.stats['step_us']:.0f} us of wall time per step; "
                         + _writer_note(f)})
    if sim_cpu is not None:
        rows.append({"area": "fly", "name": f"simulator CPU per step, {label}", "value": sim_cpu * 1e6, "unit": "us",
                     "baseline": wall_step, "ratio": sim_cpu * 1e6 / wall_step,
                     "note": "process CPU of the simulator child; baseline: wall time per step"})
    return rows


def _rates_text(rates: list[float]) -> str:
    return ", ".join(f"{r:.2f}x" for r in rates)


def _writer_note(f) -> str:
    writer = f.stats.get("writer_cpu_per_step_us")
    if writer is None:
        return "the log written in the companion's process"
    return f"the log's writer process {writer:.0f} us of CPU a step, off the flight's CPU"


def busy_rows(tmp: str, quick: bool) -> list[dict]:
    """Beside two busy loops: `spgc fly`'s default (raised priority) and, at the same load, --no-priority;
    interleaved, the median of three each (one each with --quick)."""
    raised, plain = [], []
    with busy_loops(2):
        for _ in range(1 if quick else 3):
            raised.append(fly(tmp, priority=True, beside="two busy loops"))
            plain.append(fly(tmp, priority=False, beside="two busy loops"))

    f_up, sim_up = _median(raised)
    f_plain, sim_plain = _median(plain)
    rows = _rows("UDP lockstep, two busy loops beside it", f_up, sim_up, 2.0)
    rows += _rows("UDP lockstep, two busy loops beside it, --no-priority", f_plain, sim_plain, 2.0)
    rate_up, rate_plain = rate_of(f_up), rate_of(f_plain)
    rows.append(_rate_row("two busy loops beside it: raised priority against --no-priority", rate_up, rate_plain,
                          f"same load, interleaved, {_flights(len(raised))} each (median); rates {_rates(raised)} "
                          f"at nice {f_up.stats.get('nice')} against {_rates(plain)} at nice "
                          f"{f_plain.stats.get('nice')}"))
    return rows


def quiet_rows(tmp: str, quick: bool) -> tuple[list[dict], object]:
    """The quiet UDP flight as `spgc fly` flies it, interleaved with --separate-cores and with the same flight
    without the recorder: the median of three each (one with --quick). The unlogged flight is the ceiling of any
    cheaper log over this transport. Returns the rows and the median default flight."""
    shared, separate, unlogged, inline = [], [], [], []
    for _ in range(1 if quick else 3):
        shared.append(fly(tmp, priority=True))
        separate.append(fly(tmp, priority=True, share_core=False))
        unlogged.append(fly(tmp, priority=True, record=False))
        inline.append(fly(tmp, priority=True, log_writer="inline"))
    f_udp, sim_cpu = _median(shared)
    f_sep, sim_sep = _median(separate)
    f_bare, sim_bare = _median(unlogged)
    f_inline, _ = _median(inline)
    runs = f"{_flights(len(shared))} each, interleaved (median)"
    rows = _rows("UDP lockstep (sim process)", f_udp, sim_cpu, 5.0)
    rows += _rows("UDP lockstep, --separate-cores", f_sep, sim_sep, 5.0)
    rate_sep, rate_shared, rate_bare = rate_of(f_sep), rate_of(f_udp), rate_of(f_bare)
    rows.append(_rate_row("UDP lockstep: the placement `spgc fly` measured against --separate-cores", rate_shared,
                          rate_sep,
                          f"the same flight placed as `spgc fly` places it ({f_udp.stats['placement']}) against "
                          f"wherever the scheduler puts each; a hand-over across cores wakes the other core; "
                          f"{runs}, each with the controller step just before it: {_rates(shared)} against "
                          f"{_rates(separate)}"))
    rows.append(_rate_row("UDP lockstep: the log written by a process of its own against in the flight's process",
                          rate_shared, rate_of(f_inline),
                          f"companion {f_udp.stats['process_cpu_per_step_us']:.0f} us against "
                          f"{f_inline.stats['process_cpu_per_step_us']:.0f} us of CPU a step; {_writer_note(f_udp)}; "
                          f"{runs}: {_rates(shared)} against {_rates(inline)}"))
    rows.append(_rate_row("UDP lockstep without the recorder: the ceiling of a cheaper log", rate_bare, rate_shared,
                          f"the same flight with no log written (companion "
                          f"{f_bare.stats['process_cpu_per_step_us']:.0f} us, simulator {sim_bare * 1e6:.0f} us of "
                          f"CPU a step); baseline: the logged flight; {runs}: {_rates(unlogged)}; "
                          + ("under the 5x target even so: no cheaper log alone reaches it" if rate_bare < 5.0
                             else "a log that cost nothing would reach the 5x target")))
    return rows, f_udp


def run(quick: bool = False) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        quiet, f_udp = quiet_rows(tmp, quick)
        rows += quiet
        rows += busy_rows(tmp, quick)
        f_in, _ = fly(tmp, inprocess=True, priority=True)
        rate_in, rate_udp = rate_of(f_in), rate_of(f_udp)
        rows.append(_rate_row("paper_world_1, in-process (no sockets)", rate_in, rate_udp,
                              f"wall {f_in.stats['wall_s']:.1f} s; baseline: the UDP lockstep flight above"))
        idle = idle_companion_cpu()
        rows.append({"area": "fly", "name": "waiting companion (simulator paused)", "value": idle * 100.0,
                     "unit": "% of a core", "baseline": 5.0, "ratio": idle * 100.0 / 5.0,
                     "note": "1 s of receive() with the simulator stopped; baseline = the 5 % target"})
        # What logging costs on the main job: the same in-process flight without the recorder, interleaved
        # (this VM's speed drifts within minutes), best of three each (the run least disturbed).
        if not quick:
            logged, unlogged = [], []
            for _ in range(3):
                logged.append(rate_of(fly(tmp, inprocess=True)[0]))
                unlogged.append(rate_of(fly(tmp, inprocess=True, record=False)[0]))
            overhead = (max(unlogged) / max(logged) - 1.0) * 100.0
            rows.append({"area": "fly", "name": "logging overhead, in-process flight (all topics, every frame)",
                         "value": overhead, "unit": "% slower", "baseline": 25.0, "ratio": overhead / 25.0,
                         "note": f"best of 3, interleaved: {max(logged):.2f}x real time logged, "
                                 f"{max(unlogged):.2f}x without the recorder (all: {_rates_text(logged)} against "
                                 f"{_rates_text(unlogged)}); baseline = the 25 % target"})
        baseline = os.environ.get("SPGC_BENCH_FLY_BASELINE")
        if baseline:
            rows += baseline_rows(Path(baseline), tmp, quick)
    return rows
