"""Autopilot profiles: what differs between PX4 (and vehicle_sim) and ArduPilot Copter.

The station's control loop computes the same SET_ATTITUDE_TARGET for every vehicle; a
profile only knows how to get a vehicle into the mode where that stream is obeyed, how to read
its hover thrust, and how to end the flight. Facts from PX4 ``Commander.cpp`` /
``mavlink_receiver.cpp`` and ArduPilot ``GCS_MAVLink_Copter.cpp`` / ``mode_guided.cpp``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

from pymavlink.dialects.v20 import common as mavlink

from gcs.link import LinkError, Network

MODE_FLAG = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE


class AutopilotProfile(ABC):
    """How to fly one kind of autopilot with attitude + thrust setpoints."""

    name: ClassVar[str]
    #: integer parameters carried bytewise in PARAM_VALUE's float (PX4) or as values (ArduPilot)
    bytewise_params: ClassVar[bool]
    #: hover-thrust parameter, normalised 0..1
    hover_param: ClassVar[str]
    #: True when the setpoint stream must run before the mode switch (PX4 OFFBOARD)
    stream_before_engage: ClassVar[bool]

    def read_hover_thrust(self, net: Network, sysid: int) -> float:
        value = net.param_read(sysid, self.hover_param, self.bytewise_params)
        if not 0.05 <= value <= 0.95:
            raise LinkError(f"vehicle {sysid}: {self.hover_param} = {value:g}, expected 0.05..0.95")
        return value

    def prepare(self, net: Network, sysids: Sequence[int]) -> None:
        """Parameters and requests before flight (origin, options)."""
        net.request_message(sysids, mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)

    @abstractmethod
    def engage(self, net: Network, sysids: Sequence[int]) -> None:
        """Switch to the mode in which SET_ATTITUDE_TARGET is obeyed."""

    def arm(self, net: Network, sysids: Sequence[int]) -> None:
        net.require_accepted(net.command_long(sysids, ARM, [1, 0]), "arming")

    def disarm(self, net: Network, sysids: Sequence[int], force: bool = False) -> None:
        net.require_accepted(net.command_long(sysids, ARM, [0, 21196 if force else 0]), "disarming")

    @abstractmethod
    def land(self, net: Network, sysids: Sequence[int]) -> None: ...

    @abstractmethod
    def hold(self, net: Network, sysids: Sequence[int]) -> None: ...

    @abstractmethod
    def in_control_mode(self, heartbeat: mavlink.MAVLink_heartbeat_message) -> bool:
        """Whether the vehicle is in the mode where the station flies it."""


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

    def __init__(self, rate_hz: float = 50.0) -> None:
        self.rate_hz = rate_hz

    def prepare(self, net: Network, sysids: Sequence[int]) -> None:
        """Ask for the telemetry the station ticks on at ``rate_hz`` (SET_MESSAGE_INTERVAL)."""
        interval_us = round(1e6 / self.rate_hz)
        for msg_id in self.STREAMS:
            net.require_accepted(
                net.command_long(sysids, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                 [msg_id, interval_us]),
                f"SET_MESSAGE_INTERVAL {msg_id} {interval_us} us",
            )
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


class ArduPilot(AutopilotProfile):
    """ArduPilot Copter: GUIDED_NOGPS with thrust as thrust, angle boost off, arm, stream.

    Differences handled (MAVLINK.md): GUID_OPTIONS bit 3 (8) makes thrust mean thrust, checked
    on the PARAM_VALUE echo; ATC_ANGLE_BOOST=0 so that |f| is not multiplied by 1/cos(tilt)
    twice; MOT_THST_HOVER is not learned in this mode, so the station estimates hover thrust in
    flight (mission ``hover_thrust: estimate``); GPS_GLOBAL_ORIGIN is requested; arming is
    retried while the EKF is not ready.
    """

    name = "ardupilot"
    bytewise_params = False
    hover_param = "MOT_THST_HOVER"
    stream_before_engage = False

    GUIDED_NOGPS = 20
    LAND = 9
    BRAKE = 17
    ARM_ATTEMPTS = 30

    def prepare(self, net: Network, sysids: Sequence[int]) -> None:
        for sysid in sysids:
            options = int(net.param_read(sysid, "GUID_OPTIONS", False))
            echoed = net.param_set(
                sysid, "GUID_OPTIONS", options | 8, mavlink.MAV_PARAM_TYPE_INT32, False
            )
            if not int(echoed) & 8:
                raise LinkError(f"vehicle {sysid}: GUID_OPTIONS bit 3 (thrust) not accepted")
            net.param_set(sysid, "ATC_ANGLE_BOOST", 0, mavlink.MAV_PARAM_TYPE_INT8, False)
        super().prepare(net, sysids)

    def _set_mode(self, net: Network, sysids: Sequence[int], mode: int, what: str) -> None:
        net.require_accepted(net.command_long(sysids, SET_MODE, [MODE_FLAG, mode]), what)

    def engage(self, net: Network, sysids: Sequence[int]) -> None:
        self._set_mode(net, sysids, self.GUIDED_NOGPS, "GUIDED_NOGPS")

    def arm(self, net: Network, sysids: Sequence[int]) -> None:
        # Arming is refused until the EKF uses GPS (tens of seconds after boot): retry.
        pending = list(sysids)
        for _ in range(self.ARM_ATTEMPTS):
            results = net.command_long(pending, ARM, [1, 0])
            pending = [s for s, r in results.items() if r != mavlink.MAV_RESULT_ACCEPTED]
            if not pending:
                return
            net.wait_for(lambda: False, 1.0)
        raise LinkError(f"arming refused (EKF not ready?) by vehicles {pending}")

    def land(self, net: Network, sysids: Sequence[int]) -> None:
        self._set_mode(net, sysids, self.LAND, "LAND")

    def hold(self, net: Network, sysids: Sequence[int]) -> None:
        self._set_mode(net, sysids, self.BRAKE, "BRAKE")

    def in_control_mode(self, heartbeat: mavlink.MAVLink_heartbeat_message) -> bool:
        return heartbeat.custom_mode == self.GUIDED_NOGPS


PROFILES: dict[str, type[AutopilotProfile]] = {"px4": Px4, "ardupilot": ArduPilot}


def make_profile(name: str, rate_hz: float = 50.0) -> AutopilotProfile:
    """The profile ``name``; ``rate_hz`` is the station's loop rate (telemetry asked for)."""
    if name == "px4":
        return Px4(rate_hz)
    try:
        return PROFILES[name]()
    except KeyError:
        raise ValueError(
            f"unknown autopilot {name!r}, expected one of {sorted(PROFILES)}"
        ) from None
