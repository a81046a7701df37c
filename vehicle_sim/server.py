"""The vehicle_sim process: N vehicles, their sockets, one loop.

One poll watches every vehicle's socket (:mod:`vehicle_sim.fleet_sockets`). The loop
alternates between handling whatever datagrams have arrived (at the current vehicle time) and
advancing the batched physics (:class:`BatchPhysics`) step by step to the time the clock
allows, emitting each step's due telemetry stamped with that step's time
(:mod:`vehicle_sim.emitter`). Per-vehicle Python runs only for MAVLink I/O and the autopilot's
timers (every ``TICK_S`` of vehicle time), never inside the physics step; the steps between two
such events run as one batch (:meth:`BatchPhysics.step_many`). What a vehicle sends at one step
(telemetry, notices, the lockstep acknowledgement), or in answer to one datagram, leaves as one
datagram (:meth:`OnboardLink.flush`).

Lockstep (:mod:`vehicle_sim.grants`): physics runs to the smallest grant over the vehicles (no
socket is read while it runs, so the run depends only on what arrived before the grants); when
a vehicle reaches a grant it sends, after the telemetry due at that step, one
SYSTEM_TIME(time_boot_ms = T). Before the first grant each vehicle sends a HEARTBEAT every wall
second so it can be discovered; the first grant restarts every vehicle's MAVLink sequence at 0,
so the bytes from then on depend only on the grants and commands.
"""

from __future__ import annotations

import signal
import sys
import time
from functools import partial
from types import FrameType

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavwire.jit_cache import load_numba_numpy
from mavwire.scheduling import ordinary_priority
from mavwire.signing import counts
from mavwire.spin import Spinner
from vehicle_sim.airframes import airframe
from vehicle_sim.autopilot import Autopilot
from vehicle_sim.batch import BatchPhysics
from vehicle_sim.body import VehicleParams
from vehicle_sim.clock import (
    LockstepClock,
    RealtimeClock,
    StepTime,
    prepare_realtime,
)
from vehicle_sim.emitter import TelemetryEmitter
from vehicle_sim.errors import UsageError
from vehicle_sim.fleet_sockets import FleetSockets
from vehicle_sim.grants import LockstepGrants
from vehicle_sim.link import GcsOutput, OnboardLink
from vehicle_sim.origins import VehicleOrigins
from vehicle_sim.param_effects import ParamEffects
from vehicle_sim.param_table import ParamTable, default_specs
from vehicle_sim.sensors import SensorModel
from vehicle_sim.setpoints import setpoint_time
from vehicle_sim.sim_config import DEFAULT_GCS_PORT, SimConfig
from vehicle_sim.telemetry import StreamSchedule
from vehicle_sim.world import WorldConfig

TICK_S = 0.02
"""Autopilot timer period, s of vehicle time (offboard loss, auto-disarm are this exact)."""
DISCOVERY_HEARTBEAT_WALL_S = 0.02
"""Lockstep, before the first grant: wall s between HEARTBEATs. The station opens its sockets
once the simulator is ready, so the first one is often lost; at 1 s every lockstep start
waited a second for the next, at 0.1 s 50-110 ms (the paper mission)."""
MAX_STEPS_PER_PASS = 25
"""Realtime: physics steps run before the sockets are looked at again (bounds the latency)."""
LAG_WARNING_S = 0.5
"""Realtime: warn (once) when vehicle time falls this far behind the clock, s."""


