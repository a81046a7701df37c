"""Where a local NED frame sits on the earth: WGS-84 geodesy, the wire's origins, and the maps
between the local tangent planes of two origins.

Both sides need it: the simulator reports each vehicle's position about its own origin
(GPS_GLOBAL_ORIGIN), the station places each one in the mission's tangent plane from that
origin. Conversions are exact, through ECEF (no flat-earth approximation). Angles in degrees,
heights in metres above the ellipsoid, NED in metres; the wire carries origins as degE7 and mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

Origin = tuple[float, float, float]
"""A tangent point: latitude deg, longitude deg, altitude m."""

DEFAULT_HOME: Origin = (47.397742, 8.545594, 488.0)
"""Where both sides put the world when nothing says otherwise: PX4 SITL's default home,
latitude deg, longitude deg, altitude m (WGS-84)."""

G = 9.81
"""Gravitational acceleration both sides fly in, m/s^2 (the paper's value)."""

WGS84_A: float = 6378137.0
"""Semi-major axis, m."""
WGS84_F: float = 1.0 / 298.257223563
"""Flattening."""
WGS84_B: float = WGS84_A * (1.0 - WGS84_F)
"""Semi-minor axis, m."""
WGS84_E2: float = WGS84_F * (2.0 - WGS84_F)
"""First eccentricity squared."""
WGS84_EP2: float = WGS84_E2 / (1.0 - WGS84_E2)
"""Second eccentricity squared."""


def geodetic_to_ecef(lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike) -> np.ndarray:
    """Geodetic latitude/longitude (deg) and height above the ellipsoid (m) -> ECEF (..., 3), m."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    h = np.asarray(alt_m, dtype=float)
    sin_lat = np.sin(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat**2)  # prime-vertical radius of curvature
    x = (n + h) * np.cos(lat) * np.cos(lon)
    y = (n + h) * np.cos(lat) * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * sin_lat
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(ecef: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF (..., 3), m -> (lat_deg, lon_deg, alt_m) on WGS-84.

    Bowring's parametric-latitude iteration: from his closed-form start, three iterations
    reach machine precision for any point from the earth's centre region out to orbit
    (the error shrinks by roughly e'^2 ~ 7e-3 squared each step)."""
    p_ecef = np.asarray(ecef, dtype=float)
    x, y, z = p_ecef[..., 0], p_ecef[..., 1], p_ecef[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    beta = np.arctan2(z * WGS84_A, p * WGS84_B)  # parametric (reduced) latitude, first guess
    lat = beta
    for _ in range(4):
        lat = np.arctan2(
            z + WGS84_EP2 * WGS84_B * np.sin(beta) ** 3,
            p - WGS84_E2 * WGS84_A * np.cos(beta) ** 3,
        )
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat), np.cos(lat))
    sin_lat, cos_lat = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat**2)
    # Height along the normal, written so it stays accurate at both the equator and the poles.
    h = p * cos_lat + z * sin_lat - WGS84_A**2 / n
    return np.degrees(lat), np.degrees(lon), h


def ecef_to_ned_matrix(lat0_deg: float, lon0_deg: float) -> np.ndarray:
    """Rotation taking an ECEF vector to the NED axes at (lat0, lon0); rows are N, E, D."""
    lat, lon = np.radians(lat0_deg), np.radians(lon0_deg)
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    return np.array(
        [
            [-sl * co, -sl * so, cl],  # north
            [-so, co, 0.0],  # east
            [-cl * co, -cl * so, -sl],  # down
        ]
    )


def geodetic_to_ned(
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_m: ArrayLike,
    origin_lat_deg: float,
    origin_lon_deg: float,
    origin_alt_m: float,
) -> np.ndarray:
    """Geodetic point(s) (deg, deg, m above the ellipsoid) -> NED (..., 3), m, in the local
    tangent plane at the origin (exact, through ECEF)."""
    d_ecef = geodetic_to_ecef(lat_deg, lon_deg, alt_m) - geodetic_to_ecef(
        origin_lat_deg, origin_lon_deg, origin_alt_m
    )
    return d_ecef @ ecef_to_ned_matrix(origin_lat_deg, origin_lon_deg).T


