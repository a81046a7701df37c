"""Round-trip time to each vehicle, by MAVLink TIMESYNC as PX4 answers it.

The station sends TIMESYNC(tc1 = 0, ts1 = its monotonic clock, ns); PX4
(``mavlink_timesync.cpp``), ArduPilot and vehicle_sim answer TIMESYNC(tc1 = their clock, ns;
ts1 echoed). The answer's arrival minus ts1 is one round trip: uplink, the vehicle's handling
(vehicle_sim answers at the physics step of arrival, within 2 ms), downlink. A sample's one-way
delay is not observable without a common clock (only the sum is), so this is what the record
reports; vehicle_sim's compensation does not need the split (each setpoint carries its
sample's vehicle time), the station's own prediction for autopilots that ignore that stamp
takes the fastest and the median round trip (`gcs.estimation.prediction`).

`RoundTrip` keeps the last `WINDOW` round trips of one vehicle and their minimum (the
fastest exchange bounds the link's fixed delay, as the sample clock's minimum filter does).
Times: station monotonic s; stamps ns.
"""

from __future__ import annotations

from collections import deque

from gcs.timing.deadlines import Histogram

PERIOD_S = 1.0
"""Station s between two requests to one vehicle (PX4's own timesync runs at 10 Hz; once a
second is enough for a record and costs the link nothing)."""

WINDOW = 10
"""Round trips the minimum is taken over."""


class RoundTrip:
    """One vehicle's TIMESYNC exchanges: when to ask, what came back."""

    def __init__(self, period_s: float = PERIOD_S) -> None:
        self.period_s = period_s
        self._next = 0.0
        self._pending: set[int] = set()
        self._recent: deque[float] = deque(maxlen=WINDOW)
        self.histogram = Histogram()
        """Every round trip, s."""

    def request(self, now: float) -> int | None:
        """ts1 (ns) of a request to send at station time ``now``, or None when none is due."""
        if now < self._next:
            return None
        self._next = now + self.period_s
        ts1 = round(now * 1e9)
        self._pending.add(ts1)
        if len(self._pending) > 4 * WINDOW:  # answers lost on the way: forget the oldest
            self._pending.discard(min(self._pending))
        return ts1

    def answer(self, ts1: int, now: float) -> float | None:
        """An answer echoing ``ts1`` arrived at ``now``: its round trip, s (None: not one of
        ours, or a duplicate)."""
        if ts1 not in self._pending:
            return None
        self._pending.discard(ts1)
        rtt = now - ts1 * 1e-9
        self._recent.append(rtt)
        self.histogram.add(rtt)
        return rtt

    @property
    def minimum(self) -> float | None:
        """The fastest of the last `WINDOW` round trips, s."""
        return min(self._recent) if self._recent else None

    @property
    def median(self) -> float | None:
        """The median of the last `WINDOW` round trips, s (the typical exchange)."""
        if not self._recent:
            return None
        ordered = sorted(self._recent)
        n = len(ordered)
        return (ordered[(n - 1) // 2] + ordered[n // 2]) / 2.0

    def summary_ms(self) -> dict[str, float | int | None]:
        """p50 / p99 / max / count of the round trips, ms, and the windowed minimum."""
        out = self.histogram.summary_ms()
        low = self.minimum
        out["min"] = None if low is None else round(1e3 * low, 3)
        return out
