"""The vehicle_sim process: N vehicles, their sockets, one loop.

One selector watches every vehicle's socket. The loop alternates between handling whatever
datagrams have arrived (at the current vehicle time) and advancing the batched physics
(:class:`BatchPhysics`) step by step to the time the clock allows, emitting each step's due
telemetry stamped with that step's time. Per-vehicle Python runs only for MAVLink I/O and the
autopilot's timers (every ``TICK_S`` of vehicle time), never inside the physics step; the steps
between two such events run as one batch (:meth:`BatchPhysics.step_many`). What a vehicle
sends at one step (telemetry, notices, the lockstep acknowledgement), or in answer to one
datagram, leaves as one datagram (:meth:`VehicleLink.flush`).

Lockstep: physics runs to the smallest grant over the vehicles (no socket is read while it
runs, so the run depends only on what arrived before the grants); when a vehicle reaches a
grant it sends, after the telemetry due at that step, one SYSTEM_TIME(time_boot_ms = T). Before
the first grant each vehicle sends a HEARTBEAT every wall second so it can be discovered; the
first grant restarts every vehicle's MAVLink sequence at 0, so the bytes from then on depend
only on the grants and commands.
"""

from __future__ import annotations

import errno
import os
import selectors
import signal
import socket
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

os.environ["MAVLINK20"] = "1"

import contextlib

from pymavlink.dialects.v20 import common as mavlink

from mavwire.codec import encoder
from vehicle_sim.autopilot import Autopilot
from vehicle_sim.batch import BatchPhysics
from vehicle_sim.clock import (
    LockstepClock,
    RealtimeClock,
    StepTime,
    ordinary_priority,
    prepare_realtime,
)
from vehicle_sim.fleet_frames import ACK_BIT, HOT_IDS
from vehicle_sim.link import COMPONENT_ID, GcsOutput, VehicleLink
from vehicle_sim.messages import BUILDERS
from vehicle_sim.origins import DEFAULT_HOME, VehicleOrigins
from vehicle_sim.param_effects import ParamEffects
from vehicle_sim.parameters import ParamTable, default_specs
from vehicle_sim.params import VehicleParams
from vehicle_sim.setpoints import setpoint_time
from vehicle_sim.snapshot import Snapshot
from vehicle_sim.telemetry import HOT_FIRST, HOT_LAST, STREAM_IDS, StreamSchedule

M = mavlink
SYSTEM_TIME = M.MAVLINK_MSG_ID_SYSTEM_TIME
HEARTBEAT = M.MAVLINK_MSG_ID_HEARTBEAT
POPCOUNT = [bin(b).count("1") for b in range(1 << (ACK_BIT + 1))]
"""Frames in a compiled block, by its due bits."""
EXT_BIT = 1 << HOT_IDS.index(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE)
ACK = 1 << ACK_BIT
TICK_S = 0.02
"""Autopilot timer period, s of vehicle time (offboard loss, auto-disarm are this exact)."""
DISCOVERY_HEARTBEAT_WALL_S = 1.0
MAX_STEPS_PER_PASS = 25
"""Realtime: physics steps run before the sockets are looked at again (bounds the latency)."""
LAG_WARNING_S = 0.5
"""Realtime: warn (once) when vehicle time falls this far behind the clock, s."""
RECV_BYTES = 4096
MAX_POLL_ROUNDS = 32
"""Datagrams read from one socket before the loop runs the clock again (bounds the latency a
flood of input can add)."""


DEFAULT_GCS_PORT = 14550
"""Where PX4 SITL's GCS link sends (QGroundControl listens there)."""


class UsageError(Exception):
    """A configuration a user can get wrong (one line, exit code 2)."""