def ned_to_geodetic(
    ned: ArrayLike, origin_lat_deg: float, origin_lon_deg: float, origin_alt_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """NED (..., 3), m, in the local tangent plane at the origin -> (lat_deg, lon_deg, alt_m)."""
    ecef = np.asarray(ned, dtype=float) @ ecef_to_ned_matrix(
        origin_lat_deg, origin_lon_deg
    ) + geodetic_to_ecef(origin_lat_deg, origin_lon_deg, origin_alt_m)
    return ecef_to_geodetic(ecef)


def ned_between_planes(ned: ArrayLike, origin_from: Origin, origin_to: Origin) -> np.ndarray:
    """Point(s) (..., 3), m, NED in the tangent plane at ``origin_from`` -> NED in the tangent
    plane at ``origin_to`` (exact, through geodetic coordinates)."""
    lat, lon, alt = ned_to_geodetic(ned, *origin_from)
    return geodetic_to_ned(lat, lon, alt, *origin_to)


_BASIS_M = 1000.0  # long basis vectors keep the rounding of the ECEF round trip negligible


@dataclass(frozen=True)
class PlaneMap:
    """p_to = M p_from + c between the NED tangent planes of two origins: a rigid motion
    (rotation M, offset c m), so one matrix product converts any point (and M alone any
    velocity), exact up to rounding."""

    m: np.ndarray
    c: np.ndarray

    @classmethod
    def between(cls, origin_from: Origin, origin_to: Origin) -> PlaneMap:
        """The map fitted from four exact point conversions (the origin and one point 1 km
        along each axis)."""
        pts = np.vstack([np.zeros(3), _BASIS_M * np.eye(3)])
        to = ned_between_planes(pts, origin_from, origin_to)
        return cls(m=((to[1:] - to[0]) / _BASIS_M).T, c=to[0])

    def point(self, ned: ArrayLike) -> np.ndarray:
        """(..., 3) point(s) NED m in the target plane."""
        return np.asarray(ned, dtype=float) @ self.m.T + self.c

    def vector(self, ned: ArrayLike) -> np.ndarray:
        """(..., 3) vector(s) (velocity, displacement) in the target plane's axes."""
        return np.asarray(ned, dtype=float) @ self.m.T


@dataclass(frozen=True)
class GeodeticOrigin:
    """An origin as the wire carries it (GPS_GLOBAL_ORIGIN, HOME_POSITION): latitude and
    longitude in degE7, altitude in mm."""

    lat_e7: int
    lon_e7: int
    alt_mm: int

    @property
    def lat_deg(self) -> float:
        return self.lat_e7 * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.lon_e7 * 1e-7

    @property
    def alt_m(self) -> float:
        return self.alt_mm * 1e-3

    @property
    def degrees(self) -> Origin:
        """(lat deg, lon deg, alt m)."""
        return self.lat_deg, self.lon_deg, self.alt_m

    @classmethod
    def quantised(cls, lat_deg: float, lon_deg: float, alt_m: float) -> GeodeticOrigin:
        """The nearest origin the wire can carry (degE7 quantises to about 1 cm)."""
        return cls(round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1e3))

    @classmethod
    def from_message(cls, msg: object) -> GeodeticOrigin:
        """From a GPS_GLOBAL_ORIGIN or HOME_POSITION message (``latitude``, ``longitude``,
        ``altitude``)."""
        return cls(msg.latitude, msg.longitude, msg.altitude)  # type: ignore[attr-defined]


# -- ArduPilot's local frame ------------------------------------------------------------------
# ArduPilot places its local NED about the EKF origin with a flat-earth projection of its own
# (AP_Common Location: get_distance_NE, offset_latlng), not the tangent plane: one degree of
# latitude is a fixed LOCATION_SCALING_FACTOR metres (a sphere of radius 6378100 m) and a degree
# of longitude that times cos(mean latitude). Against WGS-84 its north scale is about 0.3 % long
# (13 mm over 4 m at 35 deg latitude), so vehicles are placed through it, not the tangent plane.
ARDUPILOT_SCALING_M_PER_DEG: float = 0.011131884502145034 * 1e7
"""Metres per degree of latitude in ArduPilot's flat-earth projection (LOCATION_SCALING_FACTOR
is per 1e-7 degree)."""


def flat_earth_to_geodetic(
    ned: ArrayLike, origin_lat_deg: float, origin_lon_deg: float, origin_alt_m: float
) -> tuple[float, float, float]:
    """ArduPilot local NED (m about its EKF origin) -> (lat_deg, lon_deg, alt_m), the inverse of
    its get_distance_NE: north = dlat k, east = dlon k cos((lat0 + lat) / 2), down = -dalt."""
    n, e, d = (float(x) for x in np.asarray(ned, dtype=float))
    lat = origin_lat_deg + n / ARDUPILOT_SCALING_M_PER_DEG
    scale = max(0.01, math.cos(math.radians(0.5 * (origin_lat_deg + lat))))
    lon = origin_lon_deg + e / (ARDUPILOT_SCALING_M_PER_DEG * scale)
    return lat, lon, origin_alt_m - d


def geodetic_to_flat_earth(
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    origin_lat_deg: float,
    origin_lon_deg: float,
    origin_alt_m: float,
) -> np.ndarray:
    """(lat_deg, lon_deg, alt_m) -> ArduPilot local NED about the origin, m (get_distance_NE)."""
    scale = max(0.01, math.cos(math.radians(0.5 * (origin_lat_deg + lat_deg))))
    k = ARDUPILOT_SCALING_M_PER_DEG
    return np.array(
        [(lat_deg - origin_lat_deg) * k, (lon_deg - origin_lon_deg) * k * scale,
         origin_alt_m - alt_m]
    )
