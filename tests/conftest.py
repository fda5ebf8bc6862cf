"""Shared test fixtures."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator


@contextlib.contextmanager
def flight_stack_priority() -> Iterator[None]:
    """Run this process and the simulators it starts (they inherit it) above the machine's other work, as a flight
    stack is deployed on a shared computer; where the user may not raise priority, nothing changes."""
    before = os.getpriority(os.PRIO_PROCESS, 0)
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, 0, max(-20, before - 10))
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, before)
