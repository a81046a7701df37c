"""The mode and arming watch: every tick, each vehicle's latest heartbeat judged.

In formation a vehicle must stay armed in the autopilot's control mode (OFFBOARD, GUIDED):
one that leaves it (a failsafe, a pilot) or disarms stops the formation (status
``failsafe``, the vehicle's last STATUSTEXT in the reason and in summary.json's failsafes).
Heartbeats are judged only from the arming on (`armed`): one sent before the arming's
acknowledgement can still arrive after it over a jittery link, and is recognised by its link
sequence number (`REORDER_S`).

A vehicle the rejoin policy holds (``safety.link_loss: rejoin``, `gcs.safety.rejoin`) is that
policy's: it is asked to hold when its link drops out (`hold_one`), asked back into the
control mode when its link returns (`engage_one`), and its heartbeats tell the policy when it
is back in formation, or disarmed (then it is lost). Silence (no valid frame at all) is the
loss guard's (`gcs.station.guard`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots.profiles import AutopilotProfile
from gcs.link.network import Network
from gcs.safety.rejoin import Rejoins
from gcs.station.config import StationStop

__all__ = ["REORDER_S", "ModeWatch"]

REORDER_S = 0.5
"""Vehicle s after the arming during which a disarmed heartbeat may be an older one that a
jittery link delivered after the arming's acknowledgement (`ModeWatch.sent_before_arming`)."""


class ModeWatch:
    """Every vehicle's mode and arming (module docstring)."""

    def __init__(self, net: Network, profile: AutopilotProfile, speed: float,
                 rejoins: Rejoins, mission_time: Callable[[], float]) -> None:
        """speed: vehicle s per wall s; mission_time: the latest tick's, s."""
        self.net = net
        self.profile = profile
        self.speed = speed
        self.rejoins = rejoins
        self.mission_time = mission_time
        self.failsafes: list[dict[str, object]] = []
        """summary.json's failsafes: vehicle, text, mode (and t, s, for a hold)."""
        self._engaging: set[int] = set()  # vehicles back and asked for the control mode
        self._arm_ack_seq: dict[int, int] = {}  # sequence number of each arming's ACK
        self._armed_wall = math.inf  # station monotonic s of the arming

    def armed(self, now: float) -> None:
        """Every vehicle armed at station monotonic ``now``: its mode judged from here on."""
        self._armed_wall = now
        for sysid, link in self.net.links.items():
            # judge the mode only from heartbeats sent after engaging; one sent before the
            # arming's acknowledgement can still arrive after it over a jittery link
            # (`sent_before_arming`)
            link.latest.pop("HEARTBEAT", None)
            ack = link.latest.get("COMMAND_ACK")
            if ack is not None and ack.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self._arm_ack_seq[sysid] = ack.get_seq()

    def sent_before_arming(self, sysid: int, heartbeat: mavlink.MAVLink_message) -> bool:
        """A heartbeat arriving within ``REORDER_S`` of the arming that the vehicle sent
        before its arming's acknowledgement (one sequence per link: PX4, ArduPilot and
        vehicle_sim number every frame of a link in turn). The comparison is modulo 256:
        unambiguous while fewer than 128 frames pass in the window (about 80 from
        vehicle_sim at 50 Hz); past that a real disarm is seen at the next heartbeat."""
        ack_seq = self._arm_ack_seq.get(sysid)
        if ack_seq is None or time.monotonic() - self._armed_wall > REORDER_S / self.speed:
            return False
        return 0 < (ack_seq - heartbeat.get_seq()) % 256 < 128

    def check(self) -> None:
        """Every vehicle's latest heartbeat judged; StationStop on a failsafe."""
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
                    time.monotonic(), self.engage_one, accepted)
                continue
            if hb is not None and not self.profile.in_control_mode(hb):
                text = link.statustext[-1] if link.statustext else "mode changed"
                mode = self.profile.mode_name(hb.custom_mode)
                self.failsafes.append({"vehicle": sysid, "text": text, "mode": mode})
                raise StationStop(
                    "failsafe", f"vehicle {sysid} left the control mode for {mode}: {text}"
                )
            if hb is not None and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                if self.sent_before_arming(sysid, hb):
                    link.latest.pop("HEARTBEAT", None)  # overtaken by the ACK: not news
                    continue
                raise StationStop("failsafe", f"vehicle {sysid} disarmed in flight")

    def engage_one(self, sysid: int) -> None:
        """Ask a vehicle back from an outage for the control mode (non-blocking)."""
        self.net.links[sysid].latest.pop("COMMAND_ACK", None)
        self._engaging.add(sysid)
        self.profile.request_mode(self.net, sysid, engage=True)

    def hold_one(self, sysid: int) -> None:
        """A vehicle whose link dropped out: asked to hold (it may not hear it), and its mode
        judged again only from heartbeats that come after."""
        latest = self.net.links[sysid].latest
        latest.pop("HEARTBEAT", None)
        self._engaging.discard(sysid)  # its acknowledgements are the hold's until asked again
        self.profile.request_mode(self.net, sysid, engage=False)
        latest.pop("COMMAND_ACK", None)
        # a failsafe of the record: the vehicle holds (asked, or by its own offboard loss)
        self.failsafes.append({"vehicle": sysid, "text": "link lost: held", "mode": "hold",
                               "t": self.mission_time()})
