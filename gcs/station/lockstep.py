"""The lockstep clock: the station is the clock master of vehicle_sim.

After computing the setpoints for time T (vehicle ms since boot) the station grants every
vehicle T + dt with SYSTEM_TIME(time_unix_usec, time_boot_ms) and waits for each vehicle's
SYSTEM_TIME acknowledgement, which follows that vehicle's telemetry at T + dt: no vehicle time
passes while the station computes. ``time_unix_usec`` counts from a fixed epoch
(`LOCKSTEP_EPOCH_US`) so that runs repeat byte for byte.

A grant not acknowledged in time: before the flight (or after it) the run stops
(``vehicle_lost``, naming the silent vehicles) after ``lockstep_timeout`` wall s; during the
flight the silent vehicles are lost after ``vehicle_timeout`` wall s and the rest fly on
(`gcs.station.guard`).

`wait_telemetry` waits, on either clock, until every vehicle has sent position and attitude.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from gcs.link.network import LinkError, Network
from gcs.station.config import StationStop
from mavwire.spin import Spinner

__all__ = ["LOCKSTEP_EPOCH_US", "LockstepClock", "wait_telemetry"]

LOCKSTEP_EPOCH_US = 1_767_225_600_000_000  # 2026-01-01T00:00:00Z, fixed so runs repeat


class LockstepClock:
    """Grants and their acknowledgements (module docstring)."""

    def __init__(self, net: Network, period_ms: int, lockstep_timeout: float,
                 vehicle_timeout: float, in_flight: Callable[[], bool],
                 lose: Callable[[dict[int, float]], None]) -> None:
        """period_ms: one tick, vehicle ms; the timeouts in wall s; in_flight: whether the
        formation flies (a silent vehicle is then lost, not the run); lose: sysid -> wall s
        waited, the vehicles lost."""
        self.net = net
        self.period_ms = period_ms
        self.lockstep_timeout = lockstep_timeout
        self.vehicle_timeout = vehicle_timeout
        self.in_flight = in_flight
        self.lose = lose
        self.granted_ms = 0
        """The latest grant, vehicle ms since boot."""
        # the vehicles answer a small fleet's grant within a few hundred us: the network's
        # waits spin before they block (mavwire.spin)
        net.spinner = Spinner()

    def grant(self, t_ms: int, setpoints: Mapping[int, Sequence[Any]] | None = None) -> None:
        """Let every vehicle run to ``t_ms`` and wait for all acknowledgements; each vehicle's
        SET_ATTITUDE_TARGET in ``setpoints`` (sysid -> field values) goes in the grant's
        datagram, before it."""
        self.send(t_ms, setpoints)
        self.wait(t_ms)

    def send(self, t_ms: int, setpoints: Mapping[int, Sequence[Any]] | None = None) -> None:
        """The grants of `grant`, not waited for."""
        self.granted_ms = t_ms
        riders = setpoints or {}
        for sysid, link in self.net.links.items():
            link.latest.pop("SYSTEM_TIME", None)
            link.send_system_time(LOCKSTEP_EPOCH_US + 1000 * t_ms, t_ms, riders.get(sysid))

    def wait(self, t_ms: int) -> None:
        """Wait for every vehicle's acknowledgement of the grant of ``t_ms``."""

        def acked() -> bool:
            for link in self.net.links.values():
                msg = link.latest.get("SYSTEM_TIME")
                if msg is None or msg.time_boot_ms < t_ms:
                    return False
            return True

        flying = self.in_flight()
        timeout = self.vehicle_timeout if flying else self.lockstep_timeout
        if not self.net.wait_for(acked, timeout, poll_interval=0.0005):
            silent = [s for s, link in self.net.links.items()
                      if link.latest.get("SYSTEM_TIME") is None
                      or link.latest["SYSTEM_TIME"].time_boot_ms < t_ms]
            if flying:  # the rest fly on (gcs.station.guard)
                self.lose({s: timeout for s in silent})
                return
            late = [f"vehicle {s} at {self.net.links[s].url}" for s in silent]
            raise StationStop("vehicle_lost", f"no lockstep acknowledgement from {', '.join(late)}")

    def grant_more(self, ms: int | None = None) -> None:
        """``ms`` more vehicle ms for every vehicle (None: one period)."""
        self.grant(self.granted_ms + (self.period_ms if ms is None else ms))

    def next_grant(self) -> int:
        """The grant one period on, vehicle ms."""
        return self.granted_ms + self.period_ms


def wait_telemetry(net: Network, t_ms: int, timeout: float = 3.0) -> None:
    """Wait up to ``timeout`` wall s until every vehicle has sent position and attitude, its
    position stamped at ``t_ms`` vehicle ms or later."""

    def fresh() -> bool:
        for link in net.links.values():
            lp, att = link.latest.get("LOCAL_POSITION_NED"), link.latest.get("ATTITUDE")
            if lp is None or att is None or lp.time_boot_ms < t_ms:
                return False
        return True

    if not net.wait_for(fresh, timeout):
        raise LinkError("no LOCAL_POSITION_NED/ATTITUDE telemetry from every vehicle")
