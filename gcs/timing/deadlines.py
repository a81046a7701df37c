"""The station's own clock in real time, and what it measures about its deadlines.

- `TickSchedule`: tick k is due at ``start + k * period`` on the monotonic clock (absolute
  deadlines, so lateness never accumulates into drift); a tick that starts a whole period or
  more after its deadline makes the deadlines it overran *missed* (they are skipped, never
  run late in a burst).
- `VehicleClock`: relates one vehicle's time_boot_ms to the station's monotonic clock from
  the arrivals of its samples, and gives the *telemetry age* of a sample.
- `Histogram`: a streaming log-binned histogram (bounded memory) for p50/p99/max.
- `DeadlineMonitor`: the per-tick measurements (tick lateness, telemetry age, compute and
  send time), their summary for summary.json, and the safety judgement (telemetry older
  than the bound for longer than the grace period; a sustained fraction of missed ticks).

Times are seconds. Vehicle time runs ``speed`` times faster than the station's clock.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

LATE_FRACTION = 0.25
"""A tick is late when it starts more than this fraction of a period after its deadline
(scheduler wake-up jitter of a fraction of a millisecond is not lateness)."""

DRIFT_WINDOW_S = 2.0
"""Station seconds over which a vehicle's fastest sample fixes its clock offset."""

MISSED_WINDOW_S = 2.0
"""Station seconds over which the fraction of missed ticks is judged ("sustained")."""


class Histogram:
    """Streaming histogram of non-negative values on log-spaced bins (relative resolution
    ``ratio - 1``, 2 %), with exact count and maximum; memory is fixed (about 1000 bins)."""

    def __init__(self, low: float = 1e-5, high: float = 100.0, ratio: float = 1.02) -> None:
        self.low, self.ratio = low, ratio
        self._log_ratio = math.log(ratio)
        self.bins = [0] * (int(math.log(high / low) / self._log_ratio) + 2)
        self.count = 0
        self.max = 0.0

    def add(self, value: float) -> None:
        """Count one value (values below ``low``, negative ones too, land in bin 0)."""
        self.count += 1
        if value > self.max:
            self.max = value
        if value <= self.low:
            k = 0
        else:
            k = min(len(self.bins) - 1, 1 + int(math.log(value / self.low) / self._log_ratio))
        self.bins[k] += 1

    def quantile(self, q: float) -> float:
        """The q-quantile (0..1), to the bin's resolution; 0 for values below ``low``; NaN
        when empty."""
        if self.count == 0:
            return math.nan
        rank = q * (self.count - 1)
        seen = 0
        for k, n in enumerate(self.bins):
            seen += n
            if seen > rank:
                if k == 0:
                    return 0.0
                # geometric middle of the bin, never above the exact maximum
                return min(self.max, self.low * self.ratio ** (k - 0.5))
        return self.max

    def summary_ms(self) -> dict[str, float | int | None]:
        """{"p50", "p99", "max"} in ms and the count (None where there is no value)."""
        if self.count == 0:
            return {"p50": None, "p99": None, "max": None, "count": 0}
        return {
            "p50": round(1e3 * self.quantile(0.5), 3),
            "p99": round(1e3 * self.quantile(0.99), 3),
            "max": round(1e3 * self.max, 3),
            "count": self.count,
        }


