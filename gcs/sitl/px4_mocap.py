"""A simulated motion-capture system for PX4 SIH: each vehicle's true pose fed to its EKF.

Formation flight is mostly flown indoors, on a motion-capture system (Vicon, OptiTrack)
whose poses reach PX4's EKF2 as external vision (MAVLink ODOMETRY), GPS and baro off. SIH's
GPS, by contrast, is white noise of 0.2 m (horizontal) and 0.5 m (vertical) at 8 Hz, which
leaves each EKF 12-17 cm off the truth: far above the centimetres a formation law is judged
by. This module is the motion-capture system of that simulated world:

- PX4's SIH display link (UDP 19450 + N -> 19410 + N, its start-up scripts) streams SIH's
  ground truth as HIL_STATE_QUATERNION; the bridge asks for it at ``rate_hz``.
- Each sample goes back on the same link as ODOMETRY (estimator type VISION: PX4's
  ``mavlink_receiver.cpp`` routes only VISION and VIO to the EKF, MOCAP elsewhere), position
  NED about the vehicle's home, velocity NED, attitude, with optional white noise (seeded).
- Before the first pose, the EKF origin is set to the home (SET_GPS_GLOBAL_ORIGIN, repeated
  until PX4 reports it in GPS_GLOBAL_ORIGIN): PX4 arms a GPS-free vehicle only with an origin,
  and the station places every vehicle from that origin as it does with GPS.

The lat/lon of HIL_STATE_QUATERNION are 1e-7 deg integers: a 1.1 cm step in latitude, so
the fed position carries up to 5.6 mm of rounding north and 3.8 mm east at 47 deg.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavwire.geodesy import geodetic_to_ned

HOST = "127.0.0.1"
COMPONENT = mavlink.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
ORIGIN_RETRY_S = 0.2

PARAMS: dict[str, float] = {
    "EKF2_GPS_CTRL": 0,  # GPS not fused
    "EKF2_BARO_CTRL": 0,  # nor the baro
    "EKF2_EV_CTRL": 15,  # external vision: horizontal and vertical position, velocity, yaw
    "EKF2_HGT_REF": 3,  # height from vision
    "EKF2_MAG_TYPE": 5,  # no magnetometer fusion: vision gives the yaw
    "SYS_HAS_MAG": 0,
    "EKF2_EV_DELAY": 0,  # ms: the pose is sent as it arrives, on loopback
    "EKF2_EV_NOISE_MD": 1,  # noise from the parameters below, not the message
    "EKF2_EVP_NOISE": 0.01,  # m: PX4's lowest
    "EKF2_EVV_NOISE": 0.01,  # m/s
    "EKF2_EVA_NOISE": 0.05,  # rad: PX4's lowest
}
"""EKF2 and system parameters for a vehicle flying on motion capture alone."""


def display_ports(instance: int) -> tuple[int, int]:
    """(PX4's local port, the remote port it sends to) of instance N's SIH display link."""
    return 19450 + instance, 19410 + instance


@dataclass
class _Vehicle:
    sysid: int
    home: tuple[float, float, float]  # deg, deg, m AMSL
    sock: socket.socket
    px4: tuple[str, int]
    origin_seen: bool = False
    last_origin_try: float = 0.0
    poses: int = 0


@dataclass
class MocapBridge:
    """Motion capture for PX4 SIH instances ``sysid - 1``: a thread that answers each
    vehicle's ground truth with an ODOMETRY (see the module doc)."""

    homes: dict[int, tuple[float, float, float]]
    rate_hz: float = 50.0
    noise_m: float = 0.0
    seed: int = 0
    _vehicles: list[_Vehicle] = field(default_factory=list)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def start(self) -> None:
        for sysid, home in sorted(self.homes.items()):
            local, remote = display_ports(sysid - 1)
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind((HOST, remote))
            sock.setblocking(False)
            self._vehicles.append(_Vehicle(sysid, home, sock, (HOST, local)))
        self._thread = threading.Thread(target=self._run, name="mocap", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        for v in self._vehicles:
            v.sock.close()

    def poses(self) -> dict[int, int]:
        """Poses sent to each vehicle so far."""
        return {v.sysid: v.poses for v in self._vehicles}

    def origins_set(self) -> list[int]:
        """Vehicles whose EKF reports the origin."""
        return [v.sysid for v in self._vehicles if v.origin_seen]

    def _run(self) -> None:
        codec = mavlink.MAVLink(None, srcSystem=255, srcComponent=COMPONENT)
        parsers = {v.sysid: mavlink.MAVLink(None) for v in self._vehicles}
        rng = np.random.default_rng(self.seed)
        interval_us = round(1e6 / self.rate_hz)
        asked: set[int] = set()
        while not self._stop.is_set():
            busy = False
            for v in self._vehicles:
                try:
                    data = v.sock.recv(2048)
                except BlockingIOError:
                    continue
                busy = True
                if v.sysid not in asked:
                    # the link streams the truth at 25 Hz unless asked for more
                    self._send(v, codec, mavlink.MAVLink_command_long_message(
                        v.sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                        mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, interval_us, 0, 0, 0, 0, 0))
                    asked.add(v.sysid)
                try:
                    messages = parsers[v.sysid].parse_buffer(data) or []
                except mavlink.MAVError:
                    continue
                for msg in messages:
                    self._handle(v, codec, msg, rng)
            if not busy:
                time.sleep(0.001)

    def _handle(self, v: _Vehicle, codec: mavlink.MAVLink, msg: Any,
                rng: np.random.Generator) -> None:
        kind = msg.get_type()
        if kind == "GPS_GLOBAL_ORIGIN":
            v.origin_seen = True
            return
        if kind != "HIL_STATE_QUATERNION":
            return
        if not v.origin_seen:
            # the pose waits for the origin, so that the EKF starts in the home's frame
            now = time.monotonic()
            if now - v.last_origin_try >= ORIGIN_RETRY_S:
                v.last_origin_try = now
                lat, lon, alt = v.home
                self._send(v, codec, mavlink.MAVLink_set_gps_global_origin_message(
                    v.sysid, round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0))
                self._send(v, codec, mavlink.MAVLink_command_long_message(
                    v.sysid, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0))
            return
        s = msg
        ned = np.asarray(geodetic_to_ned(s.lat * 1e-7, s.lon * 1e-7, s.alt * 1e-3, *v.home),
                         dtype=float).ravel()
        if self.noise_m > 0.0:
            ned = ned + rng.normal(0.0, self.noise_m, 3)
        unknown = [float("nan")] + [0.0] * 20  # covariances: PX4 takes the parameters
        self._send(v, codec, mavlink.MAVLink_odometry_message(
            s.time_usec, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_NED,
            float(ned[0]), float(ned[1]), float(ned[2]), list(s.attitude_quaternion),
            s.vx / 100.0, s.vy / 100.0, s.vz / 100.0, s.rollspeed, s.pitchspeed, s.yawspeed,
            unknown, unknown, 0, mavlink.MAV_ESTIMATOR_TYPE_VISION, 100))
        v.poses += 1

    @staticmethod
    def _send(v: _Vehicle, codec: mavlink.MAVLink, msg: mavlink.MAVLink_message) -> None:
        # PX4 not listening yet (booting) or gone (stopping): the next sample retries
        with contextlib.suppress(OSError):
            v.sock.sendto(msg.pack(codec), v.px4)


def bridge_ports(sysids: Sequence[int]) -> list[int]:
    """The UDP ports the bridge binds for these vehicles."""
    return [display_ports(s - 1)[1] for s in sysids]
