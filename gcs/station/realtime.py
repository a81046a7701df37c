"""The station's deadlines in real time, and the run's timing record (both clocks).

In ``realtime`` the station ticks on its own clock (`gcs.timing.deadlines.TickSchedule`:
absolute deadlines at the mission rate divided by the vehicle speed-up) and never waits for a
sample: until each deadline it only handles traffic (`pump_until`), and each tick flies on
each vehicle's freshest sample. Every tick the age of every sample in use (vehicle s) is
judged (`judge_telemetry`, `gcs.timing.deadlines.DeadlineMonitor`): telemetry older than the
mission's bound for longer than its grace period, or a sustained fraction of missed ticks,
stops the formation (status ``degraded``). A vehicle whose link the rejoin policy holds
(`gcs.safety.rejoin`) and one silent past the bound (a loss to wait for,
`gcs.station.guard`) are left out of that verdict. Once a second each vehicle is asked for a
TIMESYNC round trip (`request_round_trips`, `gcs.timing.timesync`), which the record reports
and the prediction uses.

`timing_summary` is summary.json's ``timing`` block.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

from gcs.estimation.prediction import FleetPrediction
from gcs.link.network import Network
from gcs.safety.rejoin import Rejoins
from gcs.station.config import StationStop
from gcs.station.intake import Intake
from gcs.timing.deadlines import DeadlineMonitor
from gcs.timing.timesync import RoundTrip

__all__ = ["judge_telemetry", "pump_until", "request_round_trips", "timing_summary"]

REALTIME_ONLY = ("tick_lateness_ms", "telemetry_age_ms",
                          "max_telemetry_age_ms_per_vehicle", "late_ticks", "missed_ticks",
                          "late_threshold_ms")
"""Timing keys with no meaning in lockstep (no vehicle time passes while the station works)."""


def pump_until(net: Network, deadline: float) -> None:
    """Handle traffic until ``deadline`` (station monotonic s), then read what is pending at
    it. Never waits for a sample."""
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            break
        net.poll(remaining)
    net.poll(0.0)


def request_round_trips(net: Network, round_trips: Mapping[int, RoundTrip], now: float
                        ) -> None:
    """A TIMESYNC request to each vehicle still flown once its period has passed, at station
    monotonic ``now`` s."""
    for sysid, rt in round_trips.items():
        link = net.links.get(sysid)  # a lost vehicle's link is gone
        ts1 = rt.request(now) if link is not None else None
        if link is not None and ts1 is not None:
            link.mav.timesync_send(0, ts1)


def judge_telemetry(now: float, intake: Intake, rejoins: Rejoins, monitor: DeadlineMonitor,
                    hold: Callable[[int], None]) -> None:
    """The age of every vehicle's sample in use at station monotonic ``now``; StationStop
    when the deadlines fail. ``hold`` asks a vehicle whose link dropped out to hold."""
    # the rejoin policy sees every vehicle: it declares a silent one out before the guard
    ages = rejoins.judge(intake.ages(now), now, hold)
    # a silent vehicle is a loss to wait for (gcs.station.guard), not a late station
    silent = intake.silent_beyond(now, monitor.limits.max_telemetry_age)
    ages = {s: a for s, a in ages.items() if s not in silent}
    for sysid in rejoins.state:
        monitor.forget(sysid)
    monitor.telemetry(ages, now)
    reason = monitor.verdict(now, ages)
    if reason is not None:
        raise StationStop("degraded", reason)


def timing_summary(clock: str, monitor: DeadlineMonitor, intake: Intake, rejoins: Rejoins,
                   prediction: FleetPrediction | None) -> dict[str, object]:
    """The run's deadline measurements for summary.json (``clock``: lockstep | realtime)."""
    out: dict[str, object] = {"clock": clock, **monitor.summary()}
    out["out_of_order_samples"] = intake.out_of_order
    out["link_outages"] = rejoins.outages
    if clock != "lockstep":
        out["round_trip_ms"] = {str(s): rt.summary_ms() for s, rt in intake.round_trips.items()}
        out["prediction"] = {"on": False} if prediction is None else prediction.summary()
    if clock == "lockstep":
        for key in REALTIME_ONLY:
            out.pop(key, None)
        out["ticks"] = monitor.compute.count + 1
    return out
