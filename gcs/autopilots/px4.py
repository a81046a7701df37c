"""PX4 (and vehicle_sim, which behaves on the wire as PX4 does): stream setpoints, then
OFFBOARD, then arm. Facts from PX4 ``Commander.cpp`` and ``mavlink_receiver.cpp``."""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots.base import MODE_FLAG, SET_MODE, AutopilotProfile, register
from gcs.link.network import Network


@register
class Px4(AutopilotProfile):
    """PX4 and vehicle_sim: stream setpoints, then OFFBOARD, then arm."""

    name = "px4"
    bytewise_params = True
    hover_param = "MPC_THR_HOVER"
    stream_before_engage = True

    OFFBOARD = 6 << 16
    LAND = (4 << 16) | (6 << 24)
    LOITER = (4 << 16) | (3 << 24)
    #: what the station's loop reads, at the mission rate: PX4's onboard link streams
    #: LOCAL_POSITION_NED at 30 Hz by default (and its rate differs per link mode)
    STREAMS = (
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mavlink.MAVLINK_MSG_ID_ATTITUDE,
        mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
    )

    rate_hz = 50.0  # the station's loop rate (make_profile sets it)
    #: PX4 SIH: also ask for its ground truth, HIL_STATE_QUATERNION (the record's truth)
    truth_stream = False

    def prepare(self, net: Network, sysids: Sequence[int]) -> None:
        """Ask for the telemetry the station ticks on at ``rate_hz`` (SET_MESSAGE_INTERVAL)."""
        interval_us = round(1e6 / self.rate_hz)
        for msg_id in self.STREAMS:
            net.require_accepted(
                net.command_long(sysids, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                 [msg_id, interval_us]),
                f"SET_MESSAGE_INTERVAL {msg_id} {interval_us} us",
            )
        if self.truth_stream:
            # best effort: only a simulator has a ground truth to send (the record's columns
            # stay empty where it is refused)
            net.command_long(sysids, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                             [mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, interval_us])
        super().prepare(net, sysids)

    def _set_mode(self, net: Network, sysids: Sequence[int], custom: int, what: str) -> None:
        main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
        net.require_accepted(net.command_long(sysids, SET_MODE, [MODE_FLAG, main, sub]), what)

    def engage(self, net: Network, sysids: Sequence[int]) -> None:
        self._set_mode(net, sysids, self.OFFBOARD, "OFFBOARD")

    def land(self, net: Network, sysids: Sequence[int]) -> None:
        self._set_mode(net, sysids, self.LAND, "AUTO.LAND")

    def hold(self, net: Network, sysids: Sequence[int]) -> None:
        self._set_mode(net, sysids, self.LOITER, "AUTO.LOITER")

    def in_control_mode(self, heartbeat: mavlink.MAVLink_heartbeat_message) -> bool:
        return (heartbeat.custom_mode & 0x00FF0000) == self.OFFBOARD

    def mode_params(self, engage: bool) -> list[float]:
        custom = self.OFFBOARD if engage else self.LOITER
        return [MODE_FLAG, (custom >> 16) & 0xFF, (custom >> 24) & 0xFF]