class TickSchedule:
    """Absolute deadlines at a fixed period of the station's monotonic clock."""

    def __init__(self, period: float, start: float) -> None:
        if not period > 0:
            raise ValueError(f"tick period: expected > 0 s, got {period}")
        self.period = period
        self.start = start
        self.k = 0
        """Index of the next tick."""

    def deadline(self) -> float:
        """When tick ``k`` is due, station monotonic s."""
        return self.start + self.k * self.period

    def begin(self, now: float) -> tuple[float, int]:
        """Tick ``k`` starts at ``now``: (its lateness, s; how many deadlines it overran
        and that are skipped). Moves ``k`` past the skipped deadlines: the tick run now is
        the latest one due."""
        late = now - self.deadline()
        missed = int(late // self.period) if late >= self.period else 0
        self.k += missed
        return now - self.deadline(), missed

    def end(self) -> None:
        """The tick is done: the next one is due one period after it."""
        self.k += 1


class VehicleClock:
    """One vehicle's clock seen from the station.

    The station time at which the vehicle's clock read 0 is estimated as
    ``b = min over samples (arrival - time_boot / speed)``: the sample that travelled fastest
    bounds it best (a minimum-delay filter, as NTP uses). The minimum is taken over the last
    ``DRIFT_WINDOW_S`` station seconds, not over all samples: a vehicle's clock may run off
    the station's (PX4 SITL under load ran at 0.988 of the wall clock, 1.2 %, which an
    all-time minimum would turn into an age growing by 12 ms every second); the window keeps
    that bias under rate error x window (24 ms at 1.2 %). The *telemetry age* of a sample
    is then how far the vehicle's clock has moved on since the sample was taken, in vehicle
    seconds: ``speed * (now - b) - time_boot``. It counts the time the sample waited in
    buffers and in the station plus the link latency beyond the fastest one seen; a sample
    used the moment it arrives over an uncongested link is ~0 s old.
    """

    def __init__(self, speed: float = 1.0, window: float | None = DRIFT_WINDOW_S) -> None:
        self.speed = speed
        self.window = window
        """Station s over which the fastest sample fixes the offset (None: all samples)."""
        self._window: deque[tuple[float, float]] = deque()  # (arrival, zero) candidates
        self.zero: float | None = None
        """Station monotonic s at vehicle time 0 (None before the first sample)."""

    def observe(self, vehicle_time: float, arrival: float) -> None:
        """A sample stamped ``vehicle_time`` (s) arrived at station time ``arrival`` (s)."""
        zero = arrival - vehicle_time / self.speed
        if self.window is None:
            if self.zero is None or zero < self.zero:
                self.zero = zero
            return
        window = self._window
        # sliding-window minimum: candidates in arrival order with increasing zero
        while window and window[-1][1] >= zero:
            window.pop()
        window.append((arrival, zero))
        while window[0][0] < arrival - self.window:
            window.popleft()
        self.zero = window[0][1]

    def age(self, vehicle_time: float, now: float) -> float:
        """Age at station time ``now`` of the sample stamped ``vehicle_time``, vehicle s."""
        if self.zero is None:
            return math.inf
        return self.speed * (now - self.zero) - vehicle_time

    def station_time(self, vehicle_time: float) -> float:
        """When a sample stamped ``vehicle_time`` (s) arrives at best, station monotonic s."""
        return (self.zero or 0.0) + vehicle_time / self.speed

    def vehicle_time(self, station_time: float) -> float:
        """The vehicle's clock (s) at station monotonic time ``station_time``."""
        return self.speed * (station_time - (self.zero or 0.0))


@dataclass
class SafetyLimits:
    """When the station must stop the formation (mission ``safety:``), vehicle seconds."""

    max_telemetry_age: float
    """Telemetry of a vehicle older than this is too old to fly on, s."""
    grace: float
    """... once it has been too old for longer than this, s."""
    max_missed_fraction: float
    """The station falls behind when more than this fraction of the ticks of the last
    ``MISSED_WINDOW_S`` were missed."""


class DeadlineMonitor:
    """Per-tick deadline measurements of one run, their summary, and the safety verdict."""

    def __init__(self, rate_hz: float, speed: float, limits: SafetyLimits) -> None:
        self.rate_hz = rate_hz
        self.speed = speed
        self.limits = limits
        self.period = 1.0 / (rate_hz * speed)
        self.lateness = Histogram()
        self.age = Histogram()
        self.compute = Histogram()
        self.send = Histogram()
        self.ticks = 0
        self.late_ticks = 0
        self.missed_ticks = 0
        self.worst_age: dict[int, float] = {}
        self.last_age = 0.0
        """The worst telemetry age of the latest tick, vehicle s."""
        self._too_old_since: dict[int, float] = {}  # vehicle -> station time it went stale
        self._window: deque[int] = deque(maxlen=max(1, round(MISSED_WINDOW_S / self.period)))
        self._window_missed = 0

    def tick(self, lateness: float, missed: int) -> None:
        """A tick started ``lateness`` s after its deadline, overrunning ``missed`` others."""
        self.ticks += 1
        self.lateness.add(max(0.0, lateness))
        if lateness > LATE_FRACTION * self.period:
            self.late_ticks += 1
        self.missed_ticks += missed
        for flag in [1] * missed + [0]:
            if len(self._window) == self._window.maxlen:
                self._window_missed -= self._window[0]
            self._window.append(flag)
            self._window_missed += flag

    def telemetry(self, ages: dict[int, float], now: float) -> None:
        """Ages (vehicle s) of the samples this tick uses, per vehicle, at station time now."""
        worst = 0.0
        for sysid, age in ages.items():
            worst = max(worst, age)
            if age > self.worst_age.get(sysid, -math.inf):
                self.worst_age[sysid] = age
            if age > self.limits.max_telemetry_age:
                self._too_old_since.setdefault(sysid, now)
            else:
                self._too_old_since.pop(sysid, None)
        self.last_age = worst
        self.age.add(worst)

    def forget(self, sysid: int) -> None:
        """Stop judging one vehicle's telemetry (it dropped out, `gcs.safety.rejoin`): its too-old
        time is dropped, and the next sample it brings is judged afresh."""
        self._too_old_since.pop(sysid, None)

    def verdict(self, now: float, ages: dict[int, float]) -> str | None:
        """None while the deadlines hold, else the one-line reason to stop."""
        grace_s = self.limits.grace / self.speed
        stale = sorted(s for s, t in self._too_old_since.items()
                       if s in ages and now - t > grace_s)
        if stale:
            parts = ", ".join(f"vehicle {s} {1e3 * ages[s]:.0f} ms" for s in stale)
            return (f"telemetry too old: {parts} (bound {1e3 * self.limits.max_telemetry_age:.0f}"
                    f" ms for more than {self.limits.grace:g} s)")
        full = len(self._window) == self._window.maxlen
        if full and self._window_missed > self.limits.max_missed_fraction * len(self._window):
            rate = self.rate_hz * (1.0 - self._window_missed / len(self._window))
            return (f"station falls behind: {self._window_missed} of the last "
                    f"{len(self._window)} ticks missed ({rate:.1f} of {self.rate_hz:g} ticks/s)")
        return None

    def summary(self) -> dict[str, object]:
        """The ``timing`` block of summary.json (ms; definitions in the module docstring)."""
        return {
            "rate_hz": self.rate_hz,
            "ticks": self.ticks,
            "late_ticks": self.late_ticks,
            "missed_ticks": self.missed_ticks,
            "late_threshold_ms": round(1e3 * LATE_FRACTION * self.period, 3),
            "tick_lateness_ms": self.lateness.summary_ms(),
            "telemetry_age_ms": self.age.summary_ms(),
            "compute_ms": self.compute.summary_ms(),
            "send_ms": self.send.summary_ms(),
            "max_telemetry_age_ms_per_vehicle": {
                str(s): round(1e3 * a, 3) for s, a in sorted(self.worst_age.items())
            },
            "max_telemetry_age_s": self.limits.max_telemetry_age,
            "telemetry_grace_s": self.limits.grace,
        }



ALIGN_MARGIN_S = 0.002
"""How long after a sample's fastest possible arrival a tick is placed, station s (above the
arrival jitter of a real-time-priority loop, p99 about 2 ms on a loaded 2-core machine)."""


def aligned_start(sample_arrival: float, period: float, now: float,
                  margin: float = ALIGN_MARGIN_S) -> float:
    """The start of a tick schedule whose ticks fall ``margin`` s after the sample stream's
    arrivals (``sample_arrival``: when one sample of the stream arrives at best, station s),
    placed so that tick 1 is the first such instant after ``now`` (tick 0 is run at once).

    The phase matters as much as the rate: a 50 Hz station beside a 50 Hz stream otherwise
    flies on samples of a fixed but arbitrary age between 0 and 20 ms, a delay in the loop
    that lockstep does not have. Telemetry at another rate (PX4: 30 Hz) cannot be aligned
    with every tick; its samples are then simply used at whatever age they have."""
    base = sample_arrival + margin
    n = math.ceil((now - base) / period)
    return base + (n - 1) * period
