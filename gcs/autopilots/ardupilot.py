"""ArduPilot Copter: GUIDED_NOGPS with thrust as thrust. Facts from ArduPilot
``GCS_MAVLink_Copter.cpp`` and ``mode_guided.cpp``."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import ClassVar

from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilots.base import ARM, MODE_FLAG, SET_MODE, AutopilotProfile, register
from gcs.link.network import LinkError, Network


@register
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
    attitude_type_mask = 0
    """0: attitude, all three body rates and thrust.

    ArduPilot master ``ArduCopter/GCS_MAVLink_Copter.cpp``,
    ``GCS_MAVLINK_Copter::handle_message_set_attitude_target`` (only in a guided mode):
    THROTTLE_IGNORE (64) set makes it hold (``mode_guided.init(true)``); ATTITUDE_IGNORE
    (128) set zeroes the quaternion (rate control), else a q off unit length by more than
    1e-3 holds; the three rate bits (1, 2, 4) are all or nothing: all clear passes the body
    rates as ``ang_vel_body``, all set passes zero rates, a mix holds; THRUST_BODY_SET (32)
    is not read. ``ModeGuided::set_angle`` stores them and ``ModeGuided::angle_control_run``
    calls ``AC_AttitudeControl::input_quaternion(attitude_quat, ang_vel_body)``, which uses
    the rates as the target's angular-velocity feed-forward: what the station means. The
    thrust is a climb rate unless ``set_attitude_target_provides_thrust()`` (GUID_OPTIONS
    bit 3, set in `prepare`).
    """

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
    #: ArduCopter SITL: also ask for the simulator's state, SIM_STATE (the record's truth)
    truth_stream = False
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
        if self.truth_stream:
            # best effort: only SITL has a simulator state to send (the record's truth
            # columns stay empty where it is refused); its position is lat_int / lon_int,
            # 1e-7 deg (about 1 cm), its velocity m/s
            net.command_long(sysids, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                             [mavlink.MAVLINK_MSG_ID_SIM_STATE, self.STREAM_INTERVAL_US])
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
