"""How a flight ends: the mission's end action after the full duration, or its safe action
after a stop.

End action (``end_action``): ``hold`` switches every vehicle to the profile's hold mode;
``land`` lands them and waits until every heartbeat shows the vehicle disarmed, for at most
``land_timeout`` vehicle s (in lockstep granted 0.1 s at a time, the mission time advancing
with it; in real time the wall s that many vehicle s take), or the run ends ``land_timeout``.
Safe action (``safe_action``, or the stop's own): hold or land every vehicle still flown, best
effort: a vehicle that does not answer is named in the stop's reason.
"""

from __future__ import annotations

from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots.profiles import AutopilotProfile
from gcs.link.network import LinkError, Network
from gcs.station.config import StationConfig, StationStop
from gcs.station.lockstep import LockstepClock
from gcs.station.mission_time import MissionTime

__all__ = ["end_action", "safe_action"]

LAND_STEP_MS = 100
"""Lockstep: vehicle ms granted at a time while waiting for the vehicles to disarm."""


def end_action(net: Network, profile: AutopilotProfile, cfg: StationConfig,
               event: Callable[[str], None], lockstep: LockstepClock | None,
               mission: MissionTime) -> None:
    """The end action: land and wait for disarm, or switch to hold (``lockstep``: the clock
    to grant the landing time with; None in real time)."""
    sysids = list(net.links)
    if cfg.end_action == "hold":
        profile.hold(net, sysids)
        event("station: end action hold")
        return
    profile.land(net, sysids)
    event("station: end action land")

    def all_disarmed() -> bool:
        for link in net.links.values():
            hb = link.latest.get("HEARTBEAT")
            if hb is None or hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                return False
        return True

    if lockstep is not None:
        deadline_ms = lockstep.granted_ms + round(1000 * cfg.land_timeout)
        while not all_disarmed():
            if lockstep.granted_ms >= deadline_ms:
                raise StationStop("land_timeout", "vehicles did not land and disarm in time")
            lockstep.grant_more(LAND_STEP_MS)
            mission.now += LAND_STEP_MS / 1000
    elif not net.wait_for(all_disarmed, cfg.land_timeout / cfg.speed):
        raise StationStop("land_timeout", "vehicles did not land and disarm in time")


def safe_action(net: Network, profile: AutopilotProfile, cfg: StationConfig, stop: StationStop,
                event: Callable[[str], None]) -> None:
    """The safe action for every vehicle after a stop (best effort, module docstring)."""
    sysids = list(net.links)
    name = stop.action or cfg.safe_action
    action = profile.hold if name == "hold" else profile.land
    try:
        action(net, sysids)
        event(f"station: safe action {name}")
    except LinkError as exc:
        stop.reason += f"; safe action {name}: {exc}"
        event(f"station: safe action {name} incomplete: {exc}")

