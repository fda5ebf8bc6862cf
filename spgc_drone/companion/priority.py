"""The flight stack's scheduling priority: a flight runs above the machine's other work, as a deployed flight
stack does on a shared computer (a PX4 on Linux raises its tasks; a robot's control process is niced).

``raise_priority()`` lowers this process's nice value by ``RAISE_BY`` (to at most ``NICE_FLOOR``) and says what
it got; it never raises an exception: without permission (no CAP_SYS_NICE, and RLIMIT_NICE, ``ulimit -e``, too
low) the flight flies at the priority it has, and the result says why and how to allow it. ``flight_priority()``
does the same for a block and restores the nice value after it.

A real-time flight (not step-locked) also asks for the round-robin real-time policy, SCHED_RR at
``RT_PRIORITY``, as a PX4 on Linux runs its tasks: a niced process still shares the CPU with other work at its own
nice value (another flight stack, a build) and waits behind it for tens to hundreds of ms, where a real-time task
runs as soon as its datagram arrives. A real-time flight mostly sleeps, so it takes little from the machine, and
the kernel's real-time throttling leaves the rest 5 % of each second even if it did not. A lockstep flight
computes flat out and stays on the time-sharing policy, where the nice value is its share.

On Linux the nice value and the policy belong to the thread: raise them from the thread that then starts the
flight, before its threads and child processes (the simulator), which inherit them.
"""

from __future__ import annotations

import contextlib
import errno
import os
import resource
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Any

RAISE_BY = 10
"""How far a flight lowers the nice value (a step above ordinary work, under the kernel's own threads)."""
NICE_FLOOR = -20
"""The lowest nice value Linux allows (the highest priority)."""
RT_PRIORITY = 10
"""SCHED_RR priority of a real-time flight (1-99): above every time-shared task, under the kernel's own real-time
threads (watchdogs and migration run at 99)."""
TIME_SHARING = "SCHED_OTHER"
ROUND_ROBIN = "SCHED_RR"


@dataclass(frozen=True)
class Priority:
    """The nice value a flight ran at, and whether it was raised as asked (and why not)."""

    requested: bool  # False: the caller did not ask (--no-priority, a campaign worker)
    nice_before: int
    nice: int  # what this process (and the simulator it starts) runs at
    target: int  # what was asked for
    reason: str = ""  # why the target was not reached ("" when it was, or was not asked for)
    policy_requested: bool = False  # a real-time flight asks for ROUND_ROBIN too
    policy: str = TIME_SHARING  # what it runs under
    rt_priority: int = 0  # its real-time priority (0 on the time-sharing policy)
    policy_reason: str = ""  # why ROUND_ROBIN was not obtained, when asked for

    @property
    def raised(self) -> bool:
        """The flight runs above the priority it started with."""
        return self.nice < self.nice_before

    @property
    def obtained(self) -> bool:
        """The flight runs at the priority it asked for (the nice value, and the real-time policy if asked)."""
        return self.requested and self.nice == self.target and (not self.policy_requested
                                                               or self.policy == ROUND_ROBIN)

    def text(self) -> str:
        """One line: the nice value, the policy, and how they came about."""
        if not self.requested:
            return f"nice {self.nice} (not raised: not asked for, e.g. --no-priority)"
        if self.nice == self.target:
            how = f"raised from {self.nice_before}" if self.raised else "already there"
            line = f"nice {self.nice} ({how}, above the machine's other work)"
        else:
            partly = f"raised from {self.nice_before} only, " if self.raised else ""
            line = f"nice {self.nice} ({partly}not raised to {self.target}: {self.reason})"
        if self.policy == ROUND_ROBIN:
            return f"{ROUND_ROBIN} {self.rt_priority} (real time: runs as soon as its data arrives), {line}"
        if self.policy_requested:
            return f"{line}; {ROUND_ROBIN} not obtained: {self.policy_reason}"
        return line

    def to_dict(self) -> dict[str, Any]:
        """For the log's metadata (``priority``): the fields, the derived flags and the line the report prints."""
        return {**asdict(self), "raised": self.raised, "obtained": self.obtained, "text": self.text()}


def current_nice() -> int:
    return os.getpriority(os.PRIO_PROCESS, 0)


def _nice_rlimit() -> int | None:
    """RLIMIT_NICE's soft limit (``ulimit -e``: an unprivileged process may reach nice 20 - it), or None."""
    soft, _ = resource.getrlimit(resource.RLIMIT_NICE)
    return None if soft == resource.RLIM_INFINITY else int(soft)


