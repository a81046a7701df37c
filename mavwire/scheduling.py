"""How a loop asks the operating system and the interpreter to run it on time (station and
simulator): the real-time priority, and a start-up without the cyclic collector.

On a loaded 2-core machine a sleeping Python loop wakes tens of milliseconds late (p99 26 ms,
max 33 ms with two busy loops running); as SCHED_FIFO at a low real-time priority it wakes
within about 2 ms (at nice -10, p99 9 ms). Both sides ask for that before their real-time
loop and fall back silently where the system does not permit it.
"""

from __future__ import annotations

import contextlib
import gc
import os
from collections.abc import Iterator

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


_collector_paused = False


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """The cyclic collector off for a command's start-up inside (its imports and compiled
    code: about a million objects and almost no garbage, which its full passes walked for
    0.2 s in the station), until `resume_collector` or the end; nothing if it is off
    already."""
    global _collector_paused
    if not gc.isenabled():
        yield
        return
    gc.disable()
    _collector_paused = True
    try:
        yield
    finally:
        if _collector_paused:  # not resumed: a run refused or failed before its flight
            _collector_paused = False
            gc.enable()


def resume_collector() -> None:
    """Before a flight: the objects alive now frozen out of the collector's passes (no pass
    during the flight walks the modules and compiled code), and the collector on again if
    `collector_paused` turned it off. With the collector left on (a caller's own process) the
    garbage is collected once first; left off by the caller, it stays off."""
    global _collector_paused
    if gc.isenabled():
        gc.collect()
    gc.freeze()
    if _collector_paused:
        _collector_paused = False
        gc.enable()
