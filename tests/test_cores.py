"""A lockstep flight's placement: `spgc fly` times a UDP round trip on one CPU and across two, then puts the
companion and the simulator it starts on one CPU, the idlest, unless the trip across costs little more, and
restores its own CPU set after; ``--one-core`` shares one CPU without timing, ``--separate-cores`` leaves both to
the scheduler.

Real processes only: a real `spgc fly` and its simulator child (their CPU sets read from the kernel while both
run), real children of ``shared_core`` and of the round-trip probe, the kernel's own /proc/stat, real MCAP logs.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import fly_and_watch
from hypothesis import given
from hypothesis import strategies as st

from spgc_drone.companion.cores import (
    _ECHO,
    ECHO_IDLE_S,
    HANDOVER_GAIN_US,
    Placement,
    _idle_ticks,
    handover_us,
    idlest,
    share_one_cpu,
    shared_core,
)
from spgc_drone.log.reader import open_log
from spgc_drone.log.report import safety_report

ROOT = Path(__file__).resolve().parents[1]
HOVER = ROOT / "missions" / "hover.yaml"
ALLOWED = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set()
needs_two = pytest.mark.skipif(len(ALLOWED) < 2, reason="needs at least two allowed CPUs")
_PRINT_CPUS = "import os; print(sorted(os.sched_getaffinity(0)))"


def _child_cpus() -> list[int]:
    return eval(subprocess.run([sys.executable, "-c", _PRINT_CPUS], capture_output=True, text=True,  # noqa: S307
                               check=True).stdout)


@needs_two
def test_the_block_and_its_children_run_on_one_allowed_cpu_and_the_cpu_set_comes_back():
    before = os.sched_getaffinity(0)
    with shared_core() as placement:
        inside = os.sched_getaffinity(0)
        child = _child_cpus()
    assert placement.requested and placement.cpu in before
    assert inside == {placement.cpu} and child == [placement.cpu]
    assert set(placement.allowed) == before and os.sched_getaffinity(0) == before
    assert placement.text() == f"the companion and the simulator share CPU {placement.cpu}"
    assert placement.to_dict()["cpu"] == placement.cpu and placement.to_dict()["text"] == placement.text()


def _echo_children() -> list[int]:
    """This process's children running the round-trip probe's echo."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            if ppid == os.getpid() and b"getsockname" in (stat.parent / "cmdline").read_bytes():
                found.append(int(stat.parent.name))
        except (OSError, ValueError, IndexError):
            continue
    return found


@needs_two
def test_the_round_trip_probe_times_both_placements_and_leaves_nothing_behind():
    before = os.sched_getaffinity(0)
    cpu, other = sorted(before)[:2]
    one_us, across_us = handover_us(cpu, other, rounds=2, per_round=20)
    assert 0.0 < one_us < 1e6 and 0.0 < across_us < 1e6
    assert os.sched_getaffinity(0) == before and _echo_children() == []


@needs_two
def test_a_probe_that_cannot_place_its_child_raises_and_still_cleans_up():
    before = os.sched_getaffinity(0)
    with pytest.raises(OSError):
        handover_us(min(before), 4096)  # no such CPU: the kernel refuses the child's CPU set
    assert os.sched_getaffinity(0) == before and _echo_children() == []