@dataclass
class SimConfig:
    """Everything the process needs; CLI options map one to one."""

    count: int = 1
    sysids: Sequence[int] = ()
    host: str = "127.0.0.1"
    listen_base: int = 14580
    target_base: int = 14540
    spawn: Sequence[tuple[float, float, float, float]] = ()
    """Per vehicle (north, east, down m, yaw deg) NED, relative to the home."""
    home: tuple[float, float, float] = DEFAULT_HOME
    distinct_origins: bool = False
    params: dict[str, float] = field(default_factory=dict)
    physics_rate: int = 500
    clock: str = "realtime"
    speed: float = 1.0
    quiet: bool = False
    signing_key: bytes | None = None
    """MAVLink 2 signing secret (32 bytes), or None for unsigned operation."""
    gcs_port: int | None = None
    """Ground-control output: every vehicle also sends to host:gcs_port (PX4 SITL's GCS link);
    0 turns it off. None (the default): ``DEFAULT_GCS_PORT`` in real time, as PX4 SITL (which
    always runs in real time), off in lockstep, where the fleet runs many times faster than a
    watcher could follow and the second copy of every datagram costs (about 17 % more
    simulator CPU at 100 vehicles; no measurable share in real time)."""
    gcs_listen_base: int = 0
    """Port vehicle i's ground-control socket binds, base + i (PX4 uses 18570 + i); 0 (the
    default) lets the system pick free ones, so that simulators side by side never collide
    (a ground-control station answers to wherever the datagrams come from)."""


