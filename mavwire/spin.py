"""A lockstep partner's answer, waited for by spinning while this process has a core to itself.

In lockstep the station and the simulator take turns: each sends, then waits for the other's
datagrams, a few hundred microseconds later for a small fleet. A wait that blocks in
``select`` or ``poll`` costs more than the answer's travel: the sleeping process's core goes
idle and has to be woken (on this project's 2-core test machine a UDP round trip between two
processes took 80-95 us blocking and 12 us spinning). So before blocking, a lockstep wait
checks its sockets again and again, giving the core away between checks (``sched_yield``),
for at most `SPIN_S`.

Spinning only pays while the partner runs on another core. When the machine has more runnable
work than cores, a spinner takes time from that work (the partner's too) and every tick slows
down; so a spin that ran on less than `FAIR_SHARE` of its wall time (this thread was not
running meanwhile: other work wanted the core), or that ended without the answer, stops
spinning for `BACKOFF_S` of wall time: the waits block as they would without it. A machine
with one core never spins.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")

SPIN_S = 0.001
"""Longest spin before a wait blocks, wall s: more than a small fleet's turn (0.2-0.6 ms)."""
FAIR_SHARE = 0.5
"""A spin that ran on less than this share of its wall time was taking turns with other work
for its core."""
JUDGED_S = 0.0001
"""Spins shorter than this (wall s) are not judged: the clocks' resolution and one time
slice's noise."""
BACKOFF_S = 0.02
"""How long a preempted or unanswered spin stops spinning, wall s, doubled for each such spin
in a row up to `MAX_BACKOFF_S` (a busy machine then spins about once a second)."""
MAX_BACKOFF_S = 1.0


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class Spinner:
    """Spins for a lockstep wait (module docstring); one per waiting loop."""

    def __init__(self, budget_s: float = SPIN_S) -> None:
        """budget_s: the longest spin, wall s (0: never spin)."""
        self.budget_s = budget_s if _cores() > 1 else 0.0
        self._resume = 0.0
        """perf_counter time before which waits do not spin (a backoff)."""
        self._backoff = BACKOFF_S
        """The next backoff, wall s."""
        self.answered = 0
        """Spins that found the answer."""
        self.backoffs = 0
        """Spins that ended preempted or unanswered, each followed by a backoff."""

    def wait(self, check: Callable[[], T], block: Callable[[], T]) -> T:
        """A lockstep wait: ``check()`` (a look that does not wait), then a spin of such
        looks, then ``block()`` (the wait that sleeps) if neither found anything."""
        return check() or self.spin(check) or block()

    def spin(self, check: Callable[[], T]) -> T | None:
        """``check()`` again and again until it returns something true (returned) or the spin
        ends (None: the caller blocks as usual)."""
        start = time.perf_counter()
        if self.budget_s <= 0.0 or start < self._resume:
            return None
        cpu0 = time.thread_time()
        end = start + self.budget_s
        got = None
        now = start
        while now < end:
            os.sched_yield()
            got = check()
            now = time.perf_counter()
            if got:
                break
        wall = now - start
        if not got or (wall > JUDGED_S and time.thread_time() - cpu0 < FAIR_SHARE * wall):
            self.backoffs += 1
            self._resume = now + self._backoff
            self._backoff = min(2.0 * self._backoff, MAX_BACKOFF_S)
            return got or None
        self.answered += 1
        self._backoff = BACKOFF_S
        return got
