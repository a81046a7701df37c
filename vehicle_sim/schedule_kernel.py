"""Compiled scan of the telemetry stream schedule (`telemetry.StreamSchedule`).

Which of the (n, S) streams are due at a step, and when the next one is: one compiled pass
over the schedule instead of a handful of numpy calls at every event.
"""

from __future__ import annotations

import numba
import numpy as np

from mavwire.jit_cache import disk_cache_available

# Compiled code is cached on disk (beside this file, or numba's user cache directory), so
# only a first start compiles; where no cache directory is writable it compiles in memory.
_CACHE = disk_cache_available(__file__)


@numba.njit(cache=_CACHE)
def due_streams(next_due: np.ndarray, interval: np.ndarray, k: int) -> tuple[np.ndarray, int]:
    """Streams due at step ``k`` as flat indices row * S + column of the (n, S) schedule, in
    row-major order, each moved on by its interval (from ``k`` when it fell behind), in
    place; and the smallest next due step afterwards (`telemetry.StreamSchedule.due`)."""
    n, s = next_due.shape
    hits = np.empty(n * s, np.int64)
    m = 0
    smallest = np.iinfo(np.int64).max
    for i in range(n):
        for c in range(s):
            at = next_due[i, c]
            if at <= k:
                hits[m] = i * s + c
                m += 1
                at += interval[i, c]
                if at <= k:
                    at = k + interval[i, c]
                next_due[i, c] = at
            smallest = min(smallest, at)
    return hits[:m], smallest


@numba.njit(cache=_CACHE)
def due_streams_split(next_due: np.ndarray, interval: np.ndarray, k: int, first: int,
                      last: int, skip: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """`due_streams`, split for framing: the due streams outside columns first..last as flat
    indices (row-major), those inside as bits per row (bit c - first), the count per row of
    due streams before column ``first``; column ``skip`` (or none, -1) is rescheduled but
    left out of all three; the bits of all rows or-ed; and the smallest next due step
    afterwards."""
    n, s = next_due.shape
    cold = np.empty(n * s, np.int64)
    bits = np.zeros(n, np.int64)
    before = np.zeros(n, np.int64)
    m = 0
    smallest = np.iinfo(np.int64).max
    for i in range(n):
        for c in range(s):
            at = next_due[i, c]
            if at <= k:
                if c == skip:
                    pass
                elif first <= c <= last:
                    bits[i] |= 1 << (c - first)
                else:
                    cold[m] = i * s + c
                    m += 1
                    if c < first:
                        before[i] += 1
                at += interval[i, c]
                if at <= k:
                    at = k + interval[i, c]
                next_due[i, c] = at
            smallest = min(smallest, at)
    union = 0
    for i in range(n):
        union |= bits[i]
    return cold[:m], bits, before, union, smallest
