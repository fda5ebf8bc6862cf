"""The flight stack's scheduling priority: a flight runs above the machine's other work, as a deployed flight
stack does on a shared computer (a PX4 on Linux raises its tasks; a robot's control process is niced).

``raise_priority()`` lowers this process's nice value by ``RAISE_BY`` (to at most ``NICE_FLOOR``) and says what
it got; it never raises an exception: without permission (no CAP_SYS_NICE, and RLIMIT_NICE, ``ulimit -e``, too
low) the flight flies at the priority it has, and the result says why and how to allow it. ``flight_priority()``
does the same for a block and restores the nice value after it.

On Linux the nice value belongs to the thread: raise it from the thread that then starts the flight, before
its threads and child processes (the simulator), which inherit it.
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


@dataclass(frozen=True)
class Priority:
    """The nice value a flight ran at, and whether it was raised as asked (and why not)."""

    requested: bool  # False: the caller did not ask (--no-priority, a campaign worker)
    nice_before: int
    nice: int  # what this process (and the simulator it starts) runs at
    target: int  # what was asked for
    reason: str = ""  # why the target was not reached ("" when it was, or was not asked for)

    @property
    def raised(self) -> bool:
        """The flight runs above the priority it started with."""
        return self.nice < self.nice_before

    @property
    def obtained(self) -> bool:
        """The flight runs at the priority it asked for."""
        return self.requested and self.nice == self.target

    def text(self) -> str:
        """One line: the nice value and how it came about."""
        if not self.requested:
            return f"nice {self.nice} (not raised: not asked for, e.g. --no-priority)"
        if self.obtained:
            how = f"raised from {self.nice_before}" if self.raised else "already there"
            return f"nice {self.nice} ({how}, above the machine's other work)"
        partly = f"raised from {self.nice_before} only, " if self.raised else ""
        return f"nice {self.nice} ({partly}not raised to {self.target}: {self.reason})"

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


def raise_priority(by: int = RAISE_BY) -> Priority:
    """Lower this thread's nice value by ``by`` (not under NICE_FLOOR) and say what it got; never raises.

    Without permission for the whole step, it goes as far as RLIMIT_NICE allows (if that is above the start)."""
    before = current_nice()
    target = max(NICE_FLOOR, before - by)
    if target >= before:
        return Priority(True, before, before, target)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, target)
        return Priority(True, before, current_nice(), target)
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EACCES):
            return Priority(True, before, current_nice(), target, f"setpriority failed: {exc}")
    limit = _nice_rlimit()
    if limit is not None and target < 20 - limit < before:  # as far as RLIMIT_NICE allows
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, 20 - limit)
    return Priority(True, before, current_nice(), target, _not_permitted(before, target, limit))


def restore_priority(priority: Priority) -> None:
    """Back to the nice value before ``raise_priority`` (lowering priority is always permitted); never raises."""
    if priority.nice != priority.nice_before:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, priority.nice_before)


@contextlib.contextmanager
def flight_priority(enabled: bool = True, by: int = RAISE_BY) -> Iterator[Priority]:
    """The block runs at the raised priority (``enabled``), restored after; yields what it got."""
    priority = raise_priority(by) if enabled else not_requested()
    try:
        yield priority
    finally:
        restore_priority(priority)