def _not_permitted(before: int, target: int, limit: int | None) -> str:
    shown = "unlimited" if limit is None else limit
    allows = "" if limit is None else (f", which allows nice >= {20 - limit} only" if 20 - limit < before
                                       else ", which allows no raise")
    return (f"not permitted (no CAP_SYS_NICE; `ulimit -e` is {shown}{allows}): raise it to {20 - target} (root "
            f"sets the hard limit: '<user> - nice {target}' in /etc/security/limits.conf, or LimitNICE={20 - target} "
            f"in a systemd unit), or run with CAP_SYS_NICE")


def not_requested() -> Priority:
    """The priority a flight that did not ask for a raise runs at."""
    nice = current_nice()
    return Priority(False, nice, nice, nice)


def _raise_nice(by: int) -> tuple[int, int, int, str]:
    """(nice before, nice now, target, why short of it): lower the nice value by ``by``, not under NICE_FLOOR,
    and without permission for the whole step as far as RLIMIT_NICE allows (if that is above the start)."""
    before = current_nice()
    target = max(NICE_FLOOR, before - by)
    if target >= before:
        return before, before, target, ""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, target)
        return before, current_nice(), target, ""
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EACCES):
            return before, current_nice(), target, f"setpriority failed: {exc}"
    limit = _nice_rlimit()
    if limit is not None and target < 20 - limit < before:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, 20 - limit)
    return before, current_nice(), target, _not_permitted(before, target, limit)


def _round_robin() -> tuple[str, int, str]:
    """(policy, real-time priority, why not ROUND_ROBIN): ask for SCHED_RR at RT_PRIORITY, or as high as
    RLIMIT_RTPRIO allows an unprivileged process."""
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    wanted = RT_PRIORITY
    tries = [wanted]
    if soft != resource.RLIM_INFINITY and 1 <= soft < wanted:  # what RLIMIT_RTPRIO allows without CAP_SYS_NICE
        tries.append(int(soft))
    for prio in tries:
        try:
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(prio))
            return ROUND_ROBIN, os.sched_getparam(0).sched_priority, ""
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.EACCES):
                return TIME_SHARING, 0, f"sched_setscheduler failed: {exc}"
    shown = "unlimited" if soft == resource.RLIM_INFINITY else soft
    return TIME_SHARING, 0, (f"not permitted (no CAP_SYS_NICE; `ulimit -r` is {shown}): allow real-time priority "
                             f"{wanted} ('<user> - rtprio {wanted}' in /etc/security/limits.conf, or "
                             f"LimitRTPRIO={wanted} in a systemd unit), or run with CAP_SYS_NICE")


def raise_priority(by: int = RAISE_BY, realtime: bool = False) -> Priority:
    """Lower this thread's nice value by ``by`` (not under NICE_FLOOR) and, for a ``realtime`` flight, ask for
    ROUND_ROBIN too; say what it got; never raises. Without permission it goes as far as the rlimits allow."""
    before, nice, target, reason = _raise_nice(by)
    if not realtime:
        return Priority(True, before, nice, target, reason)
    policy, rt_priority, why = _round_robin()
    return Priority(True, before, nice, target, reason, True, policy, rt_priority, why)


def restore_priority(priority: Priority) -> None:
    """Back to the policy and nice value before ``raise_priority`` (lowering priority is always permitted);
    never raises."""
    if priority.policy != TIME_SHARING:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    if priority.nice != priority.nice_before:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, priority.nice_before)


def current_policy() -> str:
    """The calling thread's scheduling policy: ROUND_ROBIN, TIME_SHARING, or the kernel's number for another."""
    policy = os.sched_getscheduler(0)
    return {os.SCHED_RR: ROUND_ROBIN, os.SCHED_OTHER: TIME_SHARING}.get(policy, str(policy))


@contextlib.contextmanager
def flight_priority(enabled: bool = True, by: int = RAISE_BY, realtime: bool = False) -> Iterator[Priority]:
    """The block runs at the raised priority (``enabled``; with ROUND_ROBIN for a ``realtime`` flight), restored
    after; yields what it got."""
    priority = raise_priority(by, realtime) if enabled else not_requested()
    try:
        yield priority
    finally:
        restore_priority(priority)
