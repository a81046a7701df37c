"""The ground station loop: the paper's outer position loop for every agent, over MAVLink.

Sequence: connect -> discover -> read hover thrust and origins -> stream setpoints ->
OFFBOARD/GUIDED -> arm -> fly for the duration -> end action (land or hold) -> disarm.

Each tick (default 50 Hz) computes, in `FormationGraph.order()` (leader first), the auxiliary
acceleration r_i of every agent from its own state and its graph neighbours' states only,
maps it to attitude + thrust (eq. 6 or the exact thrust vector) and sends SET_ATTITUDE_TARGET.
The reference is evaluated at the telemetry's own timestamp, so link latency does not shift it.

`Station` keeps only the sequence; each concern is its own module of `gcs.station`:
`intake` (frames in, the freshest sample of each vehicle), `lockstep` (the clock master's
grants and their acknowledgements), `realtime` (real time: ticks on the station's clock,
the telemetry-age verdict, round trips), `bringup` (connect, engage, arm), `control_pass`
(measurement -> laws -> mapping -> setpoints, no sockets), `setpoints` (sending), `watch`
(mode and arming), `guard` (losses, keep-out), `observers` (the record, the live page and
the progress display see every tick), `settling` (the record after a stop), `ending` (end
and safe actions), `mission_time`.

Clock: in ``lockstep`` the station grants T + dt after computing for T and waits for every
acknowledgement; in ``realtime`` it ticks at absolute deadlines and never waits for a sample.
After a loss the station flies the repaired graph (`Station.refly`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from gcs.autopilots.profiles import AutopilotProfile
from gcs.control.formation import FormationGraph
from gcs.control.kinds import build_law, law_kind_of
from gcs.control.protocols import FormationLaw
from gcs.estimation.fleet_placement import FleetMeasurement
from gcs.estimation.placement import Measurement
from gcs.link.network import Network
from gcs.record.recorder import AgentSample, RunRecorder
from gcs.record.samples import SampleTable
from gcs.safety.rejoin import Rejoins
from gcs.station.bringup import connect, engage_and_arm
from gcs.station.config import Law, Progress, StationConfig, StationStop
from gcs.station.control_pass import ControlPass
from gcs.station.ending import end_action, safe_action
from gcs.station.guard import StationGuard
from gcs.station.intake import Intake
from gcs.station.lockstep import LockstepClock
from gcs.station.mission_time import MissionTime
from gcs.station.observers import (
    ProgressObserver,
    Publisher,
    RecordingObserver,
    Tick,
    TickObserver,
    TickObservers,
)
from gcs.station.realtime import judge_telemetry, pump_until, request_round_trips, timing_summary
from gcs.station.setpoints import send_setpoints, setpoint_fields
from gcs.station.settling import record_until_still
from gcs.station.vehicles import VehicleSetup
from gcs.station.watch import ModeWatch
from gcs.timing.deadlines import DeadlineMonitor, TickSchedule, aligned_start
from mavwire.scheduling import ordinary_priority, raise_priority, resume_collector

__all__ = ["Station"]


class Station:
    """Flies one formation mission with one MAVLink link per agent."""

    def __init__(
        self,
        config: StationConfig,
        graph: FormationGraph,
        laws: dict[int, Law],
        network: Network,
        profile: AutopilotProfile,
        recorder: RunRecorder | None = None,
        progress: Callable[[Progress], None] | None = None,
        observers: Sequence[TickObserver] = (),
    ) -> None:
        """recorder and progress are tick observers (`gcs.station.observers`), as is ``live``
        once set; ``observers`` come after them."""
        self.cfg = config
        self.net = network
        self.profile = profile
        self.recorder = recorder
        self.dt = 1.0 / config.rate_hz
        self.dt_ms = round(1000.0 * self.dt)
        if abs(self.dt_ms - 1000.0 * self.dt) > 1e-9:
            raise ValueError(f"rate_hz {config.rate_hz:g}: the period must be whole milliseconds")
        self.time = MissionTime()
        self.setup = VehicleSetup()  # filled at bring-up
        self.monitor = DeadlineMonitor(config.rate_hz, config.speed, config.limits())
        self.intake = Intake(network, config.speed, profile.clock_window, self._event)
        followed = {j for law in laws.values() for j in getattr(law, "labels", {})}
        limits = config.limits()
        may_drop = config.link_loss == "rejoin"
        self.rejoins = Rejoins([s for s in network.links if may_drop and s not in followed],
                               limits.max_telemetry_age, limits.grace, config.speed,
                               self._event, self._mission_time,
                               lambda s, out_s, _why: self.guard.lose({s: out_s}))
        self.watch = ModeWatch(network, profile, config.speed, self.rejoins, self._mission_time)
        self.failsafes = self.watch.failsafes
        # the mission's law kind (gcs.control.kinds; the paper's by default), kept for the
        # graphs flown after a loss
        self.law_kind = law_kind_of(laws)
        self._fly_graph(graph, laws)
        self.control = ControlPass(config, self.fleet, self.setup, self.rejoins.handover,
                                   self.intake.clocks, self.intake.round_trips, order=self.order)
        # losses and keep-out limits, handed what they watch and change (gcs.station.guard)
        self.guard = StationGuard(config, graph, laws, network, self.monitor,
                                  self.setup.placement, self.intake.silence,
                                  self.rejoins.excused, self.refly, self._event,
                                  self._mission_time)
        self.lockstep = None if config.clock != "lockstep" else LockstepClock(
            network, self.dt_ms, config.lockstep_timeout, config.vehicle_timeout,
            lambda: self.guard.flying, self.guard.lose)
        self.on_flight: Callable[[], None] | None = None  # called at mission time 0
        self.observers = TickObservers(
            None if recorder is None else RecordingObserver(recorder, network, config.origin),
            None if progress is None else ProgressObserver(progress), observers)

    # -- what the station is made of -------------------------------------------------------

    def _fly_graph(self, graph: FormationGraph, laws: dict[int, Law]) -> None:
        """The graph flown and its fleet pass, of the mission's law kind: rows in graph
        order."""
        self.graph, self.laws, self.order = graph, laws, graph.order()
        self.fleet: FormationLaw = build_law(self.law_kind, graph, laws)

    def refly(self, graph: FormationGraph, laws: dict[int, Law]) -> None:
        """Fly ``graph`` with ``laws`` from the next tick on (after a loss): the fleet pass
        and every per-row cache rebuilt in its order, the hover estimates carried over."""
        self._fly_graph(graph, laws)
        self.control.refly(self.fleet, self.order)

    @property
    def live(self) -> Publisher | None:
        """The live page's end (`gcs.view.live.LivePublisher`): sees every tick."""
        return self.observers.live

    @live.setter
    def live(self, publisher: Publisher | None) -> None:
        self.observers.live = publisher

    @property
    def last_t(self) -> float:
        """Mission time of the latest tick, s."""
        return self.time.now

    def _mission_time(self) -> float:
        return self.time.now

    def _event(self, text: str) -> None:
        if self.recorder is not None:
            self.recorder.event(self.time.now, text)

    def timing(self) -> dict[str, object]:
        """The run's deadline measurements for summary.json."""
        return timing_summary(self.cfg.clock, self.monitor, self.intake, self.rejoins,
                              self.control.prediction)

    # -- one tick's parts -------------------------------------------------------------------

    def _latest(self) -> list[Mapping[str, Any]]:
        links = self.net.links
        return [links[s].latest for s in self.order]

    def measure(self) -> FleetMeasurement:
        """Every vehicle's latest telemetry placed in the mission ENU frame, as arrays in graph
        order (`gcs.estimation.fleet_placement.FleetMeasurement`)."""
        return self.control.measure(self._latest())

    def compute(self, meas: Mapping[int, Measurement]) -> SampleTable:
        """All agents' setpoints for one tick (`gcs.station.control_pass`)."""
        fm = self.control.in_order(meas, self._latest())
        return self.control.compute(fm, self.time.rows(fm))

    def send(self, idle: bool = False) -> None:
        """SET_ATTITUDE_TARGET to every vehicle (thrust 0 while not yet flying)."""
        send_setpoints(self.net, self.control.targets, self.control.stamp_ms,
                       self.rejoins.holding, self.profile.attitude_type_mask, idle)

    def send_and_grant(self, clock: LockstepClock) -> None:
        """Lockstep: every vehicle's SET_ATTITUDE_TARGET and the next grant, in one datagram
        per vehicle."""
        clock.send(clock.next_grant(), setpoint_fields(
            self.net, self.control.targets, self.control.stamp_ms, self.rejoins.holding,
            self.profile.attitude_type_mask))

    def _tick(self, meas: Mapping[int, Measurement], late: float, t_begin: float,
              flight_start: float) -> Tick:
        """The control pass and the keep-out check, for one tick: what its observers see."""
        fm = self.control.in_order(meas, self._latest())
        samples = self.control.compute(fm, self.time.rows(fm))
        self.guard.check_keep_out(self.order, fm.state.position, fm.state.velocity)
        self.time.advance(self.time.of(self.order[0], fm[self.order[0]]))
        for line in self.time.step_lines():
            self._event(line)
        self.guard.check_tilt(self.order, fm.roll, fm.pitch, self.time.now)
        mon = self.monitor
        timing = None if self.lockstep is not None else (
            1e3 * late, 1e3 * mon.last_age, 1e3 * (time.monotonic() - t_begin))
        return Tick(self.time.now, samples, timing, flight_start, mon.late_ticks,
                    mon.missed_ticks, mon.last_age, mon.limits.max_telemetry_age)

    def _grant_and_observe(self, clock: LockstepClock, tick: Tick, t_send: float) -> None:
        """Lockstep: the setpoints and the next grant out, then the observers (the record's
        row) while the vehicles step. The log holds the tick's frames, the telemetry received
        and the grant sent, until the row is written, and writes them while the vehicles step.
        It runs at most two grants past the last row: an interrupt between a grant and its
        row leaves the grant in the log (it was sent), not the row."""
        try:
            self.send_and_grant(clock)
            self.monitor.send.add(time.monotonic() - t_send)
        finally:
            self.observers.on_tick(tick)
            self.net.log_release()

    # -- the flight -----------------------------------------------------------------------

    def run(self) -> Mapping[int, AgentSample]:
        """Fly the mission; raises StationStop on failsafe/loss, KeyboardInterrupt passes."""
        sysids = list(self.net.links)
        connect(self.net, self.profile, self.cfg, self.setup, self.lockstep)
        self.compute(self.measure())  # the idle setpoints' attitude (the kernels loaded)
        # The start-up's objects (modules, compiled code) frozen: no collection during the
        # flight walks them (a full one took 100-300 ms; in lockstep that is the flight's own
        # time, in real time a late tick).
        resume_collector()
        engage_and_arm(self.net, self.profile, self.cfg, sysids, lambda: self.send(idle=True),
                       self._event, self.watch)
        if self.lockstep is not None:
            meas = self.measure()
            self.time.start_lockstep(meas)
        else:
            # Mission time 0 is now, on the station's clock; each vehicle's clock reading at
            # this instant (from its sample arrivals) is that vehicle's t0.
            start = time.monotonic()
            self.net.poll(0.0)
            meas = self.measure()
            self.time.start_realtime(sysids, self.intake.clocks, start)
        if self.on_flight is not None:
            self.on_flight()
        try:
            self.guard.flying = True
            samples = self.fly(meas)
            for line in self.control.describe_estimates():
                self._event(line)
        except StationStop as stop:
            self.guard.flying = False
            if stop.status in ("degraded", "record_failed") and stop.action is None:
                stop.action = self.cfg.safe_action
            if stop.action is not None:
                self.guard.stopped = stop.reason
                safe_action(self.net, self.profile, self.cfg, stop, self._event)
                if stop.status != "record_failed":  # nothing more can be recorded
                    self._settle()
            raise
        finally:
            self.guard.flying = False
            ordinary_priority()
        end_action(self.net, self.profile, self.cfg, self._event, self.lockstep, self.time)
        return samples

    def fly(self, meas: Mapping[int, Measurement]) -> Mapping[int, AgentSample]:
        """The formation flight: one tick per period until ``duration``.

        Lockstep: tick k computes from the telemetry at k dt, sends, and grants (k + 1) dt.
        Realtime: tick k starts at its deadline on the station's clock (`TickSchedule`),
        reads whatever has arrived, and flies on each vehicle's freshest sample; a tick that
        starts a period or more late skips the deadlines it overran (missed ticks)."""
        clock = self.lockstep
        steps = round(self.cfg.duration * self.cfg.rate_hz)
        wall0 = time.monotonic()
        period = self.dt / self.cfg.speed
        self.intake.start_spacing()
        start = wall0
        if clock is None:
            raise_priority()
            # ticks phased just after the leader's samples arrive (timing.aligned_start)
            lead = self.order[0]
            arrival = self.intake.clocks[lead].station_time(self.intake.used_s(lead))
            start = aligned_start(arrival, period, wall0)
        schedule = TickSchedule(period, start)
        if clock is None:
            return self._ticks(meas, None, steps, schedule, wall0)
        with self.net.log_held():  # released tick by tick (`_grant_and_observe`)
            return self._ticks(meas, clock, steps, schedule, wall0)

    def _ticks(self, meas: Mapping[int, Measurement], clock: LockstepClock | None, steps: int,
               schedule: TickSchedule, wall0: float) -> Mapping[int, AgentSample]:
        """`fly`'s ticks, from the first (``meas``: its telemetry) to the last."""
        mon = self.monitor
        samples: Mapping[int, AgentSample] = {}
        while True:
            late = math.nan
            if schedule.k > 0:
                if clock is None:
                    pump_until(self.net, schedule.deadline())
                    late, missed = schedule.begin(time.monotonic())
                    if schedule.k > steps:
                        break
                    mon.tick(late, missed)
                latest = self._latest()
                meas = fm = self.control.measure(latest)
                self.control.update_estimates(fm, self.intake.spacing(), latest)
            t_begin = time.monotonic()
            if clock is None:
                if self.guard.watch(t_begin):
                    meas = self.measure()  # in the order now flown
                judge_telemetry(t_begin, self.intake, self.rejoins, mon, self.watch.hold_one)
            self.watch.check()
            tick = self._tick(meas, late, t_begin, wall0)
            samples = tick.samples
            last = clock is not None and schedule.k == steps
            if clock is None or last:
                self.observers.on_tick(tick)
            if last:
                break
            t_send = time.monotonic()
            mon.compute.add(t_send - t_begin)
            if clock is None:
                self.send()
                mon.send.add(time.monotonic() - t_send)
            else:
                self._grant_and_observe(clock, tick, t_send)
            self.observers.after_send()
            if clock is None:
                request_round_trips(self.net, self.intake.round_trips, t_send)
            else:
                clock.wait(clock.granted_ms)
            schedule.end()
        return samples

    def _settle(self) -> None:
        """After a stop with an action: recorded until still (`gcs.station.settling`)."""
        clock = self.lockstep
        step: Callable[[], object] = (clock.grant_more if clock is not None else
                                      lambda: self.net.wait_for(lambda: False,
                                                                self.dt / self.cfg.speed))
        record_until_still(self.net, self.setup.placement, self.recorder, self.order[0],
                           self.cfg.rate_hz, step, self.time)
