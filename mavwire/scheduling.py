"""How a real-time loop asks the operating system to run it on time (station and simulator).

On a loaded 2-core machine a sleeping Python loop wakes tens of milliseconds late (p99 26 ms,
max 33 ms with two busy loops running); as SCHED_FIFO at a low real-time priority it wakes
within about 2 ms (at nice -10, p99 9 ms). Both sides ask for that before their real-time
loop and fall back silently where the system does not permit it.
"""

from __future__ import annotations

import contextlib
import os

REALTIME_PRIORITY = 10
"""SCHED_FIFO priority asked for: low, so that the kernel's own threads still come first."""
NICE = -10
"""The nice value asked for where SCHED_FIFO is not permitted."""


def raise_priority() -> str:
    """Run this process ahead of ordinary work: SCHED_FIFO where permitted, else a lower nice
    value, else nothing (silently). Returns what was granted: "fifo", "nice" or "normal"."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
        return "fifo"
    except (AttributeError, OSError):
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, 0, NICE)
        return "nice"
    except (AttributeError, OSError):
        return "normal"


def ordinary_priority() -> None:
    """Back to ordinary scheduling: a real-time loop that cannot keep up must not starve the
    rest of the machine."""
    with contextlib.suppress(AttributeError, OSError):
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
