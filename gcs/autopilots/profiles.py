"""Autopilot profiles: what differs between PX4 (and vehicle_sim) and ArduPilot Copter.

The station's control loop computes the same SET_ATTITUDE_TARGET for every vehicle; a
profile only knows how to get a vehicle into the mode where that stream is obeyed, how to read
its hover thrust, and how to end the flight. Facts from PX4 ``Commander.cpp`` /
``mavlink_receiver.cpp`` and ArduPilot ``GCS_MAVLink_Copter.cpp`` / ``mode_guided.cpp``.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import ClassVar

from pymavlink.dialects.v20 import common as mavlink

from gcs.link.network import VEHICLE_COMPID, LinkError, Network
from gcs.timing.deadlines import DRIFT_WINDOW_S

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
    #: how the vehicle maps its local NED to latitude/longitude
    # (`gcs.estimation.placement.Placement`)
    local_projection: ClassVar[str] = "tangent"
    #: station s over which a vehicle's clock offset is estimated
    # (gcs.timing.deadlines.VehicleClock)
    clock_window: ClassVar[float | None] = DRIFT_WINDOW_S

    def __init__(self) -> None:
        self.speed = 1.0  # vehicle clock speed-up: waits bounded in vehicle s last 1/speed
        self.report: Callable[[str], None] | None = None
        self.refusals: dict[int, str] = {}  # latest reason each vehicle gave for a refusal

    def _report(self, text: str) -> None:
        if self.report is not None:
            self.report(text)

    def mode_name(self, custom_mode: int) -> str:
        """A readable name of a HEARTBEAT custom_mode (for failure lines)."""
        return f"custom_mode {custom_mode}"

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

    #: arming requests to a vehicle that answers TEMPORARILY_REJECTED ("try again later":
    #: PX4's pre-arm checks, e.g. its offboard stream not seen yet over a lossy link)
    ARM_ATTEMPTS = 4
    ARM_RETRY_S = 0.5  # vehicle s between two of them

    def arm(self, net: Network, sysids: Sequence[int]) -> None:
        """ARM, asked again of the vehicles that answer TEMPORARILY_REJECTED (up to
        ARM_ATTEMPTS in all, ARM_RETRY_S apart, the setpoint stream going on meanwhile);
        any other refusal, or the last one, is a LinkError naming the vehicle and its
        reason (its latest STATUSTEXT about arming)."""
        pending = list(sysids)
        for attempt in range(self.ARM_ATTEMPTS):
            marks = {s: len(net.links[s].statustext) for s in pending}
            results = net.command_long(pending, ARM, [1, 0])
            again = sorted(s for s, r in results.items()
                           if r == mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
            if len(again) < len([r for r in results.values()
                                 if r != mavlink.MAV_RESULT_ACCEPTED]) or not again:
                net.require_accepted(results, "arming")
                return
            net.wait_for(lambda: False, self.ARM_RETRY_S / self.speed)  # the reason follows
            for s in again:
                texts = [t for t in net.links[s].statustext[marks[s]:] if "arm" in t.lower()]
                if texts:
                    self.refusals[s] = texts[-1]
            if attempt + 1 < self.ARM_ATTEMPTS:
                self._report("arming: " + ", ".join(
                    f"vehicle {s} {self.refusals.get(s, 'temporarily rejected')}"
                    for s in again) + "; asking again")
            pending = again
        names = ", ".join(f"vehicle {s}: {self.refusals.get(s, 'temporarily rejected')}"
                          for s in pending)
        raise LinkError(f"arming refused {self.ARM_ATTEMPTS} times by {names}")

    def disarm(self, net: Network, sysids: Sequence[int], force: bool = False) -> None:
        net.require_accepted(net.command_long(sysids, ARM, [0, 21196 if force else 0]), "disarming")

    @abstractmethod
    def land(self, net: Network, sysids: Sequence[int]) -> None: ...

    @abstractmethod
    def hold(self, net: Network, sysids: Sequence[int]) -> None: ...

    @abstractmethod
    def in_control_mode(self, heartbeat: mavlink.MAVLink_heartbeat_message) -> bool:
        """Whether the vehicle is in the mode where the station flies it."""

    @abstractmethod
    def mode_params(self, engage: bool) -> list[float]:
        """MAV_CMD_DO_SET_MODE's parameters for the control mode (engage) or the hold."""

    def request_mode(self, net: Network, sysid: int, engage: bool) -> None:
        """Ask one vehicle for the control mode or the hold without waiting for the answer
        (a vehicle coming back over a lossy link is asked again until its heartbeat shows
        the mode, `gcs.safety.rejoin`)."""
        p = [*self.mode_params(engage), 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        net.links[sysid].mav.command_long_send(sysid, VEHICLE_COMPID, SET_MODE, 0, *p)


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


class ArduPilot(AutopilotProfile):
    """ArduPilot Copter: telemetry asked for, boot and EKF origin awaited, GUIDED_NOGPS with
    thrust as thrust and angle boost off, armed once its pre-arm checks pass.

    Differences handled (MAVLINK.md; ArduPilot GCS_MAVLink_Copter.cpp, mode_guided.cpp):
    it streams nothing until asked, so ATTITUDE, LOCAL_POSITION_NED and HIGHRES_IMU are
    requested with SET_MESSAGE_INTERVAL (intervals run on its own, possibly sped-up, clock);
    GPS_GLOBAL_ORIGIN is not streamed and exists only once the EKF has set its origin, so it is
    requested until it comes; LOCAL_POSITION_NED flows only once the EKF uses GPS, and arming
    is refused until the pre-arm checks pass (reasons in STATUSTEXT "PreArm: ..."). GUID_OPTIONS
    bit 3 (8) makes SET_ATTITUDE_TARGET's thrust mean thrust (checked on the PARAM_VALUE echo);
    ATC_ANGLE_BOOST=0 so that |f| is not multiplied by 1/cos(tilt) twice; MOT_THST_HOVER is not
    learned in this mode (use ``hover_thrust: estimate``). Its local frame is its own
    flat-earth projection about the EKF origin (``local_projection``).
    """

    name = "ardupilot"
    bytewise_params = False
    hover_param = "MOT_THST_HOVER"
    stream_before_engage = False
    local_projection = "flat_earth"

    #: Copter flight modes (HEARTBEAT custom_mode), ArduCopter/mode.h
    MODES: ClassVar[dict[int, str]] = {
        0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER",
        6: "RTL", 7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP",
        15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB",
        20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
        25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE",
    }  # fmt: skip
    GUIDED_NOGPS = 20
    LAND = 9
    BRAKE = 17
    THRUST_OPTION = 8  # GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust is thrust
    STREAM_INTERVAL_US = 20_000  # 50 Hz of vehicle time
    STREAMS = (
        mavlink.MAVLINK_MSG_ID_ATTITUDE,
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
    )
    BOOT_TIMEOUT = 120.0  # vehicle s from connection to EKF origin and position (~40 s seen)
    ARM_TIMEOUT = 60.0  # vehicle s of refused arming before giving up
    PARAM_RETRIES = 10  # parameters are not served while it initialises

    def prepare(self, net: Network, sysids: Sequence[int]) -> None:
        for sysid in sysids:
            self._set_checked(net, sysid, "GUID_OPTIONS", mavlink.MAV_PARAM_TYPE_INT32,
                              lambda old: int(old) | self.THRUST_OPTION,
                              lambda echo: int(echo) & self.THRUST_OPTION != 0)
            self._set_checked(net, sysid, "ATC_ANGLE_BOOST", mavlink.MAV_PARAM_TYPE_INT8,
                              lambda old: 0, lambda echo: int(echo) == 0)
        for message_id in self.STREAMS:
            net.require_accepted(
                net.command_long(sysids, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                 [message_id, self.STREAM_INTERVAL_US]),
                f"SET_MESSAGE_INTERVAL {mavlink.mavlink_map[message_id].msgname}",
            )
        guid_timeout = net.param_read(sysids[0], "GUID_TIMEOUT", False,
                                      retries=self.PARAM_RETRIES)
        if guid_timeout / self.speed < 1.0:
            self._report(
                f"ardupilot: GUID_TIMEOUT {guid_timeout:g} s of vehicle time is "
                f"{guid_timeout / self.speed:.2f} s of wall time at speed-up {self.speed:g}: a "
                "longer pause of the station's setpoints levels the vehicles"
            )
        self.wait_for_origin(net, sysids)

    def _set_checked(self, net: Network, sysid: int, name: str, param_type: int,
                     value: Callable[[float], float], ok: Callable[[float], bool]) -> None:
        old = net.param_read(sysid, name, False, retries=self.PARAM_RETRIES)
        echoed = net.param_set(sysid, name, value(old), param_type, False,
                               retries=self.PARAM_RETRIES)
        if not ok(echoed):
            raise LinkError(f"vehicle {sysid}: {name} = {value(old):g} not accepted "
                            f"(PARAM_VALUE echoed {echoed:g})")

    def wait_for_origin(self, net: Network, sysids: Sequence[int]) -> None:
        """Until every vehicle has reported GPS_GLOBAL_ORIGIN (requested once a wall second)
        and LOCAL_POSITION_NED (its EKF uses GPS), with a progress line every 5 s."""
        links = {s: net.links[s] for s in sysids}
        wall0 = time.monotonic()
        seen: dict[int, dict[str, float]] = {s: {} for s in sysids}

        def missing(kind: str) -> list[int]:
            return [s for s in sysids if kind not in seen[s]]

        def done() -> bool:
            now = time.monotonic() - wall0
            for s, link in links.items():
                for kind in ("GPS_GLOBAL_ORIGIN", "LOCAL_POSITION_NED"):
                    if kind in link.latest and kind not in seen[s]:
                        seen[s][kind] = now
            return not missing("GPS_GLOBAL_ORIGIN") and not missing("LOCAL_POSITION_NED")

        timeout = self.BOOT_TIMEOUT / self.speed + 5.0
        next_request = next_report = 0.0
        while not done():
            elapsed = time.monotonic() - wall0
            if elapsed > timeout:
                lost = [f"vehicle {s} at {links[s].url}: no {kind}"
                        for kind in ("GPS_GLOBAL_ORIGIN", "LOCAL_POSITION_NED")
                        for s in missing(kind)]
                raise LinkError(f"EKF origin and position not ready after {elapsed:.0f} s: "
                                + "; ".join(lost))
            if elapsed >= next_request:
                next_request = elapsed + 1.0
                for s in missing("GPS_GLOBAL_ORIGIN"):
                    links[s].mav.command_long_send(
                        s, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                        mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0)
            if elapsed >= next_report:
                next_report = elapsed + 5.0
                self._report(
                    f"ardupilot: waiting for boot and EKF origin ({elapsed:.0f} s): "
                    f"no origin yet from {missing('GPS_GLOBAL_ORIGIN')}, "
                    f"no position yet from {missing('LOCAL_POSITION_NED')}"
                )
            net.wait_for(done, 0.1)
        times = ", ".join(
            f"{s}: {seen[s]['GPS_GLOBAL_ORIGIN']:.1f}/{seen[s]['LOCAL_POSITION_NED']:.1f} s"
            for s in sysids
        )
        self._report(f"ardupilot: EKF origin/position from every vehicle ({times} wall)")

    def _set_mode(self, net: Network, sysids: Sequence[int], mode: int, what: str) -> None:
        net.require_accepted(net.command_long(sysids, SET_MODE, [MODE_FLAG, mode]), what)

    def engage(self, net: Network, sysids: Sequence[int]) -> None:
        self._set_mode(net, sysids, self.GUIDED_NOGPS, "GUIDED_NOGPS")

    def arm(self, net: Network, sysids: Sequence[int]) -> None:
        """Arm when the pre-arm checks allow it: ARM to every vehicle once a vehicle second
        until all accept in the same round (an armed vehicle accepts again, and one that
        disarmed itself meanwhile, DISARM_DELAY after arming without thrust, is armed again);
        bounded, and a refusal names each vehicle's latest STATUSTEXT reason."""
        wall0 = time.monotonic()
        timeout = self.ARM_TIMEOUT / self.speed + 5.0
        reported = 0.0
        while True:
            marks = {s: len(net.links[s].statustext) for s in sysids}
            results = net.command_long(sysids, ARM, [1, 0])
            refused = [s for s, r in results.items() if r != mavlink.MAV_RESULT_ACCEPTED]
            if not refused:
                return
            net.wait_for(lambda: False, 0.05)  # the reason follows the COMMAND_ACK
            for s in refused:
                texts = net.links[s].statustext[marks[s]:] or net.links[s].statustext
                reasons = [t for t in texts if "arm" in t.lower()]
                if reasons:
                    self.refusals[s] = reasons[-1]
            elapsed = time.monotonic() - wall0
            if elapsed > timeout:
                why = ", ".join(
                    f"vehicle {s}: {self.refusals.get(s, 'refused, no reason given')}"
                    for s in refused
                )
                raise LinkError(f"arming refused for {elapsed:.0f} s by {why}")
            if elapsed >= reported + 5.0:
                reported = elapsed
                self._report(f"ardupilot: arming refused ({elapsed:.0f} s): " + ", ".join(
                    f"vehicle {s}: {self.refusals.get(s, '?')}" for s in refused))
            net.wait_for(lambda: False, max(0.2, 1.0 / self.speed))

    def land(self, net: Network, sysids: Sequence[int]) -> None:
        self._set_mode(net, sysids, self.LAND, "LAND")

    def hold(self, net: Network, sysids: Sequence[int]) -> None:
        self._set_mode(net, sysids, self.BRAKE, "BRAKE")

    def in_control_mode(self, heartbeat: mavlink.MAVLink_heartbeat_message) -> bool:
        return heartbeat.custom_mode == self.GUIDED_NOGPS

    def mode_params(self, engage: bool) -> list[float]:
        return [MODE_FLAG, self.GUIDED_NOGPS if engage else self.BRAKE]

    def mode_name(self, custom_mode: int) -> str:
        return self.MODES.get(custom_mode, f"mode {custom_mode}")


PROFILES: dict[str, type[AutopilotProfile]] = {"px4": Px4, "ardupilot": ArduPilot}


def make_profile(
    name: str, speed: float = 1.0, report: Callable[[str], None] | None = None,
    rate_hz: float = 50.0, truth_stream: bool = False,
) -> AutopilotProfile:
    """The profile called ``name``; ``speed`` is the vehicles' clock speed-up (bounds of waits
    counted in vehicle time), ``report`` receives progress lines while it waits, ``rate_hz``
    the station's loop rate (the telemetry rate a PX4 is asked for), ``truth_stream``: also
    ask a PX4 for its simulator's ground truth (PX4 SIH)."""
    try:
        profile = PROFILES[name]()
    except KeyError:
        raise ValueError(
            f"unknown autopilot {name!r}, expected one of {sorted(PROFILES)}"
        ) from None
    profile.speed = speed
    profile.report = report
    if isinstance(profile, Px4):
        profile.rate_hz = rate_hz
        profile.truth_stream = truth_stream
    return profile
