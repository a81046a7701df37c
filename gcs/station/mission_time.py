"""Mission time: the flight's clock, in s, zero at the instant the formation starts to fly.

Every vehicle stamps its telemetry with its own clock (time_boot_ms, vehicle s). Its ``t0``
is what that clock read at mission time 0: in lockstep the stamp of its first sample after
the arming (every vehicle is at the same granted instant); in real time its clock's reading
at the station's start instant, from its sample arrivals (`gcs.timing.deadlines.VehicleClock`).
A sample's mission time is its stamp minus its vehicle's t0; a vehicle without t0 yet (before
the flight) is at 0.

In real time t0 is read again on every tick from the clock's newest offset, not kept from
the start. A simulated autopilot's clock is its simulator's: PX4 SITL's stops while a busy
machine holds its process and runs at 0.988 of the wall clock under load. A t0 kept from
the start would put that vehicle's samples behind the others' by every pause (0.3 s each)
and by 12 ms for every second flown, and law (23), which moves a follower's neighbours to
its own sample time, would carry them over that gap with their measured acceleration and
jerk: a follower whose PX4 was held six times for 0.3 s flew 24 m off its slot. With t0
read again, a sample's mission time is the station time at which its vehicle was in that
state (its fastest possible arrival), less the start: a vehicle's clock that stopped and
went on is placed where it is once the samples from before the stop have left the clock's
window (`DRIFT_WINDOW_S`, 2 s). ``t0`` keeps the readings at the start; ``clock_steps`` is
what has moved since, for the record.

``now`` is the mission time of the latest tick: the time of the record's events and of every
loss or failsafe recorded. In real time it never goes back (`advance`), though a sample's own
mission time may, by a few ms, when a faster sample moves its clock's offset.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from gcs.estimation.fleet_placement import FleetMeasurement
from gcs.estimation.placement import Measurement
from gcs.timing.deadlines import VehicleClock

__all__ = ["STEP_REPORT_S", "MissionTime"]

STEP_REPORT_S = 0.1
"""Vehicle s a vehicle's clock moves against the station's before the record says so."""


class MissionTime:
    """Every vehicle's t0 and the latest tick's mission time (module docstring)."""

    def __init__(self) -> None:
        self.t0: dict[int, float] = {}
        """sysid -> vehicle s at mission time 0 (real time: as read at the start)."""
        self.now = 0.0
        """Mission time of the latest tick, s."""
        self._clocks: Mapping[int, VehicleClock] | None = None  # real time: t0 read again
        self._start = 0.0
        self._said: dict[int, float] = {}  # sysid -> the clock step last reported, s

    def of(self, sysid: int, m: Measurement) -> float:
        """Mission time of ``sysid``'s sample ``m``, s (its own stamp before the flight)."""
        t0 = self._t0(sysid)
        return 0.0 if math.isnan(t0) else m.time - t0

    def rows(self, fm: FleetMeasurement) -> np.ndarray:
        """(N,) mission time of every row's sample, s (0 for a vehicle without t0 yet)."""
        t0 = np.array([self._t0(s) for s in fm.agents])
        return np.where(np.isnan(t0), 0.0, fm.time - t0)

    def advance(self, t: float) -> None:
        """``now`` to ``t``, the latest tick's mission time, s; in real time never back: a
        faster sample than any in the clock's window moves t0 up by what it gained (a few ms;
        up to tens on a loaded PX4), which would put a tick before the one it follows."""
        self.now = t if self._clocks is None else max(self.now, t)

    def clock_steps(self) -> dict[int, float]:
        """Real time: sysid -> how far its t0 has moved since the start, vehicle s (positive:
        its clock fell behind the station's)."""
        if self._clocks is None:
            return {}
        return {s: t0 - self._t0(s) for s, t0 in self.t0.items()}

    def step_lines(self) -> list[str]:
        """One line for each vehicle whose clock has moved `STEP_REPORT_S` or more against
        the station's since its last line (the first: since the start), for the record."""
        lines: list[str] = []
        if self._clocks is None:  # lockstep: one granted clock
            return lines
        for sysid, step in self.clock_steps().items():
            said = self._said.get(sysid, 0.0)
            if abs(step - said) >= STEP_REPORT_S:
                self._said[sysid] = step
                way = "behind" if step > 0.0 else "ahead of"
                lines.append(f"vehicle {sysid}: its clock is {abs(step):.2f} s {way} the "
                             "station's since the start (a simulator held or slow): mission "
                             "time follows it")
        return lines

    def _t0(self, sysid: int) -> float:
        """``sysid``'s t0 now, vehicle s (NaN: none yet): in real time its clock's reading
        at the start from the clock's newest offset (module docstring)."""
        t0 = self.t0.get(sysid)
        if t0 is None:
            return math.nan
        clock = None if self._clocks is None else self._clocks.get(sysid)
        return t0 if clock is None else clock.vehicle_time(self._start)

    def start_lockstep(self, meas: Mapping[int, Measurement]) -> None:
        """Lockstep: mission time 0 is the instant of these samples (one granted instant)."""
        for sysid, m in meas.items():
            self.t0[sysid] = m.time

    def start_realtime(self, sysids: Iterable[int], clocks: Mapping[int, VehicleClock],
                       start: float) -> None:
        """Real time: mission time 0 is station monotonic ``start`` s; each vehicle's t0 is
        its clock's reading at that instant."""
        for sysid in sysids:
            self.t0[sysid] = clocks[sysid].vehicle_time(start)
        self._clocks, self._start = clocks, start