class Simulation:
    """Owns the fleet, the links and the loop."""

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
        base = vehicle or VehicleParams()
        self.effects = ParamEffects(base, config.params)
        try:
            self.effects.check_boot(default_specs(base, sysids[0]))
        except ValueError as e:
            raise UsageError(str(e)) from None
        self.physics = BatchPhysics(self.effects.vehicle, n, config.physics_rate)
        self.physics.fleet.reset(slice(None), spawn[:, :3], np.radians(spawn[:, 3]))
        self.origins = VehicleOrigins(config.home, spawn[:, :3], config.distinct_origins)
        self.schedule = StreamSchedule(n, self.steps)
        self.clock: LockstepClock | RealtimeClock = (
            LockstepClock(self.steps, n) if self.lockstep
            else RealtimeClock(self.steps, config.speed))
        self.links: list[VehicleLink] = []
        gcs_port = config.gcs_port
        self.gcs_port = (0 if self.lockstep else DEFAULT_GCS_PORT) if gcs_port is None else gcs_port
        """The ground-control output's port, 0 when off."""
        self._sysids = sysids
        self._selector = selectors.DefaultSelector()
        self._stop = False
        self._wake_r, self._wake_w = socket.socketpair()
        self._tick_every = self.steps.steps_in_seconds(TICK_S)
        self._next_ack = None  # lockstep: smallest pending grant step, or None
        self._snapshot: Snapshot | None = None
        self._unix_t0_us = int(time.time() * 1e6)
        self._last_grant_unix: list[int] = [0] * n
        self._restarted = False

    # -- setup -------------------------------------------------------------------------------
    def _bind(self, host: str, port: int) -> socket.socket:
        """A non-blocking UDP socket bound to host:port; a port in use raises UsageError
        naming host:port (after closing everything opened so far)."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((host, port))
        except OSError as e:
            sock.close()
            self.close()
            what = "address already in use" if e.errno == errno.EADDRINUSE else e.strerror
            raise UsageError(f"cannot bind UDP {host}:{port}: {what}") from None
        sock.setblocking(False)
        return sock

    def open(self) -> None:
        """Bind every vehicle's socket(s); a port in use raises UsageError naming host:port."""
        host = self.config.host
        for i in range(self.n):
            sock = self._bind(host, self.config.listen_base + i)
            target = (host, self.config.target_base + i)
            params = ParamTable(default_specs(self.effects.base, self._sysids[i]))
            link = VehicleLink(i, self._sysids[i], sock, target, params, self._autopilot_for,
                               self)
            params.live["SIM_RX_BAD"] = lambda link=link: link.rx.total
            self.effects.attach(i, params, self.physics)
            if self.config.signing_key is not None:
                # Lockstep: timestamps follow the master's clock (first grant), not the wall.
                start = 0 if self.lockstep else self._unix_t0_us
                link.enable_signing(self.config.signing_key, start)
            self.links.append(link)
            self._selector.register(sock, selectors.EVENT_READ, link)
            if self.gcs_port:
                base = self.config.gcs_listen_base
                gcs_sock = self._bind(host, base + i if base else 0)
                link.gcs = GcsOutput(link, gcs_sock, (host, self.gcs_port))
                self._selector.register(gcs_sock, selectors.EVENT_READ, link.gcs)
        self._selector.register(self._wake_r, selectors.EVENT_READ, None)
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._warm_up()

    def _warm_up(self) -> None:
        """Load the compiled physics and telemetry code before the clock starts (a load
        after it would put vehicle time behind by the load time, then catch up in a burst)."""
        self.physics.warm_up()
        self.schedule.warm_up()
        snap = self._current_snapshot()
        _ = snap.euler, snap.target_quaternion, snap.geodetic
        snap.hot_blocks([(1 << (ACK_BIT + 1)) - 1] * self.n, [0] * self.n, self._sysids,
                        COMPONENT_ID, [0] * self.n)
        self._snapshot = None

    def _autopilot_for(self, link: VehicleLink) -> Autopilot:
        i = link.index
        return Autopilot(link.params, link.statustext,
                         lambda landing: self.physics.capture_hold(i, landing),
                         lambda height: self.physics.capture_takeoff(i, height))

    def close(self) -> None:
        for link in self.links:
            for sock in (link.sock, link.gcs.sock if link.gcs is not None else None):
                if sock is not None:
                    self._selector.unregister(sock)
                    sock.close()
        self.links = []

    def install_signal_handlers(self) -> None:
        """SIGINT/SIGTERM end the loop cleanly (the wake-up socket interrupts select)."""
        signal.set_wakeup_fd(self._wake_w.fileno(), warn_on_full_buffer=False)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame: Any) -> None:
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
        t, stamped = setpoint_time(time_boot_ms, self.k, self.steps.rate_hz)
        return self.physics.setpoints.update(i, t, q, rates, thrust, stamped)

    def grant(self, i: int, t_ms: int, unix_us: int) -> None:
        assert isinstance(self.clock, LockstepClock)
        if not self.clock.started:
            # The deterministic part of the run starts here: sequences restart at 0.
            for link in self.links:
                link.codec.seq = 0
                link.signing_clock(unix_us)
        k = self.clock.grant(i, t_ms)
        self._last_grant_unix[i] = unix_us
        if self._next_ack is None or k < self._next_ack:
            self._next_ack = k

    def message(self, i: int, msg_id: int) -> mavlink.MAVLink_message | None:
        """A requested message, from the state at the current step."""
        if msg_id == M.MAVLINK_MSG_ID_SYSTEM_TIME:
            fields = self._system_time(i, self.steps.millis(self.k))
        else:
            builder = BUILDERS.get(msg_id)
            if builder is None:
                return None
            fields = builder(self._current_snapshot(), i, self.links[i])
        return encoder(msg_id).message(fields)

    def autopilot_changed(self, i: int) -> None:
        ap = self.links[i].autopilot
        was_active = self.physics.flies_setpoints[i] or self.physics.holds[i]
        self.physics.flies_setpoints[i] = ap.flies_setpoints
        self.physics.holds[i] = ap.holds
        if ap.armed and not was_active:
            self.physics.rate_pid.reset(i)  # a fresh integrator for every flight

    # -- telemetry -----------------------------------------------------------------------------
    def _current_snapshot(self) -> Snapshot:
        if self._snapshot is None or self._snapshot.k != self.k:
            f = self.physics.fleet
            self._snapshot = Snapshot(self.k, self.steps, f.position, f.velocity, f.quaternion,
                                      f.rates, f.specific_force, f.landed, self.origins,
                                      self.physics.command)
        return self._snapshot

    def _system_time(self, i: int, t_ms: int) -> tuple[int, int]:
        """SYSTEM_TIME's fields (time_unix_usec, time_boot_ms) of vehicle ``i``."""
        if self.lockstep:
            unix = self._last_grant_unix[i]
        else:
            unix = self._unix_t0_us + self.steps.micros(self.k)
        return unix, t_ms

    def _emit_due(self, acks: bool = True) -> None:
        """Queue the telemetry due at the current step and, in lockstep with ``acks``, the
        acknowledgements of the grants it reaches: the streams ``HOT_IDS`` of the fleet (and a
        vehicle's acknowledgement, when nothing else follows them) framed in one compiled pass
        as one block per vehicle, the others one by one; each vehicle's in stream order, its
        acknowledgements last. Signed links frame everything through pymavlink."""
        if self.config.signing_key is not None:
            self._emit_each()
            return
        split = self.schedule.due_split(self.k, SYSTEM_TIME if self.lockstep else None)
        if split is None:
            return
        cold, hot, before, any_bits = split
        unix = self._last_grant_unix
        folded: list[int] | None = None
        late: dict[int, list[int]] = {}  # acknowledgements that go after the vehicle's frames
        if acks and self.lockstep and self._next_ack is not None and self._next_ack <= self.k:
            assert isinstance(self.clock, LockstepClock)
            reached, self._next_ack = self.clock.reached_all(self.k)
            if reached:
                streams = len(STREAM_IDS)
                after = {f // streams for f in cold if f % streams > HOT_LAST}
                single = len({i for i, _ in reached}) == len(reached)
                folded = [0] * self.n
                for i, t_ms in reached:
                    # The acknowledgement rides in the block when it is the vehicle's last
                    # frame (and its time fits the block's float64 field values exactly).
                    if single and i not in after and unix[i] < 2**53:
                        folded[i] = t_ms
                        hot[i] |= ACK
                        any_bits |= ACK
                    else:
                        late.setdefault(i, []).append(t_ms)
        snap = self._current_snapshot()
        links = self.links
        data, ends = b"", []
        if any_bits:
            seq0 = [link.codec.seq + b for link, b in zip(links, before, strict=True)]
            states = None
            if any_bits & EXT_BIT:
                landed = snap.landed
                states = [link.autopilot.landed_state(landed[i]) if hot[i] & EXT_BIT else 0
                          for i, link in enumerate(links)]
            data, ends = snap.hot_blocks(hot, seq0, self._sysids, COMPONENT_ID, states,
                                         None if folded is None else (unix, folded))
        if not cold and not late:
            for i, bits in enumerate(hot):
                if bits:
                    links[i].queue_block(data[ends[i]:ends[i + 1]], POPCOUNT[bits])
            return
        streams = len(STREAM_IDS)
        c, n_cold = 0, len(cold)
        for i, bits in enumerate(hot):
            block_at = i * streams + HOT_FIRST
            while c < n_cold and cold[c] < block_at:
                self._send_stream(snap, cold[c])
                c += 1
            if bits:
                links[i].queue_block(data[ends[i]:ends[i + 1]], POPCOUNT[bits])
            next_vehicle = (i + 1) * streams
            while c < n_cold and cold[c] < next_vehicle:
                self._send_stream(snap, cold[c])
                c += 1
            for t_ms in late.get(i, ()):
                links[i].send_fields(SYSTEM_TIME, (unix[i], t_ms))

    def _send_stream(self, snap: Snapshot, flat: int) -> None:
        """Queue the message of stream ``flat`` (vehicle * S + stream column) from ``snap``."""
        i, col = divmod(flat, len(STREAM_IDS))
        msg_id = STREAM_IDS[col]
        link = self.links[i]
        if msg_id == SYSTEM_TIME:
            link.send_fields(SYSTEM_TIME, self._system_time(i, snap.time_boot_ms))
        else:
            link.send_fields(msg_id, BUILDERS[msg_id](snap, i, link))

    def _emit_each(self) -> None:
        """:meth:`_emit_due` message by message (what signed links need)."""
        due = self.schedule.due(self.k)
        if not due:
            return
        snap = self._current_snapshot()
        links = self.links
        for i, msg_id in due:
            if msg_id == SYSTEM_TIME:
                if not self.lockstep:
                    links[i].send_fields(SYSTEM_TIME, self._system_time(i, snap.time_boot_ms))
                continue
            link = links[i]
            link.send_fields(msg_id, BUILDERS[msg_id](snap, i, link))

    def _send_acks(self) -> None:
        """Lockstep: SYSTEM_TIME(T) for every grant reached at the current step."""
        if self._next_ack is None or self._next_ack > self.k:
            return
        assert isinstance(self.clock, LockstepClock)
        reached, self._next_ack = self.clock.reached_all(self.k)
        links, unix = self.links, self._last_grant_unix
        for i, t_ms in reached:
            links[i].send_fields(SYSTEM_TIME, (unix[i], t_ms))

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
        if self._next_ack is not None:
            nxt = min(nxt, max(self._next_ack, self.k + 1))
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
            self._emit_due()
            if self.lockstep:
                self._send_acks()
            self._flush()

    def _flush(self) -> None:
        """Send what every vehicle queued at this step (one datagram per vehicle)."""
        for link in self.links:
            link.flush()

    def _poll(self, timeout: float) -> None:
        """Handle what arrives within ``timeout`` s: in rounds of one datagram from each ready
        socket (a round's readiness is one system call for all of them, where draining each
        socket costs a failing read), until none is left or ``MAX_POLL_ROUNDS``."""
        select = self._selector.select
        ready = select(timeout)
        rounds = 0
        while ready:
            for key, _ in ready:
                link = key.data
                if link is None:
                    with contextlib.suppress(OSError):
                        self._wake_r.recv(512)
                    continue
                try:
                    data = key.fileobj.recv(RECV_BYTES)  # type: ignore[union-attr]
                except OSError:
                    # Nothing after all, or an ICMP port unreachable from an earlier send
                    # (not input): the next round reads on.
                    continue
                link.receive(data)
            rounds += 1
            if rounds == MAX_POLL_ROUNDS:
                return
            ready = select(0.0)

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
        self._emit_due()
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
                self._poll(0.0)
            else:
                # Sleep until the next step where something is sent or timed, or until a
                # datagram arrives; the steps in between then run as one batch. A datagram is
                # handled at the step its arrival falls in (the physics first catches up to
                # it), not at the last step run, up to an event period earlier: the physics
                # flies the old setpoint until the new one has arrived.
                if self._selector.select(max(0.0, clock.wall_until(self._next_event()))):
                    due = clock.due_step()
                    if self.k < due:
                        self._advance(min(due, self.k + MAX_STEPS_PER_PASS))
                self._poll(0.0)

    def _run_lockstep(self) -> None:
        clock = self.clock
        assert isinstance(clock, LockstepClock)
        next_beat = time.monotonic()
        while not self._stop:
            if not clock.started:
                now = time.monotonic()
                if now >= next_beat:
                    for link in self.links:
                        link.send_fields(HEARTBEAT, BUILDERS[HEARTBEAT](
                            self._current_snapshot(), link.index, link))
                    self._flush()
                    next_beat = now + DISCOVERY_HEARTBEAT_WALL_S
                self._poll(max(0.0, next_beat - time.monotonic()))
                if clock.started:
                    # The telemetry of t = 0 comes with the first grant, in a datagram of its
                    # own: the acks of grants that arrive now or later then travel alone
                    # whatever the timing, so the datagrams are as reproducible as the bytes.
                    self._emit_due(acks=False)
                    self._flush()
                    self._send_acks()
                    self._flush()
                continue
            target = clock.due_step()
            if self.k < target:
                self._advance(target)
            else:
                self._send_acks()
                self._flush()
                self._poll(0.5)

    # -- end -----------------------------------------------------------------------------------
    def rejected_summary(self) -> str:
        """One line: rejected input by class, over all vehicles."""
        tot = [sum(link.rx.as_tuple()[c] for link in self.links) for c in range(4)]
        return (f"vehicle_sim: rejected input: {tot[0]} garbage/bad-CRC/unsigned, "
                f"{tot[1]} wrong target, "
                f"{tot[2]} bad setpoints, {tot[3]} unknown commands/params")
