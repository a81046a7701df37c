"""A follower whose link drops out: held by its autopilot, not given up, and brought back.

A radio can go silent for seconds (a shadow, interference). Without this policy the station
treats a vehicle whose telemetry is too old as the station falling behind and stops the
whole formation (``safety.link_loss: stop``, the default). With ``link_loss: rejoin``, for
a vehicle nobody follows (a leaf of the formation graph: nothing the others fly on is
missing) the station instead:

1. declares it *out* once its telemetry has been too old (the mission's
   ``safety.max_telemetry_age_s``) for half the grace period: it stops streaming setpoints to
   it (no stale command is flown) and asks it to hold (the profile's hold mode; over a dead
   uplink the autopilot's own offboard-loss failsafe holds it after COM_OF_LOSS_T); the other
   vehicles fly on, and its stale telemetry does not count against the station's deadlines;
2. once its telemetry is fresh again (*back*), streams its setpoints again and asks it into
   the control mode every `REENGAGE_PERIOD_S` (0.1 s) until it accepts (COMMAND_ACK) or a
   heartbeat shows it there: it then rejoins by its law, from wherever it held, handed over
   from the attitude it holds with (`gcs.control.handover`), and is in formation again (judged as
   every other vehicle) once a heartbeat shows it armed in the control mode;
3. gives it up when it stays out (or does not return to the control mode) for longer than
   `GIVE_UP_S`, or comes back disarmed (its failsafe landed it, or held it on the ground
   until it disarmed itself): it is then lost (``lose``: the loss guard's path,
   `gcs.station.guard`: the others fly on), and never excuses a vehicle another one
   follows (the leader, an inner node): the formation cannot fly on without it.

While a vehicle is out or back its silence is this policy's alone: the loss guard neither
sets it aside nor declares it lost on its own timeout (`Rejoins.excused`), so one outage is
one story in the record, whatever the order in which late ticks see it.

Every transition is an event in the record. Times: station monotonic s; ages vehicle s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from gcs.control.handover import Handover

REENGAGE_PERIOD_S = 0.1
"""Station s between two requests of the control mode to a vehicle that is back (a refused
one costs the follower that long in its hold; the requests stop with the first heartbeat in
the mode, at most a second later)."""

GIVE_UP_S = 10.0
"""Vehicle s a vehicle may stay out before it counts as lost."""


class Rejoins:
    """The out/back state of every vehicle that may drop out (see the module docstring)."""

    def __init__(self, leaves: Iterable[int], bound_s: float, grace_s: float, speed: float,
                 event: Callable[[str], None], mission_time: Callable[[], float],
                 lose: Callable[[int, float, str], None], give_up_s: float = GIVE_UP_S
                 ) -> None:
        self.leaves = set(leaves)
        """Vehicles nobody follows: the only ones that may drop out."""
        self.bound_s = bound_s
        self.declare_s = grace_s / 2.0 / speed
        """Station s of too-old telemetry before a vehicle is declared out."""
        self.give_up_s = give_up_s / speed
        self.period_s = REENGAGE_PERIOD_S / speed
        self.event = event
        self.mission_time = mission_time
        """The flight's mission time now, s (for the record of each outage)."""
        self.lose = lose
        """lose(sysid, vehicle s out, why): a vehicle given up is lost (it may raise
        StationStop, when the loss stops the flight)."""
        self.state: dict[int, str] = {}
        """sysid -> "out" | "back" for the vehicles not flying in formation now."""
        self._stale_since: dict[int, float] = {}
        self._out_since: dict[int, float] = {}
        self._next_request: dict[int, float] = {}
        self._back_since: dict[int, float] = {}
        self.handover = Handover()
        """Setpoints of the vehicles back: from their own attitude into the law's."""
        self.outages: list[dict[str, object]] = []
        """One entry per outage: vehicle, and the mission times (s) it was declared out, came
        back and was in formation again (None: never)."""

    def holding(self, sysid: int) -> bool:
        """Out: no setpoints are sent to it."""
        return self.state.get(sysid) == "out"

    def excused(self, sysid: int) -> bool:
        """Out or back: its mode and silence are this policy's, not the station's checks."""
        return sysid in self.state

    def judge(self, ages: dict[int, float], now: float,
              hold: Callable[[int], None]) -> dict[int, float]:
        """Update the states from this tick's telemetry ages (vehicle s) at station time now;
        returns the ages the station's deadlines judge (the vehicles out left out). ``hold``
        asks one vehicle to hold (non-blocking). A vehicle out for too long is lost
        (``lose``)."""
        judged = {}
        for sysid, age in ages.items():
            stale = age > self.bound_s
            state = self.state.get(sysid)
            if state == "out":
                if not stale:
                    self.state[sysid] = "back"
                    # PX4 refuses OFFBOARD until setpoints stream: the first request goes a
                    # tick after the stream resumes, not before its first setpoint
                    self._next_request[sysid] = now + self.period_s
                    self.outages[self._entry(sysid)]["back_t"] = self.mission_time()
                    self._back_since[sysid] = now
                    self.handover.wait(sysid)
                    self.event(f"vehicle {sysid}: link back after "
                               f"{now - self._out_since[sysid]:.1f} s, rejoining")
                elif now - self._out_since[sysid] > self.give_up_s:
                    self._give_up(sysid, now - self._out_since[sysid], "its link lost for "
                                  f"{now - self._out_since[sysid]:.1f} s")
                continue
            if not stale:
                self._stale_since.pop(sysid, None)
                judged[sysid] = age
                continue
            since = self._stale_since.setdefault(sysid, now)
            others_fresh = any(a <= self.bound_s for s, a in ages.items() if s != sysid)
            if (sysid in self.leaves and others_fresh and state is None
                    and now - since > self.declare_s):
                self.state[sysid] = "out"
                self._out_since[sysid] = since
                self.outages.append({"vehicle": sysid, "out_t": self.mission_time(),
                                     "back_t": None, "rejoined_t": None})
                self.event(f"vehicle {sysid}: link lost (telemetry {1e3 * age:.0f} ms old), "
                           "holding it")
                hold(sysid)
                continue
            judged[sysid] = age
        return judged

    def _entry(self, sysid: int) -> int:
        return max(k for k, o in enumerate(self.outages) if o["vehicle"] == sysid)

    def reengage(self, sysid: int, in_control_mode: bool, now: float,
                 request: Callable[[int], None], accepted: bool = False) -> None:
        """A vehicle back: asks for the control mode until it accepts (``accepted``: its
        COMMAND_ACK; the handover starts), and flies in formation once a heartbeat shows it
        armed in that mode (``in_control_mode``; a disarmed one is `disarmed`: a disarmed
        PX4 accepts OFFBOARD too)."""
        if self.state.get(sysid) != "back":
            return
        if accepted or in_control_mode:
            self.handover.confirm(sysid)
            self._next_request[sysid] = math.inf  # no more requests
        if in_control_mode:
            del self.state[sysid]
            self._stale_since.pop(sysid, None)
            self.outages[self._entry(sysid)]["rejoined_t"] = self.mission_time()
            self.event(f"vehicle {sysid}: back in the control mode, flying in formation")
            return
        if now - self._back_since[sysid] > self.give_up_s:
            self._give_up(sysid, now - self._out_since[sysid], "not back in the control mode "
                          f"{self.give_up_s:.0f} s after its link came back")
            return
        if now >= self._next_request[sysid]:
            self._next_request[sysid] = now + self.period_s
            request(sysid)

    def disarmed(self, sysid: int, now: float) -> None:
        """A vehicle back whose heartbeat shows it disarmed (it landed, or sat on the ground,
        in its failsafe): it cannot rejoin, so it is lost at once."""
        if self.state.get(sysid) == "back":
            self._give_up(sysid, now - self._out_since[sysid], "disarmed during its outage")

    def _give_up(self, sysid: int, out_s: float, why: str) -> None:
        """No more waiting: forgotten here, then lost (``lose`` may raise StationStop)."""
        del self.state[sysid]
        self._stale_since.pop(sysid, None)
        self.handover.cancel(sysid)
        self.event(f"vehicle {sysid}: given up, {why}")
        self.lose(sysid, out_s, why)
