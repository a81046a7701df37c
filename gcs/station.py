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
T + dt. In ``realtime`` it ticks on the wall clock (divided by the vehicle speed-up factor).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots import AutopilotProfile
from gcs.control import (
    Command,
    FollowerFormation,
    LeaderTracking,
    MeasuredDerivatives,
    NeighbourState,
)
from gcs.estimation import GeodeticPoint, Measurement, Placement
from gcs.fleet import AgentRows, FleetDerivatives, FormationFleet
from gcs.fleet_estimation import FleetMeasurement, FleetPlacement
from gcs.fleet_mapping import FleetAttitudeTargets, FleetHoverThrust, attitude_targets
from gcs.formation import FormationGraph
from gcs.link import LinkError, Network
from gcs.mapping import AttitudeTarget, HoverThrustEstimator
from gcs.record import AgentSample, RunRecorder

LOCKSTEP_EPOCH_US = 1_767_225_600_000_000  # 2026-01-01T00:00:00Z, fixed so runs repeat


class StationStop(Exception):
    """The mission ended early for a reason a user should read (status, one-line reason)."""

    def __init__(self, status: str, reason: str) -> None:
        super().__init__(reason)
        self.status = status
        self.reason = reason


@dataclass
class StationConfig:
    """Options of one station run (the mission file fills these)."""

    rate_hz: float = 50.0
    duration: float = 100.0
    clock: str = "lockstep"  # lockstep | realtime
    speed: float = 1.0  # vehicle speed-up factor in realtime
    mapping: str = "paper"  # paper | exact
    hover_thrust: str = "param"  # param | estimate
    neighbour_acceleration: str = "commanded"  # commanded | measured
    end_action: str = "land"  # land | hold
    origin: GeodeticPoint = field(default_factory=lambda: GeodeticPoint(47.397742, 8.545594, 488.0))
    discovery_timeout: float = 10.0
    lockstep_timeout: float = 5.0  # wall s to wait for a grant's acknowledgement
    land_timeout: float = 30.0  # vehicle s for the end action to finish


@dataclass
class Progress:
    """What a progress display shows after each tick."""

    t: float  # mission time, s
    wall: float  # wall time since start of flight, s
    worst_error: float  # largest |e_i| now, m
    phase: str


