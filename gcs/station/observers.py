"""Tick observers: what looks at every tick the station computed, and never changes it.

The station calls each observer once per formation tick, after the control pass (in real
time before the setpoints are sent; in lockstep once they and the next grant are out, while
the vehicles step), with a `Tick`: the mission time (s), the tick's `SampleTable` (ENU m, m/s, rad,
m/s^2; thrust 0..1), its timing (lateness, telemetry age, compute; ms; None in lockstep) and
the deadline counters so far. Three come with the ground station: the run's record
(`RecordingObserver`: log.csv, with the simulators' truth where recorded), the live page's
latest tick (`LiveObserver`) and the progress display (`ProgressObserver`). An observer may
end the flight by raising `StationStop` (the record could not be written: ``record_failed``);
the observers after it then do not see that tick. The record's statistics of the row (the
summary's errors and expectations) wait until the tick's setpoints are out
(`TickObservers.after_send`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gcs.estimation.placement import GeodeticPoint
from gcs.estimation.truth import truth_enu
from gcs.link.network import Network
from gcs.record.recorder import AgentSample, RunRecorder
from gcs.record.samples import SampleTable
from gcs.station.config import Progress

__all__ = ["LiveObserver", "ProgressObserver", "RecordingObserver", "Tick", "TickObserver",
           "TickObservers"]


@dataclass(frozen=True)
class Tick:
    """What one formation tick computed."""

    t: float
    """Mission time, s (the leader's sample)."""
    samples: SampleTable
    """Every agent flown, rows in the order flown."""
    timing: tuple[float, float, float] | None
    """(lateness, oldest telemetry age, compute time), ms; None in lockstep."""
    flight_start: float
    """Station monotonic s at which the formation flight began."""
    late_ticks: int
    missed_ticks: int
    """So far."""
    telemetry_age: float
    """Oldest sample of this tick, vehicle s (0 in lockstep)."""
    max_telemetry_age: float
    """The mission's bound, vehicle s."""


class TickObserver(Protocol):
    """Called once per tick with what it computed."""

    def on_tick(self, tick: Tick) -> None: ...


class RecordingObserver:
    """The tick as a row of the run's log.csv; with the recorder's ``truth`` on, each
    vehicle's true state from its simulator (SIM_STATE or HIL_STATE_QUATERNION, in the mission
    ENU frame of ``origin``; none for a lost vehicle)."""

    def __init__(self, recorder: RunRecorder, net: Network, origin: GeodeticPoint) -> None:
        self.recorder = recorder
        self.net = net
        self.origin = origin

    def on_tick(self, tick: Tick) -> None:
        recorder = self.recorder
        truth = None
        if recorder.truth:
            links = self.net.links
            latest = {s: links[s].latest if s in links else {}
                      for s in recorder.agents}  # a lost vehicle: none
            truth = np.array([truth_enu(latest[s].get("SIM_STATE")
                                        or latest[s].get("HIL_STATE_QUATERNION"), self.origin)
                              for s in recorder.agents])
        recorder.log(tick.t, tick.samples, tick.timing, truth)

    def after_send(self) -> None:
        """The row's statistics, once the tick's setpoints are out (`RunRecorder.account`)."""
        self.recorder.account()


class Publisher(Protocol):
    """The live page's end (`gcs.view.live.LivePublisher`)."""

    def publish(self, t: float, samples: Mapping[int, AgentSample],
                timing: tuple[float, float, float] | None = None, late: int = 0,
                missed: int = 0) -> None: ...


class LiveObserver:
    """The tick as the live page's latest snapshot (a reference, overwritten each tick)."""

    def __init__(self, publisher: Publisher) -> None:
        self.publisher = publisher

    def on_tick(self, tick: Tick) -> None:
        self.publisher.publish(tick.t, tick.samples, tick.timing, tick.late_ticks,
                               tick.missed_ticks)


class ProgressObserver:
    """The tick as a `Progress` line: mission and wall time, the largest error |e_i| (m)."""

    def __init__(self, show: Callable[[Progress], None]) -> None:
        self.show = show

    def on_tick(self, tick: Tick) -> None:
        worst = max(float(np.linalg.norm(s.error)) for s in tick.samples.values())
        self.show(Progress(tick.t, time.monotonic() - tick.flight_start, worst, "fly",
                           tick.late_ticks, tick.missed_ticks, tick.telemetry_age,
                           tick.max_telemetry_age))


class TickObservers:
    """The station's observers, in the order they see each tick: the record, the live page
    (``live``, which may be set once the station is built), the progress display, then the
    ``more`` given."""

    def __init__(self, recording: RecordingObserver | None, progress: ProgressObserver | None,
                 more: Sequence[TickObserver] = ()) -> None:
        self._recording, self._progress, self._more = recording, progress, list(more)
        self._live: Publisher | None = None
        self._all: list[TickObserver] = []
        self.live = None

    @property
    def live(self) -> Publisher | None:
        return self._live

    @live.setter
    def live(self, publisher: Publisher | None) -> None:
        self._live = publisher
        live = None if publisher is None else LiveObserver(publisher)
        self._all = [o for o in (self._recording, live, self._progress) if o is not None]
        self._all += self._more

    def on_tick(self, tick: Tick) -> None:
        for observer in self._all:
            observer.on_tick(tick)

    def after_send(self) -> None:
        """The work a tick's record leaves until its setpoints are out: in lockstep it runs
        while the vehicles step."""
        if self._recording is not None:
            self._recording.after_send()
