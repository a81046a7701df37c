"""Telemetry intake: every frame from the vehicles, and which sample of each the station flies on.

Every valid frame is proof of life (``last_frame``, station monotonic s; the loss guard's
silence, `gcs.station.guard`). The telemetry flown on (`STAMP_FIELDS`) is each vehicle's
freshest by its own timestamp: a sample not newer than the one held (reordered or repeated by
the link) is dropped and counted (``out_of_order``), and the link's latest is set back to the
one held, so it is never used nor differentiated. Position arrivals relate each vehicle's
clock to the station's (`gcs.timing.deadlines.VehicleClock`); TIMESYNC answers close a round
trip (`gcs.timing.timesync.RoundTrip`); STATUSTEXT (mode changes, failsafes) goes into the
record's events.

Per tick, the intake also says how old each sample in use is (vehicle s, `ages`) and how far
apart, in vehicle s, the position sample flown on now is from the one flown on before
(`spacing`: whole milliseconds divided once, so lockstep's spacing is exactly the period).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.network import Network
from gcs.timing.deadlines import VehicleClock
from gcs.timing.timesync import RoundTrip

__all__ = ["STAMP_FIELDS", "Intake"]

STAMP_FIELDS = {"LOCAL_POSITION_NED": "time_boot_ms", "ATTITUDE": "time_boot_ms",
                "HIGHRES_IMU": "time_usec"}
"""Telemetry the station flies on, and the field with the vehicle time it is about."""


class Intake:
    """The station's end of every vehicle's downlink (module docstring). Installs itself as
    the network's message handler."""

    def __init__(self, net: Network, speed: float, clock_window: float | None,
                 event: Callable[[str], None]) -> None:
        """speed: vehicle s per wall s; clock_window: station s over which a vehicle's fastest
        sample fixes its clock offset (the autopilot's); event: one line into the record."""
        self.net = net
        self.speed = speed
        self.event = event
        self.clocks = {sysid: VehicleClock(speed, clock_window) for sysid in net.links}
        self.round_trips = {sysid: RoundTrip() for sysid in net.links}
        self.last_frame: dict[int, float] = {}
        """sysid -> station monotonic s of its latest valid frame."""
        self.out_of_order = 0
        """Samples not newer than the freshest one held (dropped)."""
        self._freshest: dict[int, dict[str, mavlink.MAVLink_message]] = {
            sysid: {} for sysid in net.links}
        self._used_ms: dict[int, int] = {}  # time_boot_ms of the position last flown on
        net.on_messages = self.on_messages

    def on_messages(self, sysid: int, msgs: list[mavlink.MAVLink_message]) -> None:
        """The valid frames of one poll from ``sysid``, in order (module docstring)."""
        now = time.monotonic()
        self.last_frame[sysid] = now
        freshest = self._freshest[sysid]
        for msg in msgs:
            kind = msg.get_type()
            stamp_field = STAMP_FIELDS.get(kind)
            if stamp_field is not None:
                held = freshest.get(kind)
                if held is not None and getattr(msg, stamp_field) <= getattr(held, stamp_field):
                    self.out_of_order += held is not msg
                    self.net.links[sysid].latest[kind] = held
                    continue
                freshest[kind] = msg
                if kind == "LOCAL_POSITION_NED":
                    self.clocks[sysid].observe(msg.time_boot_ms * 1e-3, now)
            elif kind == "STATUSTEXT":
                self.event(f"vehicle {sysid}: {msg.text}")
            elif kind == "TIMESYNC" and msg.tc1 != 0:
                self.round_trips[sysid].answer(msg.ts1, now)

    # -- silence ----------------------------------------------------------------------------

    def silence(self, now: float) -> dict[int, float]:
        """Vehicle s since the last valid frame, per vehicle still flown, at station ``now``."""
        return {s: self.speed * (now - self.last_frame.get(s, now)) for s in self.net.links}

    def silent_beyond(self, now: float, bound: float) -> set[int]:
        """Vehicles silent for longer than ``bound`` vehicle s."""
        return {s for s, quiet in self.silence(now).items() if quiet > bound}

    # -- the samples in use -----------------------------------------------------------------

    def position_ms(self, sysid: int) -> int:
        """time_boot_ms of ``sysid``'s latest position sample (-1: none yet)."""
        lp = self.net.links[sysid].latest.get("LOCAL_POSITION_NED")
        return -1 if lp is None else int(lp.time_boot_ms)

    def ages(self, now: float) -> dict[int, float]:
        """Vehicle s between every vehicle's position sample in use and station ``now`` (inf
        without one)."""
        ages = {}
        for sysid in self.net.links:
            ms = self.position_ms(sysid)
            ages[sysid] = self.clocks[sysid].age(ms * 1e-3, now) if ms >= 0 else math.inf
        return ages

    def start_spacing(self) -> None:
        """The samples in use now are the ones `spacing` measures from."""
        self._used_ms = {s: self.position_ms(s) for s in self.net.links}

    def used_s(self, sysid: int) -> float:
        """Vehicle s of the position sample ``sysid`` was last flown on."""
        return self._used_ms[sysid] * 1e-3

    def spacing(self) -> dict[int, float]:
        """Per vehicle, vehicle s between the position sample flown on now and the previous
        one (0 when it is the same sample: nothing new to differentiate)."""
        out = {}
        for sysid in self.net.links:
            ms = self.position_ms(sysid)
            last = self._used_ms.get(sysid, ms)
            out[sysid] = max(0, ms - last) / 1000.0 if last >= 0 else 0.0
            self._used_ms[sysid] = ms
        return out