Law = LeaderTracking | FollowerFormation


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
        self.derivatives: dict[int, MeasuredDerivatives] = {}
        self.measured: dict[int, NeighbourState] = {}
        self.commands: Mapping[int, Command] = {}
        self.targets: Mapping[int, AttitudeTarget] = {}
        # the whole fleet's pass per tick (gcs.fleet): rows in graph order
        self.fleet = FormationFleet(self.order, laws)
        self.fleet_targets: FleetAttitudeTargets | None = None
        self._fleet_placement: FleetPlacement | None = None
        self._fleet_derivatives = FleetDerivatives(self.dt)
        self._fleet_hover: FleetHoverThrust | None = None
        self.grant_ms = 0
        self.t0: dict[int, float] = {}
        self.failsafes: list[dict[str, object]] = []
        self.armed_once = False
        self.last_t = 0.0  # mission time of the latest tick, s
        network.on_message = self._on_message

    def _event(self, text: str) -> None:
        if self.recorder is not None:
            self.recorder.event(self.last_t, text)

    def _on_message(self, sysid: int, msg: mavlink.MAVLink_message) -> None:
        """Vehicles' STATUSTEXT (mode changes, failsafes) go into the record's events."""
        if msg.get_type() == "STATUSTEXT":
            self._event(f"vehicle {sysid}: {msg.text}")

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
            self.derivatives[sysid] = MeasuredDerivatives(dt=self.dt)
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
            link.mav.system_time_send(LOCKSTEP_EPOCH_US + 1000 * t_ms, t_ms)

        def acked() -> bool:
            for link in self.net.links.values():
                msg = link.latest.get("SYSTEM_TIME")
                if msg is None or msg.time_boot_ms < t_ms:
                    return False
            return True

        if not self.net.wait_for(acked, self.cfg.lockstep_timeout, poll_interval=0.0005):
            late = [
                f"vehicle {s} at {link.url}"
                for s, link in self.net.links.items()
                if "SYSTEM_TIME" not in link.latest
            ]
            raise StationStop("vehicle_lost", f"no lockstep acknowledgement from {', '.join(late)}")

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
        return self._fleet_placement.measure([links[s].latest for s in self.order])

    def mission_time(self, sysid: int, m: Measurement) -> float:
        return m.time - self.t0.get(sysid, m.time)

    def _fleet_measurement(self, meas: Mapping[int, Measurement]) -> FleetMeasurement:
        """meas as arrays in graph order (a measurement of `measure` already is)."""
        if isinstance(meas, FleetMeasurement) and meas.agents == self.order:
            return meas
        imus = [self.net.links[s].latest.get("HIGHRES_IMU") for s in self.order]
        return FleetMeasurement.from_measurements(
            self.order, meas, [math.nan if i is None else -i.zacc for i in imus])

    def compute(self, meas: Mapping[int, Measurement]) -> dict[int, AgentSample]:
        """All agents' commands for one tick: the laws level by level from the leader, then the
        mapping, for the whole fleet at once (gcs.fleet, gcs.fleet_mapping)."""
        fm = self._fleet_measurement(meas)
        leader = self.order[0]
        t = self.mission_time(leader, fm[leader])  # followers' laws (23) need no time
        measured = None
        if self.cfg.neighbour_acceleration == "measured":
            measured = self._fleet_derivatives.value  # None until the first estimate
        cmd = self.fleet.command(t, fm.state, measured)
        targets = attitude_targets(cmd.r, cmd.r_dot, cmd.yaw, cmd.yaw_rate, self._hover(),
                                   self.cfg.mapping)
        self.fleet_targets = targets
        self.commands = AgentRows(self.order, cmd.command)
        self.targets = AgentRows(self.order, targets.target)
        s = fm.state
        # the law's error is the paper's (35)/(36), with the measured neighbour yaw
        reference = s.position - cmd.error
        euler = np.column_stack([fm.roll, fm.pitch, s.yaw])
        euler_d = np.column_stack([targets.roll, targets.pitch, targets.yaw])
        thrust = targets.thrust.tolist()
        return {
            sysid: AgentSample(
                position=s.position[k],
                velocity=s.velocity[k],
                euler=euler[k],
                euler_d=euler_d[k],
                reference=reference[k],
                error=cmd.error[k],
                r=cmd.r[k],
                thrust=thrust[k],
            )
            for k, sysid in enumerate(self.order)
        }

    def _hover(self) -> np.ndarray:
        """Every row's normalised hover thrust: the in-flight estimate or the parameter."""
        if self.cfg.hover_thrust == "estimate" and self.estimators:
            if self._fleet_hover is None:
                ests = [self.estimators[s] for s in self.order]
                self._fleet_hover = FleetHoverThrust([e.value for e in ests], ests[0].tau,
                                                     ests[0].g)
            return self._fleet_hover.value
        return np.array([self.hover[s] for s in self.order])

    def _update_estimates(self, meas: Mapping[int, Measurement]) -> None:
        """Filtered derivatives of every agent's telemetry (the "measured" neighbour option)
        and the hover-thrust estimates from the thrust last sent."""
        fm = self._fleet_measurement(meas)
        if self.cfg.neighbour_acceleration == "measured":
            self._fleet_derivatives.update(fm.state.velocity, fm.state.yaw_rate)
        if self.fleet_targets is not None and self.cfg.hover_thrust == "estimate":
            self._hover()  # the estimates start from the estimators' initial values
            if self._fleet_hover is not None:
                airborne = fm.state.position[:, 2] > 0.2
                self._fleet_hover.update(self.dt, self.fleet_targets.thrust,
                                         fm.specific_force_up, airborne)

    def send(self, idle: bool = False) -> None:
        """SET_ATTITUDE_TARGET to every vehicle (thrust 0 while not yet flying).

        Each setpoint is stamped with the vehicle time of the telemetry it was computed from
        (that vehicle's own clock), so that its receiver can tell sample spacing from link
        jitter."""
        for sysid, target in self.targets.items():
            link = self.net.links[sysid]
            lp = link.latest.get("LOCAL_POSITION_NED")
            q, rates = target.q, target.body_rates
            link.send_attitude_target(
                lp.time_boot_ms if lp is not None else 0,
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

    def run(self) -> dict[int, AgentSample]:
        """Fly the mission; raises StationStop on failsafe/loss, KeyboardInterrupt passes."""
        sysids = list(self.net.links)
        lockstep = self.cfg.clock == "lockstep"
        self.connect()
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
        for link in self.net.links.values():
            # judge the mode only from heartbeats sent after engaging
            link.latest.pop("HEARTBEAT", None)
        meas = self.measure()
        for sysid, m in meas.items():
            self.t0[sysid] = m.time
        samples = self.fly(meas, lockstep)
        self.end(lockstep)
        return samples

    def fly(self, meas: dict[int, Measurement], lockstep: bool) -> dict[int, AgentSample]:
        steps = round(self.cfg.duration * self.cfg.rate_hz)
        wall0 = time.monotonic()
        samples: dict[int, AgentSample] = {}
        for k in range(steps + 1):
            self._check_vehicles(lockstep)
            samples = self.compute(meas)
            t = self.mission_time(self.order[0], meas[self.order[0]])
            self.last_t = t
            if self.recorder is not None:
                self.recorder.log(t, samples)
            if self.progress is not None:
                worst = max(float(np.linalg.norm(s.error)) for s in samples.values())
                self.progress(Progress(t, time.monotonic() - wall0, worst, "fly"))
            if k == steps:
                break
            self.send()
            if lockstep:
                self._grant(self.grant_ms + self.dt_ms)
            else:
                self._wait_next_sample(meas)
            meas = self.measure()
            self._update_estimates(meas)
        return samples

    def _wait_next_sample(self, meas: dict[int, Measurement]) -> None:
        """Realtime: tick on the vehicles' own clocks. Wait until every vehicle's position is
        stamped at least one period after the one just used (each vehicle on its own clock),
        or for 3 periods of wall time at most (then fly with the freshest there is)."""
        due = {s: round(1000 * m.time) + self.dt_ms for s, m in meas.items()}

        def fresh() -> bool:
            for sysid, link in self.net.links.items():
                lp = link.latest.get("LOCAL_POSITION_NED")
                if lp is None or lp.time_boot_ms < due[sysid]:
                    return False
            return True

        self.net.wait_for(fresh, 3.0 * self.dt / self.cfg.speed, poll_interval=0.001)

    def _check_vehicles(self, lockstep: bool) -> None:
        for sysid, link in self.net.links.items():
            hb = link.latest.get("HEARTBEAT")
            if hb is not None and not self.profile.in_control_mode(hb):
                text = link.statustext[-1] if link.statustext else "mode changed"
                mode = self.profile.mode_name(hb.custom_mode)
                self.failsafes.append({"vehicle": sysid, "text": text, "mode": mode})
                raise StationStop(
                    "failsafe", f"vehicle {sysid} left the control mode for {mode}: {text}"
                )
            if hb is not None and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                raise StationStop("failsafe", f"vehicle {sysid} disarmed in flight")
            if not lockstep and link.last_heartbeat_wall is not None:
                age = time.monotonic() - link.last_heartbeat_wall
                if age > max(3.0 / self.cfg.speed, 1.5):
                    raise StationStop(
                        "vehicle_lost", f"vehicle {sysid} at {link.url}: no heartbeat"
                    )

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


def build_laws(
    graph: FormationGraph, leader_law: LeaderTracking, follower_gains: dict[int, object]
) -> dict[int, Law]:
    """The paper's laws per agent: (17) for the leader, (23) per edge for followers."""
    laws: dict[int, Law] = {graph.leader: leader_law}
    for i in graph.vertices:
        if i == graph.leader:
            continue
        labels = {j: graph.labels[(j, i)] for j in graph.neighbours(i)}
        laws[i] = FollowerFormation(labels, follower_gains[i])  # type: ignore[arg-type]
    return laws


def wrap(angle: float) -> float:
    """Angle to [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi
