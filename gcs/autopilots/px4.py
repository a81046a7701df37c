"""PX4 (and vehicle_sim, which behaves on the wire as PX4 does): stream setpoints, then
OFFBOARD, then arm. Facts from PX4 ``Commander.cpp`` and ``mavlink_receiver.cpp``.

The two differ in one thing only, the SET_ATTITUDE_TARGET type_mask each is sent
(`Px4.attitude_type_mask`, `VehicleSim.attitude_type_mask`): the body rates are feed-forward
to vehicle_sim's attitude loop, but a rate setpoint of their own to PX4's rate loop.
"""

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
    attitude_type_mask = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                          | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE)
    """3: attitude, yaw-rate feed-forward and thrust; the roll and pitch rates ignored.

    PX4 v1.16 ``src/modules/mavlink/mavlink_receiver.cpp``,
    ``MavlinkReceiver::handle_message_set_attitude_target``, bit by bit:

    - ATTITUDE_IGNORE (128) clear: it publishes ``vehicle_attitude_setpoint`` (q_d from q) and
      ``offboard_control_mode.attitude``; Commander's offboard mode then runs the attitude
      controller over the rate controller (the attitude wins over ``body_rate``).
    - ROLL_RATE_IGNORE (1) and PITCH_RATE_IGNORE (2): when neither is set it *also* publishes
      a ``vehicle_rates_setpoint`` from the message's body rates and its thrust (the two are
      no longer ``if``/``else if``), and sets ``offboard_control_mode.body_rate``. The rate
      controller takes whichever rate setpoint came last, so it flies the station's rates,
      as a rate command, until the attitude controller's next output replaces them: for a
      few milliseconds after every message the attitude loop is bypassed. The station means
      these rates as feed-forward, which PX4 has no input for; setting both bits keeps them
      out (as MAVSDK's ``Offboard::set_attitude`` does).
    - YAW_RATE_IGNORE (4) clear: the body yaw rate becomes the attitude setpoint's
      ``yaw_sp_move_rate`` (NaN when set), which ``AttitudeControl::update`` feeds forward
      as a rate about the world z axis. That is the feed-forward the station means, to
      first order in the tilt (the body z rate it sends is psi' cos(theta) cos(phi) - theta'
      sin(phi), where PX4 wants psi'), so the bit stays clear.
    - THROTTLE_IGNORE (64) clear and THRUST_BODY_SET (32) clear: ``fill_thrust`` puts the
      collective thrust on body -z of the attitude setpoint (raw normalised, no hover
      scaling).
    """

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


class VehicleSim(Px4):
    """vehicle_sim: PX4's modes, parameters and streams, and the body rates as feed-forward.

    Not registered by name: the mission's ``autopilot: px4`` flies it, chosen by
    `gcs.autopilots.profiles.make_profile` when the mission's vehicles are vehicle_sim's.
    """

    attitude_type_mask = 0
    """0: attitude, all three body rates and thrust.

    vehicle_sim ``link.py``, ``OnboardLink._parse_setpoint``, uses the body rates only when
    none of the three rate bits (1, 2, 4) is set, and ``setpoints.py``,
    ``AttitudeSetpoints.update``, turns them into the eta_d' (and, differenced, the eta_d'')
    that its attitude loop (the paper's (26), k_p 2, k_d 3) feeds forward; that loop is
    stable on the paper's trajectories because of that feed-forward. With any rate bit set
    it differences the attitude stream instead (a sample later, and restarted by steps).
    Its PX4 stand-in loop (SIM_ATT_MODE 2, ``px4_attitude.py``) ignores the roll and pitch
    rates and feeds the yaw rate forward, as PX4 does with `Px4.attitude_type_mask`.
    """
