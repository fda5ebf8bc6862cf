"""The flight stack's scheduling priority: `spgc fly` raises it for the companion and the simulator it starts,
``--no-priority`` leaves both alone, and without permission it flies anyway and says why.

Real processes only: a real `spgc fly` and its simulator child (their nice values read from the kernel), a child
that drops root before it asks, real MCAP logs and their report.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import flight_stack_priority, fly_and_watch

from spgc_drone.companion.priority import (
    NICE_FLOOR,
    RAISE_BY,
    ROUND_ROBIN,
    RT_PRIORITY,
    TIME_SHARING,
    current_policy,
    flight_priority,
)
from spgc_drone.log.reader import open_log
from spgc_drone.log.report import safety_report

ROOT = Path(__file__).resolve().parents[1]
HOVER = ROOT / "missions" / "hover.yaml"
NOBODY = 65534


def _nice() -> int:
    return os.getpriority(os.PRIO_PROCESS, 0)


def _fly_and_read_nice(tmp_path: Path, *flags: str) -> tuple[int, int, int, Path]:
    """A real `spgc fly` of the hover mission: (its exit code, its nice and its simulator's, read while both run,
    the log)."""
    code, (companion, simulator), _, log = _fly_and_read(tmp_path, *flags)
    return code, companion, simulator, log


def _fly_and_read(tmp_path: Path, *flags: str) -> tuple[int, tuple[int, int], tuple[int, int], Path]:
    """A real `spgc fly` of the hover mission: (its exit code, the nice values and the scheduling policies of it
    and its simulator, read while both run, the log)."""
    def read(companion: int, simulator: int) -> tuple[tuple[int, int], tuple[int, int]]:
        return ((os.getpriority(os.PRIO_PROCESS, companion), os.getpriority(os.PRIO_PROCESS, simulator)),
                (os.sched_getscheduler(companion), os.sched_getscheduler(simulator)))

    code, (nices, policies), log = fly_and_watch(tmp_path, read, *flags)
    return code, nices, policies, log


# The flights that raise their priority hold the suite's flight-stack lock, as its real-time tests do: one
# raised flight stack at a time on the machine (inside it the test runs raised already, and spgc fly from there).
def test_spgc_fly_raises_the_companion_and_the_simulator_inherits_it(tmp_path):
    with flight_stack_priority():
        code, companion, simulator, log = _fly_and_read_nice(tmp_path)
        raised = max(NICE_FLOOR, _nice() - RAISE_BY)
        before = _nice()
    assert code == 0
    assert companion == raised and simulator == raised
    meta = open_log(log).metadata["priority"]
    assert meta["obtained"] and meta["nice"] == raised and meta["nice_before"] == before
    assert f"priority: nice {raised} (raised from {before}" in safety_report(open_log(log)).text()


def _round_robin_permitted() -> bool:
    """Whether this process may take SCHED_RR (asked in a child, so that this one stays as it is)."""
    probe = "import os; os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(1))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True, check=False).returncode == 0


def test_a_lockstep_flight_stays_on_the_time_sharing_policy(tmp_path):
    """A lockstep flight computes flat out: under SCHED_RR it would take the machine, so it stays niced only."""
    with flight_stack_priority():
        code, _, policies, log = _fly_and_read(tmp_path)
    assert code == 0
    assert policies == (os.SCHED_OTHER, os.SCHED_OTHER)
    meta = open_log(log).metadata["priority"]
    assert not meta["policy_requested"] and meta["policy"] == TIME_SHARING


@pytest.mark.skipif(not _round_robin_permitted(), reason="this process may not take SCHED_RR (no CAP_SYS_NICE, "
                    "`ulimit -r` 0)")
def test_a_realtime_flight_runs_under_sched_rr_and_the_simulator_inherits_it(tmp_path):
    """Real time: the companion and its simulator run under SCHED_RR at RT_PRIORITY, as a PX4 on Linux runs its
    tasks, and the log's metadata and report say so."""
    with flight_stack_priority():
        code, _, policies, log = _fly_and_read(tmp_path, "--realtime")
    assert code == 0
    assert policies == (os.SCHED_RR, os.SCHED_RR)
    meta = open_log(log).metadata["priority"]
    assert meta["policy_requested"] and meta["obtained"]
    assert meta["policy"] == ROUND_ROBIN and meta["rt_priority"] == RT_PRIORITY
    text = safety_report(open_log(log)).text()
    assert f"priority: SCHED_RR {RT_PRIORITY} (real time" in text
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the suite's own process is left as it was


@pytest.mark.skipif(not _round_robin_permitted(), reason="this process may not take SCHED_RR")
def test_the_realtime_policy_is_restored_after_the_block():
    with flight_priority(realtime=True) as p:
        inside = current_policy()
    assert p.policy == ROUND_ROBIN == inside and p.obtained
    assert current_policy() == TIME_SHARING and os.sched_getparam(0).sched_priority == 0


_WITHOUT_CAP = """
import json
from spgc_drone.companion.priority import current_policy, flight_priority
with flight_priority(realtime=True) as p:
    inside = current_policy()
print(json.dumps({**p.to_dict(), "inside": inside, "after": current_policy()}))
"""