class Simulation:
    """Owns the fleet, the links and the loop; answers what the links ask (a ``World``)."""

    def __init__(self, config: SimConfig, vehicle: VehicleParams | None = None) -> None:
        self.config = config
        n = config.count
        self.n = n
        self.steps = StepTime(config.physics_rate)
        self.lockstep = config.clock == "lockstep"
        self.k = 0
        sysids = list(config.sysids) or list(range(1, n + 1))
        spawn = np.array(config.spawn if config.spawn else
                         [(0.0, 2.0 * i, 0.0, 0.0) for i in range(n)], dtype=float)
        try:
            base = vehicle or airframe(config.airframe)
        except ValueError as e:
            raise UsageError(f"--airframe: {e}") from None
        self.effects = ParamEffects(base, config.params)
        try:
            self.effects.check_boot(default_specs(base, sysids[0]))
        except ValueError as e:
            raise UsageError(str(e)) from None
        self.physics = BatchPhysics(self.effects.vehicle, n, config.physics_rate)
        self.physics.fleet.reset(slice(None), spawn[:, :3], np.radians(spawn[:, 3]))
        self.world = config.world or WorldConfig()
        self.physics.apply_world(self.world)
        self.origins = VehicleOrigins(config.home, spawn[:, :3], config.distinct_origins)
        self.schedule = StreamSchedule(n, self.steps)
        self.clock: LockstepClock | RealtimeClock = (
            LockstepClock(self.steps, n) if self.lockstep
            else RealtimeClock(self.steps, config.speed))
        self.grants: LockstepGrants | None = None
        """The lockstep grants, None in real time."""
        if isinstance(self.clock, LockstepClock):
            self.grants = LockstepGrants(self.clock, n)
        self.links: list[OnboardLink] = []
        gcs_port = config.gcs_port
        self.gcs_port = (0 if self.lockstep else DEFAULT_GCS_PORT) if gcs_port is None else gcs_port
        """The ground-control output's port, 0 when off."""
        self._sysids = sysids
        self._sockets = FleetSockets()
        self._stop = False
        self._tick_every = self.steps.steps_in_seconds(TICK_S)
        self._unix_t0_us = int(time.time() * 1e6)
        self.telemetry = TelemetryEmitter(self.physics, self.origins, self.steps, self.schedule,
                                          self.links, sysids, self.grants,
                                          config.signing_key is not None, self._unix_t0_us)
        if self.world.sensors.enabled:
            # the reports become an estimator's; the truth streams beside them as SIM_STATE
            sensors = SensorModel(self.world.sensors, n, self.world.seed)
            self.telemetry.sensors = sensors
            if self.world.sensors.flies_attitude_error:
                # the attitude loops close on the reported attitude (vehicle_sim.sensors)
                self.physics.estimate_error = sensors.flown_error
            lpn = self.schedule.interval_us(0, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
            for i in range(n):
                self.schedule.set_interval_us(i, mavlink.MAVLINK_MSG_ID_SIM_STATE, lpn, 0)

    # -- setup -------------------------------------------------------------------------------
    def open(self, warm_up: bool = True) -> None:
        """Bind every vehicle's socket(s); a port in use raises UsageError naming host:port.
        With ``warm_up`` the compiled code is loaded too (`_warm_up`)."""
        host = self.config.host
        sockets = self._sockets
        for i in range(self.n):
            sock = sockets.bind(host, self.config.listen_base + i)
            target = (host, self.config.target_base + i)
            params = ParamTable(default_specs(self.effects.base, self._sysids[i]))
            link = OnboardLink(i, self._sysids[i], sock, target, params, self._autopilot_for,
                               self)
            params.live["SIM_RX_BAD"] = partial(_rejected, link)
            for name in SIGNING_COUNTERS:
                params.live[name] = partial(_signing_refused, link, name)
            self.effects.attach(i, params, self.physics)
            if self.config.signing_key is not None:
                # Lockstep: timestamps follow the master's clock (first grant), not the wall.
                start = 0 if self.lockstep else self._unix_t0_us
                link.enable_signing(self.config.signing_key, start)
            self.links.append(link)
            sockets.watch(sock, link)
            if self.gcs_port:
                base = self.config.gcs_listen_base
                gcs_sock = sockets.bind(host, base + i if base else 0)
                link.gcs = GcsOutput(link, gcs_sock, (host, self.gcs_port))
                sockets.watch(gcs_sock, link.gcs)
        if warm_up:
            self._warm_up()

    def _warm_up(self) -> None:
        """Load the compiled physics and telemetry code before the clock starts (a load
        after it would put vehicle time behind by the load time, then catch up in a burst);
        in real time both forms of the physics' kernel (`BatchPhysics.warm_up`)."""
        self.warm_up_physics(both_forms=not self.lockstep)
        self.warm_up_telemetry()

    def warm_up_physics(self, both_forms: bool = False) -> None:
        """`_warm_up`'s first part: the physics and the streams' schedule (on a cold cache
        `vehicle_sim.compile_ahead` compiles the second part in a helper meanwhile);
        ``both_forms``: the physics' kernel in both its forms (`BatchPhysics.warm_up`)."""
        load_numba_numpy()  # without scipy.linalg: a third of a second a start
        self.physics.warm_up(both_forms)
        self.telemetry.schedule.warm_up()

    def warm_up_telemetry(self) -> None:
        """`_warm_up`'s second part: the telemetry's conversions and framing."""
        load_numba_numpy()
        self.telemetry.warm_up()

    def _autopilot_for(self, link: OnboardLink) -> Autopilot:
        i = link.index
        return Autopilot(link.params, link.statustext,
                         lambda landing: self.physics.capture_hold(i, landing),
                         lambda height: self.physics.capture_takeoff(i, height))

    def close(self) -> None:
        self._sockets.close()
        self.links.clear()

    def install_signal_handlers(self) -> None:
        """SIGINT/SIGTERM end the loop cleanly (the wake-up socket interrupts select)."""
        signal.set_wakeup_fd(self._sockets.wake_fd(), warn_on_full_buffer=False)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self._stop = True

    def stop(self) -> None:
        self._stop = True

    # -- World (what links ask) ----------------------------------------------------------------
    def step(self) -> int:
        return self.k

    def now(self) -> float:
        return self.steps.seconds(self.k)

    def landed(self, i: int) -> bool:
        return bool(self.physics.fleet.landed[i])

    def accept_setpoint(self, i: int, q: list[float], rates: list[float] | None,
                        thrust: float, time_boot_ms: int) -> bool:
        setpoints = self.physics.setpoints
        t, stamped = setpoint_time(time_boot_ms, self.k, self.steps.rate_hz,
                                   bool(setpoints.use_stamp[i]))
        return setpoints.update(i, t, q, rates, thrust, stamped, self.k / self.steps.rate_hz)

    def grant(self, i: int, t_ms: int, unix_us: int) -> None:
        assert self.grants is not None
        if not self.grants.started:
            # The deterministic part of the run starts here: sequences restart at 0.
            for link in self.links:
                link.codec.seq = 0
                link.signing_clock(unix_us)
        self.grants.grant(i, t_ms, unix_us)

    def message(self, i: int, msg_id: int) -> mavlink.MAVLink_message | None:
        """A requested message, from the state at the current step."""
        return self.telemetry.message(i, msg_id, self.k)

    def autopilot_changed(self, i: int) -> None:
        ap = self.links[i].autopilot
        was_active = self.physics.flies_setpoints[i] or self.physics.holds[i]
        self.physics.flies_setpoints[i] = ap.flies_setpoints
        self.physics.holds[i] = ap.holds
        if ap.armed and not was_active:
            self.physics.rate_pid.reset(i)  # a fresh integrator for every flight

    # -- timers --------------------------------------------------------------------------------
    def _tick_autopilots(self) -> None:
        t = self.now()
        landed = self.physics.fleet.landed.tolist()
        for link in self.links:
            ap = link.autopilot
            before = (ap.armed, ap.mode, ap.failsafe)
            ap.tick(t, landed[link.index])
            if (ap.armed, ap.mode, ap.failsafe) != before:
                self.autopilot_changed(link.index)
                link.flush_notices()

    # -- loop ----------------------------------------------------------------------------------
    def _next_event(self) -> int:
        """The next step at which something besides physics happens: an autopilot tick, a
        telemetry message, a lockstep acknowledgement."""
        nxt = (self.k // self._tick_every + 1) * self._tick_every
        due = self.schedule.next_step()
        if due is not None:
            nxt = min(nxt, max(due, self.k + 1))
        if self.grants is not None and self.grants.next_ack is not None:
            nxt = min(nxt, max(self.grants.next_ack, self.k + 1))
        return nxt

    def _advance(self, target: int) -> None:
        """Run the physics from the current step to ``target``, with telemetry and timers;
        the steps between two events run as one batch (compiled where it covers the fleet)."""
        while self.k < target and not self._stop:
            nxt = min(target, self._next_event())
            self.physics.step_many(self.k, nxt - self.k)
            self.k = nxt
            if self.k % self._tick_every == 0:
                self._tick_autopilots()
            self.telemetry.emit_due(self.k)
            if self.grants is not None:
                self.grants.send_acks(self.k, self.links)
            self._flush()

    def _flush(self) -> None:
        """Send what every vehicle queued at this step (one datagram per vehicle)."""
        for link in self.links:
            link.flush()

    def run(self) -> None:
        """Loop until stopped (signal or :meth:`stop`)."""
        if self.lockstep:
            self._run_lockstep()
        else:
            self._run_realtime()

    def _run_realtime(self) -> None:
        clock = self.clock
        assert isinstance(clock, RealtimeClock)
        prepare_realtime()
        clock.start()
        self.telemetry.emit_due(self.k)
        self._flush()
        lag_steps = self.steps.steps_in_seconds(LAG_WARNING_S)
        warned = False
        while not self._stop:
            due = clock.due_step()
            if due - self.k > lag_steps and not warned:
                warned = True
                print(f"vehicle_sim: running {LAG_WARNING_S:g} s behind real time: "
                      f"{self.n} vehicles at x{self.config.speed:g} need more CPU than this "
                      "process gets", file=sys.stderr, flush=True)
                ordinary_priority()
            if self.k < due:
                self._advance(min(due, self.k + MAX_STEPS_PER_PASS))
                self._sockets.poll(0.0)
            else:
                # Sleep until the next step where something is sent or timed, or until a
                # datagram arrives; the steps in between then run as one batch. A datagram is
                # handled at the step its arrival falls in (the physics first catches up to
                # it), not at the last step run, up to an event period earlier: the physics
                # flies the old setpoint until the new one has arrived.
                if self._sockets.wait(max(0.0, clock.wall_until(self._next_event()))):
                    due = clock.due_step()
                    if self.k < due:
                        self._advance(min(due, self.k + MAX_STEPS_PER_PASS))
                self._sockets.poll(0.0)

    def _run_lockstep(self) -> None:
        grants = self.grants
        assert grants is not None
        clock = grants.clock
        spinner = Spinner()  # the station answers within a small fleet's turn
        next_beat = time.monotonic()
        while not self._stop:
            if not clock.started:
                now = time.monotonic()
                if now >= next_beat:
                    self.telemetry.heartbeats(self.k)
                    self._flush()
                    next_beat = now + DISCOVERY_HEARTBEAT_WALL_S
                self._sockets.poll(max(0.0, next_beat - time.monotonic()))
                if clock.started:
                    # The telemetry of t = 0 comes with the first grant, in a datagram of its
                    # own: the acks of grants that arrive now or later then travel alone
                    # whatever the timing, so the datagrams are as reproducible as the bytes.
                    self.telemetry.emit_due(self.k, acks=False)
                    self._flush()
                    grants.send_acks(self.k, self.links)
                    self._flush()
                continue
            target = clock.due_step()
            if self.k < target:
                self._advance(target)
            else:
                grants.send_acks(self.k, self.links)
                self._flush()
                # Run on as soon as every grant is in: the run depends only on what arrived
                # before the grants, and a further look would find the sockets empty (the
                # master waits for the acknowledgements), a system call on every tick.
                self._sockets.poll(0.5, until=lambda: clock.due_step() > self.k,
                                   spinner=spinner)

    # -- end -----------------------------------------------------------------------------------
    def rejected_summary(self) -> str:
        """One line: rejected input by class, over all vehicles."""
        tot = [sum(link.rx.as_tuple()[c] for link in self.links) for c in range(4)]
        line = (f"vehicle_sim: rejected input: {tot[0]} garbage/bad-CRC/unsigned, "
                f"{tot[1]} wrong target, "
                f"{tot[2]} bad setpoints, {tot[3]} unknown commands/params")
        if self.config.signing_key is not None:
            signing = [counts(link.codec) for link in self.links]
            line += (f"; signing: {sum(c.unsigned for c in signing)} unsigned, "
                     f"{sum(c.bad_signature for c in signing)} bad signatures, "
                     f"{sum(c.replayed + c.stale for c in signing)} replayed or stale")
        return line


SIGNING_COUNTERS = ("SIM_RX_UNSIGNED", "SIM_RX_BADSIG", "SIM_RX_REPLAY")
"""Read-only parameters with a signed link's refusals by cause (zero without a key)."""


def _signing_refused(link: OnboardLink, name: str) -> int:
    """One of `SIGNING_COUNTERS` of ``link`` (mavwire.signing.SigningCounts)."""
    c = counts(link.codec)
    return {"SIM_RX_UNSIGNED": c.unsigned, "SIM_RX_BADSIG": c.bad_signature,
            "SIM_RX_REPLAY": c.replayed + c.stale}[name]


def _rejected(link: OnboardLink) -> int:
    """SIM_RX_BAD of ``link``: its rejected input so far, all classes."""
    return link.rx.total
