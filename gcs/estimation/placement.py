"""From telemetry to the paper's agent state: each vehicle placed in the mission ENU frame.

Every vehicle reports LOCAL_POSITION_NED relative to its own origin (GPS_GLOBAL_ORIGIN), as
separate autopilots do. The station converts each one, exactly, through geodetic coordinates
into the tangent plane at the mission origin, never assuming a shared origin (MAVLINK.md,
Frames).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs.constants import G
from gcs.control.laws import AgentState
from mavwire.frames import ned_to_enu, yaw_enu_from_ned
from mavwire.geodesy import (
    GeodeticOrigin,
    flat_earth_to_geodetic,
    geodetic_to_ned,
    ned_between_planes,
)


@dataclass(frozen=True)
class GeodeticPoint:
    """WGS-84 latitude and longitude in degrees, altitude (AMSL) in metres."""

    lat: float
    lon: float
    alt: float

    @classmethod
    def from_origin_message(cls, msg: object) -> GeodeticPoint:
        """GPS_GLOBAL_ORIGIN / HOME_POSITION: degE7 and mm."""
        return cls(*GeodeticOrigin.from_message(msg).degrees)


@dataclass(frozen=True)
class Measurement:
    """One agent's state at one vehicle timestamp."""

    time: float  # vehicle time (time_boot_ms of LOCAL_POSITION_NED), s
    state: AgentState  # ENU world of the mission
    roll: float  # ENU/FLU Euler angles, rad (for the records)
    pitch: float


PROJECTIONS = ("tangent", "flat_earth")


class Placement:
    """Maps one vehicle's local NED into the mission's ENU frame.

    ``projection`` is how the vehicle itself relates its local NED to latitude and longitude:
    "tangent" (PX4, vehicle_sim: the local tangent plane at its origin) or "flat_earth"
    (ArduPilot's own projection, `mavwire.geodesy.flat_earth_to_geodetic`). Either way the geodetic
    point is then put into the tangent plane at the mission origin."""

    def __init__(
        self, origin: GeodeticPoint, mission_origin: GeodeticPoint, projection: str = "tangent"
    ) -> None:
        if projection not in PROJECTIONS:
            raise ValueError(f"projection: expected one of {PROJECTIONS}, got {projection!r}")
        self.origin = origin
        self.mission_origin = mission_origin
        self.flat_earth = projection == "flat_earth"
        # a tangent-plane vehicle on the mission origin needs no conversion at all
        self.shared = origin == mission_origin and not self.flat_earth

    def position_enu(self, local_ned: np.ndarray) -> np.ndarray:
        """Local NED position (m, about the vehicle's origin) -> mission ENU position (m)."""
        if self.shared:
            return ned_to_enu(local_ned)
        o, m = self.origin, self.mission_origin
        if self.flat_earth:
            lat, lon, alt = flat_earth_to_geodetic(local_ned, o.lat, o.lon, o.alt)
            return ned_to_enu(geodetic_to_ned(lat, lon, alt, m.lat, m.lon, m.alt))
        return ned_to_enu(ned_between_planes(local_ned, (o.lat, o.lon, o.alt),
                                             (m.lat, m.lon, m.alt)))

    def measure(
        self,
        local_position: mavlink.MAVLink_message,
        attitude: mavlink.MAVLink_message,
        imu: mavlink.MAVLink_message | None = None,
    ) -> Measurement:
        """LOCAL_POSITION_NED + ATTITUDE (+ HIGHRES_IMU) (NED/FRD) -> Measurement in ENU/FLU.

        Yaw rate is the Euler yaw rate, psi' = (q sin(phi) + r cos(phi)) / cos(theta) from the
        FRD body rates, with the sign flipped for ENU (yaw counter-clockwise). The
        acceleration is the accelerometer's specific force rotated into NED plus gravity:
        measured, not differentiated.
        """
        lp, att = local_position, attitude
        p = self.position_enu(np.array([lp.x, lp.y, lp.z], dtype=float))
        v = ned_to_enu(np.array([lp.vx, lp.vy, lp.vz], dtype=float))
        phi, theta = att.roll, att.pitch
        q, r = att.pitchspeed, att.yawspeed
        psi_dot_ned = (q * math.sin(phi) + r * math.cos(phi)) / math.cos(theta)
        # ATTITUDE may be sampled at another time than the position (PX4 streams them at
        # different rates): move the yaw, which C(t) = R(psi) c turns into metres, to the
        # position's time with its own rate. Equal stamps (vehicle_sim, lockstep) change nothing.
        yaw_ned = att.yaw
        skew = (lp.time_boot_ms - att.time_boot_ms) * 1e-3
        if skew != 0.0:
            yaw_ned += psi_dot_ned * skew
        acceleration = None
        if imu is not None:
            # imported here: only missions that estimate accelerations read the IMU, and
            # scipy.spatial costs about half a second of every start
            from scipy.spatial.transform import Rotation

            f_frd = np.array([imu.xacc, imu.yacc, imu.zacc], dtype=float)
            r_ned_frd = Rotation.from_euler("ZYX", [att.yaw, theta, phi])
            acceleration = ned_to_enu(r_ned_frd.apply(f_frd) + np.array([0.0, 0.0, G]))
        state = AgentState(
            position=p,
            velocity=v,
            yaw=yaw_enu_from_ned(yaw_ned),
            yaw_rate=-psi_dot_ned,
            acceleration=acceleration,
        )
        return Measurement(time=lp.time_boot_ms * 1e-3, state=state, roll=phi, pitch=-theta)
