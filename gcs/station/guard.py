"""The station's watch over its vehicles in flight: silence turned into losses (the mission's
``safety.vehicle_timeout_s`` and ``leader_loss``, `gcs.safety.loss_policy`), the keep-out limits
(``safety.min_separation_m``, ``safety.geofence``, `gcs.safety.separation`), a vehicle out of
control (``safety.max_tilt_deg``), and the safety block of the record.

Silence: every valid frame from a vehicle (telemetry, heartbeat, an answer) is proof that it
is alive (`gcs.station.intake.Intake` stamps it). In real time a vehicle from which nothing has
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

The guard is handed what it watches and changes, not the station: the network (links read,
lost ones dropped), the deadline monitor (a lost vehicle forgotten), the vehicles' placements
(where a lost one was last seen), and callables for the silence (`Intake.silence`), the rejoin
policy's vehicles, flying a repaired graph, the record's events and the mission time.

After a stop with an action the record goes on until the vehicles are still
(`gcs.station.settling`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from gcs.control.formation import FormationGraph
from gcs.estimation.placement import Placement
from gcs.link.network import Network
from gcs.safety.loss_policy import LossPolicy
from gcs.safety.separation import KeepOut
from gcs.station.config import Law, StationConfig, StationStop
from gcs.timing.deadlines import DeadlineMonitor

__all__ = ["StationGuard"]


class StationGuard:
    """Losses and keep-out limits of one station run (module docstring)."""

    def __init__(self, cfg: StationConfig, graph: FormationGraph, laws: Mapping[int, Law],
                 net: Network, monitor: DeadlineMonitor, placement: Mapping[int, Placement],
                 silence: Callable[[float], dict[int, float]], excused: Callable[[int], bool],
                 refly: Callable[[FormationGraph, dict[int, Law]], None],
                 event: Callable[[str], None], mission_time: Callable[[], float]) -> None:
        """graph, laws: the mission's; silence(now): vehicle s since each vehicle's last
        frame at station monotonic now; excused(sysid): the rejoin policy holds it;
        refly(graph, laws): fly the repaired graph from the next tick on; event: one line
        into the record; mission_time: the latest tick's, s."""
        self.cfg = cfg
        self.net = net
        self.monitor = monitor
        self.placement = placement
        self._silence = silence
        self._excused = excused
        self._refly = refly
        self._event = event
        self._mission_time = mission_time
        self.policy = LossPolicy(graph, laws, cfg.leader_loss, cfg.promotion_order)
        self.keep_out = KeepOut(cfg.min_separation, cfg.geofence, cfg.stop_horizon)
        self.flying = False
        """Set during the formation flight: a loss before it (or after) stops nothing."""
        self.report: Callable[[str], None] = lambda line: print(line, file=sys.stderr,
                                                                flush=True)
        self.stopped: str | None = None
        self._tilted_since: dict[int, float] = {}  # sysid -> mission s it first flew past
        self._cos_tilt = (-2.0 if cfg.max_tilt is None
                          else math.cos(math.radians(cfg.max_tilt)))
        self._unread: set[int] | None = set()  # silent followers no one reads (None: redo)

    # -- silence ----------------------------------------------------------------------------

    def watch(self, now: float) -> bool:
        """Real time: vehicles silent for longer than the timeout are lost; followers silent
        for longer than the telemetry bound and grace are not read until they answer again
        (`LossPolicy.unread`). Whether the graph flown changed."""
        timeout = self.cfg.vehicle_timeout
        # a vehicle the rejoin policy holds is its alone (gcs.safety.rejoin): lost when it gives up
        quiet = {s: q for s, q in self._silence(now).items() if not self._excused(s)}
        lost = {s: q for s, q in quiet.items() if q > timeout}
        if lost:
            self.lose(lost)
            self._unread = None  # the graph changed under the suspects
        limits = self.monitor.limits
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
        self._refly(graph, laws)
        for s in sorted(suspects - before):
            change = self.policy.describe(graph)
            line = (f"vehicle {s} silent for {quiet[s]:.2f} s: not read until it answers ("
                    + ("no one follows it" if change == "the rest fly on" else change) + ")")
            self._event(line)
        for s in sorted(before - suspects - set(lost)):
            self._event(f"vehicle {s} answers again: read as before")
        return True

    def lose(self, silent: dict[int, float]) -> None:
        """Vehicles ``silent`` (sysid -> vehicle s without a frame) are lost: reported and
        recorded; the station flies the repaired graph, or stops (StationStop)."""
        for sysid in silent:
            lp = self.net.links[sysid].latest.get("LOCAL_POSITION_NED")
            if lp is not None and sysid in self.placement:  # an obstacle where last seen
                self.keep_out.obstacles[sysid] = self.placement[sysid].position_enu(
                    np.array([lp.x, lp.y, lp.z]))
            self.net.drop(sysid)
            self.monitor.forget(sysid)
        if not self.flying:
            line = "vehicle lost: " + ", ".join(
                f"vehicle {s} ({q:.1f} s silent)" for s, q in sorted(silent.items()))
            self.report(line)
            self._event(line)
            return
        t = self._mission_time()
        verdict = self.policy.lose(silent, t)
        line = f"vehicle lost at t={t:.2f} s: {verdict.line}"
        self._event(line)
        if verdict.stop is not None:  # the run's own last line says it
            raise StationStop("vehicle_lost", verdict.line, action=verdict.stop)
        self.report(line)
        assert verdict.graph is not None and verdict.laws is not None
        self._refly(verdict.graph, verdict.laws)

    # -- keep-out ---------------------------------------------------------------------------

    def check_keep_out(self, agents: Sequence[int], position: np.ndarray,
                       velocity: np.ndarray) -> None:
        """Stop the formation (the mission's safe action) before a limit would break;
        ``position``, ``velocity`` (N, 3) ENU m, m/s, rows in ``agents`` order."""
        if not self.keep_out.active:
            return
        reason = self.keep_out.check(agents, position, velocity)
        if reason is not None:
            raise StationStop("safety_stop", reason, action=self.cfg.safe_action)

    def check_tilt(self, agents: Sequence[int], roll: np.ndarray, pitch: np.ndarray,
                   t: float) -> None:
        """Stop the formation (status ``attitude_failure``, the mission's safe action) once a
        vehicle has flown tilted past ``safety.max_tilt_deg`` for ``safety.tilt_time_s`` by
        mission time ``t`` (s): such a vehicle is out of control (PX4's failure detector
        draws the line there too), and a formation flown on without it, or on it, is no
        success. ``roll``, ``pitch`` (N,) the reported Euler angles, rad, rows in ``agents``
        order; the tilt from level is acos(cos(roll) cos(pitch))."""
        if not self.flying:
            return
        level = np.cos(roll) * np.cos(pitch)
        over = level < self._cos_tilt  # NaN (no attitude yet): not over
        since = self._tilted_since
        if not over.any():
            since.clear()
            return
        for k, agent in enumerate(agents):
            if not over[k]:
                since.pop(agent, None)
                continue
            first = since.setdefault(agent, t)
            if t - first >= self.cfg.tilt_time:
                tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(level[k])))))
                raise StationStop(
                    "attitude_failure",
                    f"vehicle {agent} out of control at t={t:.2f} s: tilted {tilt:.0f} deg, "
                    f"past safety.max_tilt_deg {self.cfg.max_tilt:g}, for {t - first:.2f} s",
                    action=self.cfg.safe_action)

    # -- the record -------------------------------------------------------------------------

    def summary(self) -> dict[str, object]:
        """summary.json's ``safety`` block."""
        cfg = self.cfg
        out = {"vehicle_timeout_s": cfg.vehicle_timeout, **self.policy.summary(),
               "min_separation_m": cfg.min_separation,
               "geofence": None if cfg.geofence is None else {
                   "min": list(cfg.geofence[0]), "max": list(cfg.geofence[1])},
               "stop_horizon_s": cfg.stop_horizon, "max_tilt_deg": cfg.max_tilt,
               "tilt_time_s": cfg.tilt_time, "stopped": self.stopped}
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in out.items()}
