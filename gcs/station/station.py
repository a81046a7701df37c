"""The ground station loop: the paper's outer position loop for every agent, over MAVLink.

Sequence: connect -> discover -> read hover thrust and origins -> stream setpoints ->
OFFBOARD/GUIDED -> arm -> fly for the duration -> end action (land or hold) -> disarm.

Each tick (default 50 Hz) computes, in `FormationGraph.order()` (leader first), the auxiliary
acceleration r_i of every agent from its own state and its graph neighbours' states only,
maps it to attitude + thrust (eq. 6 or the exact thrust vector) and sends SET_ATTITUDE_TARGET.
The reference is evaluated at the telemetry's own timestamp, so link latency does not shift it.

Clock: in ``lockstep`` the station is the clock master of vehicle_sim: after computing the
setpoints for time T it grants the vehicles T + dt with SYSTEM_TIME(time_boot_ms) and waits
for each vehicle's SYSTEM_TIME acknowledgement, which follows that vehicle's telemetry at
T + dt. In ``realtime`` the station ticks on its own clock (`gcs.timing.deadlines.TickSchedule`:
absolute deadlines at the mission rate divided by the vehicle speed-up) and never waits for
a sample: each tick uses each vehicle's freshest sample, with that sample's own time_boot_ms
(a reordered or repeated one never replaces it, and is never differentiated). Every tick's
lateness, telemetry age, compute and send time are measured
(`gcs.timing.deadlines.DeadlineMonitor`);
telemetry older than the mission's bound for longer than its grace period, or a sustained
fraction of missed ticks, stops the formation with the mission's safe action (status
``degraded``). Vehicle loss (silence), the leader-loss policy, separation and geofence are
watched by `gcs.station.guard`; after a loss the station flies the repaired graph
(`Station.refly`).
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots.profiles import AutopilotProfile
from gcs.control.fleet import AgentRows, FleetCommand, FleetDerivatives, FleetState
from gcs.control.fleet_mapping import (
    FleetAttitudeTargets,
    FleetHoverThrust,
    attitude_targets,
    thrust_saturated,
)
from gcs.control.formation import FormationGraph
from gcs.control.kinds import build_law, law_kind_of
from gcs.control.laws import Command
from gcs.control.lead import AttitudeLead
from gcs.control.mapping import AttitudeTarget, HoverThrustEstimator
from gcs.estimation.drag import RotorDragEstimator, drag_feed_forward
from gcs.estimation.fleet_placement import FleetMeasurement, FleetPlacement
from gcs.estimation.placement import GeodeticPoint, Measurement, Placement
from gcs.estimation.prediction import FleetPrediction
from gcs.estimation.telemetry_filter import TelemetryFilter
from gcs.estimation.truth import truth_enu
from gcs.link.network import LinkError, Network
from gcs.record.recorder import AgentSample, RunRecorder, SampleTable
from gcs.safety.rejoin import Rejoins
from gcs.station.config import Law, Progress, StationConfig, StationStop
from gcs.station.guard import StationGuard
from gcs.timing.deadlines import (
    DeadlineMonitor,
    TickSchedule,
    VehicleClock,
    aligned_start,
)
from gcs.timing.timesync import RoundTrip
from mavwire.scheduling import ordinary_priority, raise_priority

if TYPE_CHECKING:
    from gcs.view.live import LivePublisher

LOCKSTEP_EPOCH_US = 1_767_225_600_000_000  # 2026-01-01T00:00:00Z, fixed so runs repeat

STAMP_FIELDS = {"LOCAL_POSITION_NED": "time_boot_ms", "ATTITUDE": "time_boot_ms",
                "HIGHRES_IMU": "time_usec"}
"""Telemetry the station flies on, and the field with the vehicle time it is about."""




REORDER_S = 0.5
"""Vehicle s after the arming during which a disarmed heartbeat may be an older one that a
jittery link delivered after the arming's acknowledgement (`Station._sent_before_arming`)."""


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
    ) -> None:
        self.cfg = config
        self.graph = graph
        self.laws = laws
        self.net = network
        self.profile = profile
        self.recorder = recorder
        self.progress = progress
        self.order = graph.order()
        self.dt = 1.0 / config.rate_hz
        self.dt_ms = round(1000.0 * self.dt)
        if abs(self.dt_ms - 1000.0 * self.dt) > 1e-9:
            raise ValueError(f"rate_hz {config.rate_hz:g}: the period must be whole milliseconds")
        self.placement: dict[int, Placement] = {}
        self.hover: dict[int, float] = {}
        self.estimators: dict[int, HoverThrustEstimator] = {}
        self.drag: dict[int, RotorDragEstimator] = {}
        self.commands: Mapping[int, Command] = {}
        self.targets: Mapping[int, AttitudeTarget] = {}
        # the whole fleet's pass per tick, of the mission's law kind (gcs.control.kinds; the
        # paper's by default, gcs.control.fleet): rows in graph order
        self.law_kind = law_kind_of(laws)
        self.fleet = build_law(self.law_kind, graph, laws)
        self.fleet_targets: FleetAttitudeTargets | None = None
        self.lead = AttitudeLead(config.attitude_lead)
        self._fleet_placement: FleetPlacement | None = None
        self._fleet_derivatives = FleetDerivatives(self.dt)
        self._fleet_hover: FleetHoverThrust | None = None
        self._filter = None if config.filter_hz is None else TelemetryFilter(config.filter_hz)
        self._commanded: FleetCommand | None = None  # the laws' latest output
        self.grant_ms = 0
        self._next_idle = 0.0  # station monotonic s of the next idle setpoint (before flight)
        self.t0: dict[int, float] = {}
        self.failsafes: list[dict[str, object]] = []
        self.armed_once = False
        self.last_t = 0.0  # mission time of the latest tick, s
        self.monitor = DeadlineMonitor(config.rate_hz, config.speed, config.limits())
        self.clocks = {
            sysid: VehicleClock(config.speed, profile.clock_window) for sysid in network.links
        }
        self.last_frame: dict[int, float] = {}  # station monotonic s of the latest valid frame
        self._freshest: dict[int, dict[str, mavlink.MAVLink_message]] = {
            sysid: {} for sysid in network.links}
        self.out_of_order = 0  # samples not newer than the freshest one (dropped)
        self.round_trips = {sysid: RoundTrip() for sysid in network.links}
        self._used_ms: dict[int, int] = {}  # time_boot_ms of the position last flown on
        # realtime, for autopilots that ignore the setpoint's stamp: the laws at the instant
        # each setpoint is flown (gcs.estimation.prediction); its stamps, ms, per vehicle
        self.prediction = FleetPrediction(config.speed) if config.predict else None
        self._stamp_ms: dict[int, int] = {}
        followed = {j for law in laws.values() for j in getattr(law, "labels", {})}
        limits = config.limits()
        may_drop = config.link_loss == "rejoin"
        self.rejoins = Rejoins([s for s in network.links if may_drop and s not in followed],
                               limits.max_telemetry_age, limits.grace, config.speed,
                               self._event, lambda: self.last_t,
                               lambda s, out_s, _why: self.guard.lose({s: out_s}))
        self._engaging: set[int] = set()  # vehicles back and asked for the control mode
        self._arm_ack_seq: dict[int, int] = {}  # sequence number of each arming's ACK
        self._armed_wall = math.inf  # station monotonic s of the arming
        self.live: LivePublisher | None = None  # gcs.view.live: the page's latest tick
        self.on_flight: Callable[[], None] | None = None  # called at mission time 0
        network.on_message = self._on_message
        self.guard = StationGuard(self)  # losses and keep-out limits (gcs.station.guard)

    def _event(self, text: str) -> None:
        if self.recorder is not None:
            self.recorder.event(self.last_t, text)

    recorder_event = _event

    def refly(self, graph: FormationGraph, laws: dict[int, Law]) -> None:
        """Fly ``graph`` with ``laws`` from the next tick on (after a loss): the fleet pass
        and every per-row cache rebuilt in its order, the hover estimates carried over."""
        hover = dict(zip(self.order, self._hover().tolist(), strict=True))
        self.graph, self.laws, self.order = graph, laws, graph.order()
        self.fleet = build_law(self.law_kind, graph, laws)
        self._fleet_placement = None
        self._fleet_derivatives = FleetDerivatives(self.dt)
        self.fleet_targets = None
        if self._fleet_hover is not None:
            self._fleet_hover = FleetHoverThrust([hover[s] for s in self.order],
                                                 self._fleet_hover.tau, self._fleet_hover.g)

    def _on_message(self, sysid: int, msg: mavlink.MAVLink_message) -> None:
        """Every valid frame is proof of life; the telemetry flown on is the freshest by its
        own timestamp (an older or repeated sample arriving later is dropped, never used);
        position arrivals relate the vehicle's clock to the station's; STATUSTEXT (mode
        changes, failsafes) goes into the record's events."""
        now = time.monotonic()
        self.last_frame[sysid] = now
        kind = msg.get_type()
        stamp_field = STAMP_FIELDS.get(kind)
        if stamp_field is not None:
            freshest = self._freshest[sysid]
            held = freshest.get(kind)
            if held is not None and getattr(msg, stamp_field) <= getattr(held, stamp_field):
                self.out_of_order += held is not msg
                self.net.links[sysid].latest[kind] = held
                return
            freshest[kind] = msg
            if kind == "LOCAL_POSITION_NED":
                self.clocks[sysid].observe(msg.time_boot_ms * 1e-3, now)
        elif kind == "STATUSTEXT":
            self._event(f"vehicle {sysid}: {msg.text}")
        elif kind == "TIMESYNC" and msg.tc1 != 0:
            self.round_trips[sysid].answer(msg.ts1, now)

    # -- setup ----------------------------------------------------------------------------

    def connect(self) -> None:
        """Discover, read hover thrust and origins, prepare the autopilots."""
        sysids = list(self.net.links)
        self.net.discover(self.cfg.discovery_timeout)
        if self.cfg.clock == "lockstep":
            self._grant(0)
        self.profile.prepare(self.net, sysids)
        for sysid in sysids:
            try:
                hover = self.profile.read_hover_thrust(self.net, sysid)
            except LinkError:
                if self.cfg.hover_thrust != "estimate":
                    raise
                hover = 0.5
            self.hover[sysid] = hover
            if self.cfg.hover_thrust == "estimate":
                self.estimators[sysid] = HoverThrustEstimator(hover)
            if self.cfg.rotor_drag == "estimate":
                self.drag[sysid] = RotorDragEstimator()
        link_of = self.net.links
        ok = self.net.wait_for(
            lambda: all("GPS_GLOBAL_ORIGIN" in link_of[s].latest for s in sysids), 3.0
        )
        if not ok:
            missing = [s for s in sysids if "GPS_GLOBAL_ORIGIN" not in link_of[s].latest]
            raise LinkError(f"no GPS_GLOBAL_ORIGIN from vehicles {missing}")
        for sysid in sysids:
            origin = GeodeticPoint.from_origin_message(link_of[sysid].latest["GPS_GLOBAL_ORIGIN"])
            self.placement[sysid] = Placement(
                origin, self.cfg.origin, self.profile.local_projection
            )
        self._wait_telemetry(0)

    # -- clock ----------------------------------------------------------------------------

    def _grant(self, t_ms: int) -> None:
        """Lockstep: let every vehicle run to ``t_ms`` and wait for all acknowledgements."""
        self.grant_ms = t_ms
        for _sysid, link in self.net.links.items():
            link.latest.pop("SYSTEM_TIME", None)
            link.send_system_time(LOCKSTEP_EPOCH_US + 1000 * t_ms, t_ms)

        def acked() -> bool:
            for link in self.net.links.values():
                msg = link.latest.get("SYSTEM_TIME")
                if msg is None or msg.time_boot_ms < t_ms:
                    return False
            return True

        timeout = self.cfg.vehicle_timeout if self.guard.flying else self.cfg.lockstep_timeout
        if not self.net.wait_for(acked, timeout, poll_interval=0.0005):
            silent = [s for s, link in self.net.links.items()
                      if link.latest.get("SYSTEM_TIME") is None
                      or link.latest["SYSTEM_TIME"].time_boot_ms < t_ms]
            if self.guard.flying:  # the rest fly on (gcs.station.guard)
                self.guard.lose({s: timeout for s in silent})
                return
            late = [f"vehicle {s} at {self.net.links[s].url}" for s in silent]
            raise StationStop("vehicle_lost", f"no lockstep acknowledgement from {', '.join(late)}")

    def grant_more(self) -> None:
        """Lockstep: one more period for every vehicle."""
        self._grant(self.grant_ms + self.dt_ms)

    def _wait_telemetry(self, t_ms: int) -> None:
        """Wait until every vehicle has sent position and attitude (stamped >= t_ms)."""

        def fresh() -> bool:
            for link in self.net.links.values():
                lp, att = link.latest.get("LOCAL_POSITION_NED"), link.latest.get("ATTITUDE")
                if lp is None or att is None or lp.time_boot_ms < t_ms:
                    return False
            return True

        if not self.net.wait_for(fresh, 3.0):
            raise LinkError("no LOCAL_POSITION_NED/ATTITUDE telemetry from every vehicle")

    # -- control --------------------------------------------------------------------------

    def measure(self) -> FleetMeasurement:
        """Every vehicle's latest telemetry placed in the mission ENU frame, as arrays in graph
        order (also a mapping sysid -> Measurement)."""
        if self._fleet_placement is None:
            self._fleet_placement = FleetPlacement(self.order, self.placement)
        links = self.net.links
        fm = self._fleet_placement.measure([links[s].latest for s in self.order])
        if self._filter is None:
            return fm
        return self._filter.apply(fm, None if self._commanded is None else self._commanded.r)

    def mission_time(self, sysid: int, m: Measurement) -> float:
        return m.time - self.t0.get(sysid, m.time)

    def _mission_times(self, fm: FleetMeasurement) -> np.ndarray:
        """`mission_time` of every row (0 for a vehicle without t0 yet)."""
        t0 = np.array([self.t0.get(s, math.nan) for s in self.order])
        return np.where(np.isnan(t0), 0.0, fm.time - t0)

    def _fleet_measurement(self, meas: Mapping[int, Measurement]) -> FleetMeasurement:
        """meas as arrays in graph order (a measurement of `measure` already is)."""
        if isinstance(meas, FleetMeasurement) and meas.agents == self.order:
            return meas
        imus = [self.net.links[s].latest.get("HIGHRES_IMU") for s in self.order]
        return FleetMeasurement.from_measurements(
            self.order, meas, [math.nan if i is None else -i.zacc for i in imus])

    def compute(self, meas: Mapping[int, Measurement]) -> SampleTable:
        """All agents' commands for one tick: the laws level by level from the leader, then the
        mapping, for the whole fleet at once (gcs.control.fleet, gcs.control.fleet_mapping)."""
        fm = self._fleet_measurement(meas)
        # each row's sample time on the mission clock: the leader's is its reference time,
        # and a follower's law (23) moves its neighbours' states to its own sample time
        times = self._mission_times(fm)
        measured = None
        if self.cfg.neighbour_acceleration == "measured":
            measured = self._fleet_derivatives.value  # None until the first estimate
        state, flown_at = fm.state, times
        if self.prediction is not None:
            state, h = self._predict(fm)
            flown_at = times + h
        cmd = self._commanded = self.fleet.command(float(flown_at[0]), state, measured, flown_at)
        r, r_dot = drag_feed_forward(cmd.r, cmd.r_dot, state.velocity,
                                     self.cfg.drag_compensation,
                                     [self.drag.get(s) for s in self.order])
        # a vehicle back from an outage: from its own attitude into the law's (gcs.control.handover)
        r, r_dot = self.rejoins.handover.apply(float(times[0]), self.order, r, r_dot,
                                               fm.roll, fm.pitch, cmd.yaw, self.cfg.mapping)
        r = self.lead(r, r_dot, 1.0 / self.cfg.rate_hz)
        targets = attitude_targets(r, r_dot, cmd.yaw, cmd.yaw_rate, self._hover(),
                                   self.cfg.mapping)
        self.fleet_targets = targets
        self.fleet.integral.hold[:] = thrust_saturated(targets.thrust)  # anti-windup
        self.commands = AgentRows(self.order, cmd.command)
        self.targets = AgentRows(self.order, targets.target)
        s = fm.state
        # the law's error is the paper's (35)/(36), with the measured neighbour yaw; the
        # record's is the measured state's at its own time, also when the laws flew ahead
        error = cmd.error if self.prediction is None else self.fleet.errors(
            float(times[0]), s, measured, times)
        return SampleTable.of(self.order, s.position, s.velocity,
                              np.column_stack([fm.roll, fm.pitch, s.yaw]),
                              np.column_stack([targets.roll, targets.pitch, targets.yaw]),
                              s.position - error, error, cmd.r, targets.thrust)

    def _predict(self, fm: FleetMeasurement) -> tuple[FleetState, np.ndarray]:
        """Every row's state at the instant its setpoint will be flown, and the horizons, s;
        the setpoints are stamped with that instant (gcs.estimation.prediction)."""
        assert self.prediction is not None
        placement = self._fleet_placement
        yaw_acc = (np.zeros(len(self.order)) if placement is None
                   else -placement.yaw_acceleration.value)  # NED psi'' -> ENU
        state, h = self.prediction.predict(self.order, fm.time, fm.state, time.monotonic(),
                                           self.clocks, self.round_trips, self._commanded,
                                           yaw_acc)
        ms = np.round(1e3 * fm.time).astype(int) + np.round(1e3 * h).astype(int)
        self._stamp_ms = dict(zip(self.order, ms.tolist(), strict=True))
        return state, h

    def _hover(self) -> np.ndarray:
        """Every row's normalised hover thrust: the in-flight estimate or the parameter."""
        if self.cfg.hover_thrust == "estimate" and self.estimators:
            if self._fleet_hover is None:
                ests = [self.estimators[s] for s in self.order]
                self._fleet_hover = FleetHoverThrust([e.value for e in ests], ests[0].tau,
                                                     ests[0].g)
            return self._fleet_hover.value
        return np.array([self.hover[s] for s in self.order])

    def _update_estimates(self, meas: Mapping[int, Measurement], spacing: dict[int, float]
                          ) -> None:
        """Filtered derivatives of every agent's telemetry (the "measured" neighbour option)
        and the hover-thrust estimates from the thrust last sent, each row fed its new
        sample with its real spacing (vehicle s since the previous one); a repeated sample
        (spacing 0) changes nothing."""
        fm = self._fleet_measurement(meas)
        dt = np.array([spacing[s] for s in self.order])
        if self.cfg.neighbour_acceleration == "measured":
            self._fleet_derivatives.update(fm.state.velocity, fm.state.yaw_rate, dt)
        if self.fleet_targets is not None and self.cfg.hover_thrust == "estimate":
            self._hover()  # the estimates start from the estimators' initial values
            if self._fleet_hover is not None:
                airborne = fm.state.position[:, 2] > 0.2
                self._fleet_hover.update(dt, self.fleet_targets.thrust,
                                         fm.specific_force_up, airborne)
        for k, sysid in enumerate(self.order if self.drag else ()):
            drag = self.drag.get(sysid)
            imu = self.net.links[sysid].latest.get("HIGHRES_IMU")
            if drag is not None and imu is not None and dt[k] > 0.0:
                f_flu = np.array([imu.xacc, -imu.yacc, -imu.zacc])
                drag.update(float(dt[k]), f_flu, fm.state.velocity[k], float(fm.roll[k]),
                            float(fm.pitch[k]), float(fm.state.yaw[k]),
                            bool(fm.state.position[k, 2] > 0.2))

    def send(self, idle: bool = False) -> None:
        """SET_ATTITUDE_TARGET to every vehicle (thrust 0 while not yet flying).

        Each setpoint is stamped with the vehicle time of the telemetry it was computed from
        (that vehicle's own clock), so that its receiver can tell sample spacing from link
        jitter; with the prediction, with the instant it was computed for."""
        for sysid, target in self.targets.items():
            if self.rejoins.holding(sysid):
                continue  # its link is down: no stale command is flown (gcs.safety.rejoin)
            link = self.net.links[sysid]
            lp = link.latest.get("LOCAL_POSITION_NED")
            q, rates = target.q, target.body_rates
            stamp = self._stamp_ms.get(sysid)
            link.send_attitude_target(
                stamp if stamp is not None else lp.time_boot_ms if lp is not None else 0,
                sysid,
                1,
                0,
                [float(q[0]), float(q[1]), float(q[2]), float(q[3])],
                float(rates[0]),
                float(rates[1]),
                float(rates[2]),
                0.0 if idle else float(target.thrust),
            )

    # -- the flight -----------------------------------------------------------------------

    def run(self) -> Mapping[int, AgentSample]:
        """Fly the mission; raises StationStop on failsafe/loss, KeyboardInterrupt passes."""
        sysids = list(self.net.links)
        lockstep = self.cfg.clock == "lockstep"
        self.connect()
        if not lockstep:
            # Collect the start-up garbage once and freeze the rest (modules, compiled code):
            # no collection during the flight walks it (a full one took 100-300 ms).
            gc.collect()
            gc.freeze()
        meas = self.measure()
        self.compute(meas)

        def stream() -> None:
            # keeps the proof-of-life stream going while commands wait for their ACKs
            now = time.monotonic()
            if now >= self._next_idle:
                self._next_idle = now + self.dt / self.cfg.speed
                self.send(idle=True)

        self._next_idle = 0.0
        if self.profile.stream_before_engage:
            self.send(idle=True)
            if not lockstep:
                self.net.on_idle = stream
                self.net.wait_for(lambda: False, 0.5)
        if not lockstep:
            self.net.on_idle = stream
        self.profile.engage(self.net, sysids)
        self._event(f"station: {self.profile.name} control mode engaged")
        self.profile.arm(self.net, sysids)
        self._event("station: armed")
        self.armed_once = True
        self.net.on_idle = None
        self._armed_wall = time.monotonic()
        for sysid, link in self.net.links.items():
            # judge the mode only from heartbeats sent after engaging; one sent before the
            # arming's acknowledgement can still arrive after it over a jittery link
            # (`_sent_before_arming`)
            link.latest.pop("HEARTBEAT", None)
            ack = link.latest.get("COMMAND_ACK")
            if ack is not None and ack.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self._arm_ack_seq[sysid] = ack.get_seq()
        if lockstep:
            meas = self.measure()
            for sysid, m in meas.items():
                self.t0[sysid] = m.time
        else:
            # Mission time 0 is now, on the station's clock; each vehicle's clock reading at
            # this instant (from its sample arrivals) is that vehicle's t0.
            start = time.monotonic()
            self.net.poll(0.0)
            meas = self.measure()
            for sysid in sysids:
                self.t0[sysid] = self.clocks[sysid].vehicle_time(start)
        if self.on_flight is not None:
            self.on_flight()
        try:
            self.guard.flying = True
            samples = self.fly(meas, lockstep)
            hover = dict(zip(self.order, self._hover().tolist(), strict=True))
            self._event("station: in-flight estimates: " + ", ".join(
                f"vehicle {s} hover thrust {hover[s]:.4f}"
                + (f" rotor drag {self.drag[s].value:.3f}/s" if s in self.drag else "")
                for s in self.order))  # fmt: skip
            if self.fleet.integral.active:  # -K_I z: what the integral holds against
                terms = -self.fleet.integral.ki * self.fleet.integral.z
                self._event("station: integral terms -K_I z (ENU, m/s^2): " + ", ".join(
                    f"vehicle {s} [{', '.join(f'{v:+.4f}' for v in terms[k])}]"
                    for k, s in enumerate(self.order)))
        except StationStop as stop:
            self.guard.flying = False
            if stop.status in ("degraded", "record_failed") and stop.action is None:
                stop.action = self.cfg.safe_action
            if stop.action is not None:
                self.guard.stopped = stop.reason
                self._safe_action(stop)
                if stop.status != "record_failed":  # nothing more can be recorded
                    self.guard.observe(lockstep)
            raise
        finally:
            self.guard.flying = False
            ordinary_priority()
        self.end(lockstep)
        return samples

    def fly(self, meas: Mapping[int, Measurement], lockstep: bool
            ) -> Mapping[int, AgentSample]:
        """The formation flight: one tick per period until ``duration``.

        Lockstep: tick k computes from the telemetry at k dt, sends, and grants (k + 1) dt.
        Realtime: tick k starts at its deadline on the station's clock (`TickSchedule`),
        reads whatever has arrived, and flies on each vehicle's freshest sample; a tick that
        starts a period or more late skips the deadlines it overran (missed ticks)."""
        steps = round(self.cfg.duration * self.cfg.rate_hz)
        wall0 = time.monotonic()
        period = self.dt / self.cfg.speed
        mon = self.monitor
        self._used_ms = {s: self._position_ms(s) for s in self.net.links}
        start = wall0
        if not lockstep:
            raise_priority()
            # ticks phased just after the leader's samples arrive (timing.aligned_start)
            lead = self.order[0]
            arrival = self.clocks[lead].station_time(self._used_ms[lead] * 1e-3)
            start = aligned_start(arrival, period, wall0)
        schedule = TickSchedule(period, start)
        samples: Mapping[int, AgentSample] = {}
        while True:
            late = math.nan
            if schedule.k > 0:
                if not lockstep:
                    self._pump_until(schedule.deadline())
                    late, missed = schedule.begin(time.monotonic())
                    if schedule.k > steps:
                        break
                    mon.tick(late, missed)
                meas = self.measure()
                self._update_estimates(meas, self._spacing())
            t_begin = time.monotonic()
            if not lockstep:
                if self.guard.watch(t_begin):
                    meas = self.measure()  # in the order now flown
                self._judge_telemetry(t_begin)
            self._check_vehicles(lockstep)
            samples = self.compute(meas)
            state = self._fleet_measurement(meas).state
            self.guard.check_keep_out(state.position, state.velocity)
            t = self.mission_time(self.order[0], meas[self.order[0]])
            self.last_t = t
            timing = None if lockstep else (
                1e3 * late, 1e3 * mon.last_age, 1e3 * (time.monotonic() - t_begin))
            if self.recorder is not None:
                truth = None
                if self.recorder.truth:
                    links = self.net.links
                    latest = {s: links[s].latest if s in links else {}
                              for s in self.recorder.agents}  # a lost vehicle: none
                    truth = np.array([truth_enu(latest[s].get("SIM_STATE")
                                                or latest[s].get("HIL_STATE_QUATERNION"),
                                                self.cfg.origin) for s in self.recorder.agents])
                self.recorder.log(t, samples, timing, truth)
            if self.live is not None:  # the live view's snapshot: a reference, overwritten
                self.live.publish(t, samples, timing, mon.late_ticks, mon.missed_ticks)
            if self.progress is not None:
                worst = max(float(np.linalg.norm(s.error)) for s in samples.values())
                self.progress(Progress(t, time.monotonic() - wall0, worst, "fly",
                                       mon.late_ticks, mon.missed_ticks, mon.last_age,
                                       mon.limits.max_telemetry_age))
            if lockstep and schedule.k == steps:
                break
            t_send = time.monotonic()
            mon.compute.add(t_send - t_begin)
            self.send()
            mon.send.add(time.monotonic() - t_send)
            if not lockstep:
                self._timesync(t_send)
            if lockstep:
                self._grant(self.grant_ms + self.dt_ms)
            schedule.end()
        return samples

    def _timesync(self, now: float) -> None:
        """Realtime: a TIMESYNC request to each vehicle once a second (gcs.timing.timesync), for the
        round trip the record reports."""
        for sysid, rt in self.round_trips.items():
            link = self.net.links.get(sysid)  # a lost vehicle's link is gone
            ts1 = rt.request(now) if link is not None else None
            if link is not None and ts1 is not None:
                link.mav.timesync_send(0, ts1)

    def _position_ms(self, sysid: int) -> int:
        lp = self.net.links[sysid].latest.get("LOCAL_POSITION_NED")
        return -1 if lp is None else int(lp.time_boot_ms)

    def _spacing(self) -> dict[int, float]:
        """Per vehicle, vehicle s between the position sample flown on now and the previous
        one (0 when it is the same sample: nothing new to differentiate). Whole milliseconds
        divided once, so lockstep's spacing is exactly the period."""
        out = {}
        for sysid in self.net.links:
            ms = self._position_ms(sysid)
            last = self._used_ms.get(sysid, ms)
            out[sysid] = max(0, ms - last) / 1000.0 if last >= 0 else 0.0
            self._used_ms[sysid] = ms
        return out

    def _pump_until(self, deadline: float) -> None:
        """Realtime: handle traffic until ``deadline`` (station monotonic s), then read what
        is pending at it. Never waits for a sample."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                break
            self.net.poll(remaining)
        self.net.poll(0.0)

    def _judge_telemetry(self, now: float) -> None:
        """Realtime: the age of every vehicle's sample in use; stop when the deadlines fail."""
        ages = {}
        for sysid in self.net.links:
            ms = self._position_ms(sysid)
            ages[sysid] = self.clocks[sysid].age(ms * 1e-3, now) if ms >= 0 else math.inf
        # the rejoin policy sees every vehicle: it declares a silent one out before the guard
        ages = self.rejoins.judge(ages, now, self._hold_one)
        # a silent vehicle is a loss to wait for (gcs.station.guard), not a late station
        silent = self.guard.silent_beyond(now, self.monitor.limits.max_telemetry_age)
        ages = {s: a for s, a in ages.items() if s not in silent}
        for sysid in self.rejoins.state:
            self.monitor.forget(sysid)
        self.monitor.telemetry(ages, now)
        reason = self.monitor.verdict(now, ages)
        if reason is not None:
            raise StationStop("degraded", reason)

    def _sent_before_arming(self, sysid: int, heartbeat: mavlink.MAVLink_message) -> bool:
        """A heartbeat arriving within ``REORDER_S`` of the arming that the vehicle sent
        before its arming's acknowledgement (one sequence per link: PX4, ArduPilot and
        vehicle_sim number every frame of a link in turn). The comparison is modulo 256:
        unambiguous while fewer than 128 frames pass in the window (about 80 from
        vehicle_sim at 50 Hz); past that a real disarm is seen at the next heartbeat."""
        ack_seq = self._arm_ack_seq.get(sysid)
        if ack_seq is None or time.monotonic() - self._armed_wall > REORDER_S / self.cfg.speed:
            return False
        return 0 < (ack_seq - heartbeat.get_seq()) % 256 < 128

    def _engage_one(self, sysid: int) -> None:
        """Ask a vehicle back from an outage for the control mode (non-blocking)."""
        self.net.links[sysid].latest.pop("COMMAND_ACK", None)
        self._engaging.add(sysid)
        self.profile.request_mode(self.net, sysid, engage=True)

    def _hold_one(self, sysid: int) -> None:
        """A vehicle whose link dropped out: asked to hold (it may not hear it), and its mode
        judged again only from heartbeats that come after."""
        latest = self.net.links[sysid].latest
        latest.pop("HEARTBEAT", None)
        self._engaging.discard(sysid)  # its acknowledgements are the hold's until asked again
        self.profile.request_mode(self.net, sysid, engage=False)
        latest.pop("COMMAND_ACK", None)
        # a failsafe of the record: the vehicle holds (asked, or by its own offboard loss)
        self.failsafes.append({"vehicle": sysid, "text": "link lost: held", "mode": "hold",
                               "t": self.last_t})

    def _safe_action(self, stop: StationStop) -> None:
        """The mission's safe action for every vehicle after a degraded run (best effort: a
        vehicle that does not answer is named in the reason)."""
        sysids = list(self.net.links)
        name = stop.action or self.cfg.safe_action
        action = self.profile.hold if name == "hold" else self.profile.land
        try:
            action(self.net, sysids)
            self._event(f"station: safe action {name}")
        except LinkError as exc:
            stop.reason += f"; safe action {name}: {exc}"
            self._event(f"station: safe action {name} incomplete: {exc}")

    def timing(self) -> dict[str, object]:
        """The run's deadline measurements for summary.json."""
        out: dict[str, object] = {"clock": self.cfg.clock, **self.monitor.summary()}
        out["out_of_order_samples"] = self.out_of_order
        out["link_outages"] = self.rejoins.outages
        if self.cfg.clock != "lockstep":
            out["round_trip_ms"] = {str(s): rt.summary_ms() for s, rt in self.round_trips.items()}
            out["prediction"] = ({"on": False} if self.prediction is None
                                 else self.prediction.summary())
        if self.cfg.clock == "lockstep":
            for key in ("tick_lateness_ms", "telemetry_age_ms", "max_telemetry_age_ms_per_vehicle",
                        "late_ticks", "missed_ticks", "late_threshold_ms"):
                out.pop(key, None)
            out["ticks"] = self.monitor.compute.count + 1
        return out

    def _check_vehicles(self, lockstep: bool) -> None:
        for sysid, link in list(self.net.links.items()):  # a vehicle may be lost here
            hb = link.latest.get("HEARTBEAT")
            if self.rejoins.excused(sysid):
                # out or coming back: its mode and silence are the rejoin policy's; an
                # accepted request (the acknowledgement left is for the latest engage: each
                # request clears the one before) starts the handover, a heartbeat armed in
                # the mode ends the outage (gcs.safety.rejoin)
                if hb is not None and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                    self.rejoins.disarmed(sysid, time.monotonic())
                    continue
                ack = link.latest.get("COMMAND_ACK")
                accepted = (sysid in self._engaging and ack is not None
                            and ack.command == mavlink.MAV_CMD_DO_SET_MODE
                            and ack.result == mavlink.MAV_RESULT_ACCEPTED)
                self.rejoins.reengage(
                    sysid, hb is not None and self.profile.in_control_mode(hb),
                    time.monotonic(), self._engage_one, accepted)
                continue
            if hb is not None and not self.profile.in_control_mode(hb):
                text = link.statustext[-1] if link.statustext else "mode changed"
                mode = self.profile.mode_name(hb.custom_mode)
                self.failsafes.append({"vehicle": sysid, "text": text, "mode": mode})
                raise StationStop(
                    "failsafe", f"vehicle {sysid} left the control mode for {mode}: {text}"
                )
            if hb is not None and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                if self._sent_before_arming(sysid, hb):
                    link.latest.pop("HEARTBEAT", None)  # overtaken by the ACK: not news
                    continue
                raise StationStop("failsafe", f"vehicle {sysid} disarmed in flight")
            # silence (no valid frame at all) is judged by the guard: gcs.station.guard

    def end(self, lockstep: bool) -> None:
        """The end action: land and wait for disarm, or switch to hold."""
        sysids = list(self.net.links)
        if self.cfg.end_action == "hold":
            self.profile.hold(self.net, sysids)
            self._event("station: end action hold")
            return
        self.profile.land(self.net, sysids)
        self._event("station: end action land")

        def all_disarmed() -> bool:
            for link in self.net.links.values():
                hb = link.latest.get("HEARTBEAT")
                if hb is None or hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                    return False
            return True

        deadline_ms = self.grant_ms + round(1000 * self.cfg.land_timeout)
        if lockstep:
            while not all_disarmed():
                if self.grant_ms >= deadline_ms:
                    raise StationStop("land_timeout", "vehicles did not land and disarm in time")
                self._grant(self.grant_ms + 100)
                self.last_t += 0.1
        elif not self.net.wait_for(all_disarmed, self.cfg.land_timeout / self.cfg.speed):
            raise StationStop("land_timeout", "vehicles did not land and disarm in time")