@pytest.mark.skipif(shutil.which("setpriv") is None, reason="needs util-linux setpriv to drop CAP_SYS_NICE")
@pytest.mark.skipif(os.geteuid() != 0, reason="drops CAP_SYS_NICE from root: needs the suite to run as root")
def test_without_permission_a_realtime_flight_stays_time_shared_and_says_how_to_allow_it():
    """Root without CAP_SYS_NICE and with RLIMIT_RTPRIO 0 may not take SCHED_RR: the flight runs time-shared,
    the result is not 'obtained', and its line names the limit and the two ways to allow it."""
    done = subprocess.run(["setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice", "--",
                           "prlimit", "--rtprio=0", "--", sys.executable, "-c", _WITHOUT_CAP],
                          cwd=ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["policy_requested"] and got["policy"] == TIME_SHARING == got["inside"] == got["after"]
    assert not got["obtained"] and got["rt_priority"] == 0
    assert "`ulimit -r` is 0" in got["policy_reason"] and "CAP_SYS_NICE" in got["policy_reason"]
    assert "rtprio" in got["policy_reason"] and "SCHED_RR not obtained: not permitted" in got["text"]


def test_no_priority_leaves_both_processes_where_they_were(tmp_path):
    code, companion, simulator, log = _fly_and_read_nice(tmp_path, "--no-priority")
    assert code == 0
    assert companion == _nice() and simulator == _nice()
    meta = open_log(log).metadata["priority"]
    assert not meta["requested"] and not meta["raised"] and meta["nice"] == _nice()
    assert "priority: nice" in safety_report(open_log(log)).text() and "not asked for" in meta["text"]


_AS_NOBODY = f"""
import json, os, resource, sys
from spgc_drone.companion.priority import flight_priority
limit = int(sys.argv[1])
resource.setrlimit(resource.RLIMIT_NICE, (limit, limit))
os.setgroups([])
os.setgid({NOBODY})
os.setuid({NOBODY})
with flight_priority() as p:
    inside = os.getpriority(os.PRIO_PROCESS, 0)
print(json.dumps({{**p.to_dict(), "inside": inside, "after": os.getpriority(os.PRIO_PROCESS, 0)}}))
"""


@pytest.mark.skipif(os.geteuid() != 0, reason="drops root to nobody in a child: needs the suite to run as root")
@pytest.mark.parametrize("limit", [0, 25, 30])
def test_without_permission_it_goes_as_far_as_rlimit_nice_allows_and_says_why(limit):
    """As nobody (no CAP_SYS_NICE), RLIMIT_NICE ``limit`` allows nice >= 20 - limit: none, part or all of the raise."""
    hard = resource.getrlimit(resource.RLIMIT_NICE)[1]
    if hard != resource.RLIM_INFINITY and limit > hard:
        pytest.skip(f"RLIMIT_NICE's hard limit here is {hard} and this root may not raise it (no CAP_SYS_RESOURCE)")
    done = subprocess.run([sys.executable, "-c", _AS_NOBODY, str(limit)], cwd=ROOT, capture_output=True, text=True,
                          check=False)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    before = _nice()
    target = max(NICE_FLOOR, before - RAISE_BY)
    expected = max(target, min(before, 20 - limit))
    assert got["nice_before"] == before and got["target"] == target
    assert got["nice"] == expected == got["inside"]
    assert got["after"] == before  # restored: lowering one's priority is always permitted
    assert got["obtained"] == (expected == target)
    if expected != target:
        assert "not permitted" in got["reason"] and "ulimit -e" in got["reason"] and "CAP_SYS_NICE" in got["reason"]
        assert got["text"].startswith(f"nice {expected} (")
    else:
        assert got["reason"] == ""


def test_not_asked_for_changes_nothing():
    before = _nice()
    with flight_priority(enabled=False) as p:
        assert _nice() == before
    assert not p.requested and not p.raised and p.nice == before and _nice() == before


@pytest.mark.skipif(shutil.which("setpriv") is None, reason="needs util-linux setpriv to drop CAP_SYS_NICE")
@pytest.mark.skipif(os.geteuid() != 0, reason="drops CAP_SYS_NICE from root: needs the suite to run as root")
def test_a_flight_without_permission_still_flies_and_its_log_says_why(tmp_path):
    """Root without CAP_SYS_NICE (and RLIMIT_NICE 0) may not raise: `spgc fly` says so in one line, flies, and the
    log's metadata and report record the priority it flew at and why."""
    done = subprocess.run(["setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice", "--",
                           "prlimit", "--nice=0", "--",
                           sys.executable, "-m", "spgc_drone", "fly", str(HOVER), "--inprocess", "--quiet",
                           "--log-dir", str(tmp_path)], cwd=ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    lines = [ln for ln in done.stderr.splitlines() if ln.startswith("priority:")]
    assert len(lines) == 1 and "not permitted" in lines[0], done.stderr
    log = Path(done.stdout.strip().splitlines()[-1].removeprefix("log: "))
    meta = open_log(log).metadata["priority"]
    assert meta["requested"] and not meta["obtained"] and meta["nice"] == _nice()
    report = safety_report(open_log(log))
    assert report.verdict == "PASS"
    assert f"priority: nice {_nice()} (not raised to {max(NICE_FLOOR, _nice() - RAISE_BY)}: not permitted" \
        in report.text()
