"""Mission time: the flight's clock, in s, zero at the instant the formation starts to fly.

Every vehicle stamps its telemetry with its own clock (time_boot_ms, vehicle s). Its ``t0``
is what that clock read at mission time 0: in lockstep the stamp of its first sample after
the arming (every vehicle is at the same granted instant); in real time its clock's reading
at the station's start instant, from its sample arrivals (`gcs.timing.deadlines.VehicleClock`).
A sample's mission time is its stamp minus its vehicle's t0; a vehicle without t0 yet (before
the flight) is at 0. ``now`` is the mission time of the latest tick: the time of the record's
events and of every loss or failsafe recorded.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from gcs.estimation.fleet_placement import FleetMeasurement
from gcs.estimation.placement import Measurement
from gcs.timing.deadlines import VehicleClock

__all__ = ["MissionTime"]


class MissionTime:
    """Every vehicle's t0 and the latest tick's mission time (module docstring)."""

    def __init__(self) -> None:
        self.t0: dict[int, float] = {}
        """sysid -> vehicle s at mission time 0."""
        self.now = 0.0
        """Mission time of the latest tick, s."""

    def of(self, sysid: int, m: Measurement) -> float:
        """Mission time of ``sysid``'s sample ``m``, s (its own stamp before the flight)."""
        return m.time - self.t0.get(sysid, m.time)

    def rows(self, fm: FleetMeasurement) -> np.ndarray:
        """(N,) mission time of every row's sample, s (0 for a vehicle without t0 yet)."""
        t0 = np.array([self.t0.get(s, math.nan) for s in fm.agents])
        return np.where(np.isnan(t0), 0.0, fm.time - t0)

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