def test_the_echo_child_ends_by_itself_when_nobody_talks_to_it():
    """As after a probe killed mid-way: the child answers, then exits once idle, never left behind."""
    child = subprocess.Popen([sys.executable, "-c", _ECHO], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        port = int(child.stdout.readline())
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.settimeout(5.0)
            sock.sendto(b"p", ("127.0.0.1", port))
            assert sock.recv(64) == b"p"
        t0 = time.monotonic()
        assert child.wait(ECHO_IDLE_S + 10.0) == 0
        assert time.monotonic() - t0 >= ECHO_IDLE_S - 0.5
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        if child.stdout is not None:
            child.stdout.close()


@given(st.floats(0.0, 1e4), st.floats(0.0, 1e4), st.floats(0.0, 1e4))
def test_one_cpu_is_shared_exactly_when_the_trip_across_costs_the_gain_or_more(one, across, more):
    assert share_one_cpu(one, across) == (across - one >= HANDOVER_GAIN_US)
    if share_one_cpu(one, across):
        assert share_one_cpu(one, across + more)  # a slower trip across never tips it to two cores
    whole = float(int(one))  # the gain itself, exactly: shared (a whole number of us added and taken again)
    assert share_one_cpu(whole, whole + HANDOVER_GAIN_US) and not share_one_cpu(one, one + HANDOVER_GAIN_US / 2)


def test_a_measured_placement_says_both_round_trips():
    shared = Placement(True, 1, (0, 1), "", 6.2, 73.6)
    assert shared.text() == ("the companion and the simulator share CPU 1: a UDP round trip took 6 us on one CPU, "
                             "74 us across two")
    spread = Placement(True, None, (0, 1), "", 9.5, 11.0)
    assert spread.text() == ("the companion and the simulator run on any CPU: a UDP round trip took 10 us on one "
                             "CPU, 11 us across two")
    assert spread.to_dict()["one_us"] == 9.5 and spread.to_dict()["across_us"] == 11.0
    assert Placement(True, 1, (0, 1), "not measured: no answer").text().endswith("CPU 1 (not measured: no answer)")


@needs_two
def test_a_measured_block_runs_where_its_round_trips_say():
    before = os.sched_getaffinity(0)
    with shared_core(measure=True) as placement:
        inside = os.sched_getaffinity(0)
    if placement.one_us is None or placement.across_us is None:  # the probe failed: one CPU, saying why
        assert placement.cpu in before and inside == {placement.cpu} and "not measured: " in placement.reason
    elif share_one_cpu(placement.one_us, placement.across_us):
        assert placement.cpu in before and inside == {placement.cpu}
    else:
        assert placement.cpu is None and inside == before
    assert os.sched_getaffinity(0) == before and _echo_children() == []


@needs_two
def test_the_cpu_set_comes_back_when_the_block_raises():
    before = os.sched_getaffinity(0)
    with pytest.raises(RuntimeError, match="mid-flight"), shared_core():
        raise RuntimeError("mid-flight")
    assert os.sched_getaffinity(0) == before


def test_not_asked_for_changes_nothing():
    before = os.sched_getaffinity(0)
    with shared_core(enabled=False) as placement:
        assert os.sched_getaffinity(0) == before
    assert not placement.requested and placement.cpu is None
    assert placement.text() == "the companion and the simulator run on any CPU"


def test_with_one_allowed_cpu_it_stays_there_and_says_why():
    """In a thread confined to one CPU (as `taskset -c N` would run the flight): nothing to choose."""
    seen: dict = {}
    one = max(ALLOWED)

    def confined() -> None:
        os.sched_setaffinity(0, {one})
        with shared_core() as placement:
            seen["inside"] = os.sched_getaffinity(0)
        seen["placement"], seen["after"] = placement, os.sched_getaffinity(0)

    thread = threading.Thread(target=confined)
    thread.start()
    thread.join()
    placement = seen["placement"]
    assert seen["inside"] == seen["after"] == {one}
    assert placement.requested and placement.cpu is None and placement.allowed == (one,)
    assert placement.text().endswith("(only one CPU is allowed)")


def test_proc_stat_gives_every_allowed_cpu_an_idle_count_that_only_grows():
    before = _idle_ticks()
    time.sleep(0.05)
    after = _idle_ticks()
    assert set(before) >= ALLOWED and set(before) == set(after)
    assert all(after[cpu] >= before[cpu] >= 0 for cpu in before)


@given(st.dictionaries(st.integers(0, 63), st.tuples(st.integers(0, 10**6), st.integers(0, 10**4)), min_size=1))
def test_the_idlest_cpu_is_the_allowed_one_whose_idle_time_grew_most(ticks):
    allowed = set(ticks)
    before = {cpu: start for cpu, (start, _) in ticks.items()}
    after = {cpu: start + grew for cpu, (start, grew) in ticks.items()}
    chosen = idlest(allowed, before, after)
    most = max(grew for _, grew in ticks.values())
    assert ticks[chosen][1] == most
    assert chosen == max(cpu for cpu, (_, grew) in ticks.items() if grew == most)  # ties: away from CPU 0


def _fly_and_read_cpus(tmp_path: Path, *flags: str) -> tuple[int, set[int], set[int], dict]:
    """A real lockstep `spgc fly` of the hover mission: (its exit code, its CPU set and its simulator's, read
    while both run, the log's placement metadata)."""
    code, (companion, simulator), log = fly_and_watch(
        tmp_path, lambda c, s: (os.sched_getaffinity(c), os.sched_getaffinity(s)), "--no-priority", *flags)
    report = safety_report(open_log(log)).text()
    placement = open_log(log).metadata["placement"]
    assert f"placement: {placement['text']}\n" in report  # the report says where the evidence was flown
    return code, companion, simulator, placement


@needs_two
def test_spgc_fly_places_the_companion_and_its_simulator_as_the_round_trips_say(tmp_path):
    code, companion, simulator, placement = _fly_and_read_cpus(tmp_path)
    assert code == 0
    assert placement["requested"] and set(placement["allowed"]) == ALLOWED
    one, across = placement["one_us"], placement["across_us"]
    if one is None:  # the probe failed here: one CPU, as without it, and the report says why
        assert companion == simulator == {placement["cpu"]} and "(not measured: " in placement["text"]
        return
    assert one > 0.0 and across > 0.0
    if share_one_cpu(one, across):
        assert companion == simulator == {placement["cpu"]}
        assert placement["text"].startswith(f"the companion and the simulator share CPU {placement['cpu']}: ")
    else:
        assert companion == simulator == ALLOWED and placement["cpu"] is None
        assert placement["text"].startswith("the companion and the simulator run on any CPU: ")
    assert placement["text"].endswith(f"took {one:.0f} us on one CPU, {across:.0f} us across two")


@needs_two
def test_one_core_shares_the_idlest_cpu_without_timing_it(tmp_path):
    code, companion, simulator, placement = _fly_and_read_cpus(tmp_path, "--one-core")
    assert code == 0
    assert companion == simulator == {placement["cpu"]}
    assert placement["one_us"] is None and placement["across_us"] is None
    assert placement["text"] == f"the companion and the simulator share CPU {placement['cpu']}"


@needs_two
def test_separate_cores_leaves_both_to_the_scheduler(tmp_path):
    code, companion, simulator, placement = _fly_and_read_cpus(tmp_path, "--separate-cores")
    assert code == 0
    assert companion == simulator == ALLOWED
    assert not placement["requested"] and placement["cpu"] is None
