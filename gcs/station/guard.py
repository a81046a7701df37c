"""The station's watch over its vehicles in flight: silence turned into losses (the mission's
``safety.vehicle_timeout_s`` and ``leader_loss``, `gcs.safety.loss_policy`), the keep-out limits
(``safety.min_separation_m``, ``safety.geofence``, `gcs.safety.separation`), and what is recorded
after a stop.

Silence: every valid frame from a vehicle (telemetry, heartbeat, an answer) is proof that it
is alive (`Station._on_message` stamps it). In real time a vehicle from which nothing has
come for ``vehicle_timeout_s`` of vehicle time (wall time times the speed-up) is lost; while
it is silent for longer than the telemetry bound it is left out of the telemetry-age verdict
(a silent vehicle is a loss to wait for, not a station falling behind); a follower silent for
longer than the bound and its grace is no longer read (`LossPolicy.unread`: its followers
read past it at once, and read it again when it answers), while a silent leader's followers
fly on its last state, carried forward by law (23)'s own shift to their sample times. A
follower the rejoin policy holds (``safety.link_loss: rejoin``, `gcs.safety.rejoin`) is that
policy's alone: neither set aside nor lost here, but lost when the policy gives it up. In
lockstep a vehicle that has not acknowledged a grant after ``vehicle_timeout_s`` of wall time
is lost (no time passes meanwhile).

A loss is one line on stderr (``vehicle lost: ...``), an event in events.log, and an entry
of summary.json's ``safety.lost``; the rest fly on with the repaired graph, or the formation
stops (status ``vehicle_lost``, exit code 1, the run's last line naming the loss) when the
leader's policy says so.

After a stop with an action (hold or land) the station goes on recording for up to
``OBSERVE_S`` vehicle s, until every vehicle has been slower than ``STILL_M_S`` for
``STILL_S``: the record shows where the vehicles came to rest, and its smallest separation
includes the braking (a hold overshoots its target and comes back: a speed of zero for an
instant is the turn, not the rest).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from gcs.estimation.fleet_placement import FleetPlacement
from gcs.record.samples import SampleTable
from gcs.safety.loss_policy import LossPolicy
from gcs.safety.separation import KeepOut
from gcs.station.config import StationStop

if TYPE_CHECKING:
    from gcs.station.station import Station

__all__ = ["StationGuard"]

OBSERVE_S = 3.0
"""Longest recording after a stop, vehicle s."""
STILL_M_S = 0.05
"""Every vehicle slower than this, m/s, for STILL_S: the recording after a stop ends."""
STILL_S = 0.5


class StationGuard:
    """Losses and keep-out limits of one station run (module docstring)."""

    def __init__(self, station: Station) -> None:
        cfg = station.cfg
        self.station = station
        self.policy = LossPolicy(station.graph, station.laws, cfg.leader_loss,
                                 cfg.promotion_order)
        self.keep_out = KeepOut(cfg.min_separation, cfg.geofence, cfg.stop_horizon)
        self.flying = False
        """Set during the formation flight: a loss before it (or after) stops nothing."""
        self.report: Callable[[str], None] = lambda line: print(line, file=sys.stderr,
                                                                flush=True)
        self.stopped: str | None = None
        self._unread: set[int] | None = set()  # silent followers no one reads (None: redo)

    # -- silence ----------------------------------------------------------------------------

    def silence(self, now: float) -> dict[int, float]:
        """Vehicle s since the last valid frame, per vehicle still flown, at station ``now``."""
        st = self.station
        return {s: st.cfg.speed * (now - st.last_frame.get(s, now)) for s in st.net.links}

    def silent_beyond(self, now: float, bound: float) -> set[int]:
        """Vehicles silent for longer than ``bound`` vehicle s."""
        return {s for s, quiet in self.silence(now).items() if quiet > bound}

    def watch(self, now: float) -> bool:
        """Real time: vehicles silent for longer than the timeout are lost; followers silent
        for longer than the telemetry bound and grace are not read until they answer again
        (`LossPolicy.unread`). Whether the graph flown changed."""
        st = self.station
        timeout = st.cfg.vehicle_timeout
        # a vehicle the rejoin policy holds is its alone (gcs.safety.rejoin): lost when it gives up
        quiet = {s: q for s, q in self.silence(now).items() if not st.rejoins.excused(s)}
        lost = {s: q for s, q in quiet.items() if q > timeout}
        if lost:
            self.lose(lost)
            self._unread = None  # the graph changed under the suspects
        limits = st.monitor.limits
        stale = limits.max_telemetry_age + limits.grace
        suspects = {s for s, q in quiet.items()
                    if q > stale and s not in lost and s != self.policy.graph.leader}
        if suspects == (self._unread or set()) and self._unread is not None:
            return bool(lost)
        before = self._unread or set()
        self._unread = suspects
        if not suspects and not before and not lost:
            return False
        graph, laws = self.policy.unread(suspects)
        st.refly(graph, laws)
        for s in sorted(suspects - before):
            change = self.policy.describe(graph)
            line = (f"vehicle {s} silent for {quiet[s]:.2f} s: not read until it answers ("
                    + ("no one follows it" if change == "the rest fly on" else change) + ")")
            st.recorder_event(line)
        for s in sorted(before - suspects - set(lost)):
            st.recorder_event(f"vehicle {s} answers again: read as before")
        return True

    def lose(self, silent: dict[int, float]) -> None:
        """Vehicles ``silent`` (sysid -> vehicle s without a frame) are lost: reported and
        recorded; the station flies the repaired graph, or stops (StationStop)."""
        st = self.station
        for sysid in silent:
            lp = st.net.links[sysid].latest.get("LOCAL_POSITION_NED")
            if lp is not None and sysid in st.placement:  # an obstacle where last seen
                self.keep_out.obstacles[sysid] = st.placement[sysid].position_enu(
                    np.array([lp.x, lp.y, lp.z]))
            st.net.drop(sysid)
            st.monitor.forget(sysid)
        if not self.flying:
            line = "vehicle lost: " + ", ".join(
                f"vehicle {s} ({q:.1f} s silent)" for s, q in sorted(silent.items()))
            self.report(line)
            st.recorder_event(line)
            return
        verdict = self.policy.lose(silent, st.last_t)
        line = f"vehicle lost at t={st.last_t:.2f} s: {verdict.line}"
        st.recorder_event(line)
        if verdict.stop is not None:  # the run's own last line says it
            raise StationStop("vehicle_lost", verdict.line, action=verdict.stop)
        self.report(line)
        assert verdict.graph is not None and verdict.laws is not None
        st.refly(verdict.graph, verdict.laws)

    # -- keep-out ---------------------------------------------------------------------------

    def check_keep_out(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Stop the formation (the mission's safe action) before a limit would break."""
        if not self.keep_out.active:
            return
        reason = self.keep_out.check(self.station.order, position, velocity)
        if reason is not None:
            raise StationStop("safety_stop", reason, action=self.station.cfg.safe_action)

    # -- after a stop -----------------------------------------------------------------------

    def observe(self, lockstep: bool) -> None:
        """Record the vehicles still flown for up to OBSERVE_S after a stop, until they are
        still: their measured state, the law's columns empty (nothing is commanded)."""
        st = self.station
        agents = list(st.net.links)
        if not agents or st.recorder is None:
            return
        placement = FleetPlacement(agents, st.placement)
        nan = np.full((len(agents), 3), math.nan)
        still = 0
        for _ in range(round(OBSERVE_S * st.cfg.rate_hz)):
            if lockstep:
                st.grant_more()
            else:
                st.net.wait_for(lambda: False, st.dt / st.cfg.speed)
            fm = placement.measure([st.net.links[s].latest for s in agents])
            s = fm.state
            lead = agents[0] if st.order[0] not in agents else st.order[0]
            st.last_t = st.mission_time(lead, fm[lead])
            st.recorder.log(st.last_t, SampleTable.of(
                agents, s.position, s.velocity, np.column_stack([fm.roll, fm.pitch, s.yaw]),
                nan, nan, nan, nan, np.full(len(agents), math.nan)), None)
            slow = float(np.max(np.linalg.norm(s.velocity, axis=1))) < STILL_M_S
            still = still + 1 if slow else 0
            if still >= STILL_S * st.cfg.rate_hz:
                break

    def summary(self) -> dict[str, object]:
        """summary.json's ``safety`` block."""
        cfg = self.station.cfg
        out = {"vehicle_timeout_s": cfg.vehicle_timeout, **self.policy.summary(),
               "min_separation_m": cfg.min_separation,
               "geofence": None if cfg.geofence is None else {
                   "min": list(cfg.geofence[0]), "max": list(cfg.geofence[1])},
               "stop_horizon_s": cfg.stop_horizon, "stopped": self.stopped}
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in out.items()}
