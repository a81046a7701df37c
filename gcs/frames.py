"""Frame conventions: the paper's ENU world / FLU body versus the wire's NED world / FRD body.

The paper and the mission files use an ENU world (x east, y north, z up) and an FLU body
(x forward, y left, z up), with ZYX Euler angles (yaw, pitch, roll) and yaw counter-clockwise
from east. MAVLink and the vehicles use an NED world and an FRD body, quaternions (w, x, y, z)
rotating FRD body vectors into NED. The conversions are the two constant matrices

    T = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]   (ENU -> NED, world)
    F = diag(1, -1, -1)                       (FLU -> FRD, body)

so that p_ned = T p_enu and R_ned_frd = T R_enu_flu F. Both matrices are their own inverse.

The module also holds the WGS-84 geodesy that places each vehicle's local NED frame in the
mission's tangent plane: geodetic <-> ECEF <-> local NED, exact (no flat-earth approximation).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

ENU_TO_NED: np.ndarray = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""T: maps a world vector in ENU to NED (and back: T is an involution)."""

FLU_TO_FRD: np.ndarray = np.diag([1.0, -1.0, -1.0])
"""F: maps a body vector in FLU to FRD (and back: F is an involution)."""

# T is a reflection (det -1), so it acts on matrices, never as a Rotation of its own; the
# product T R F has det +1 and is a proper rotation again.


# --------------------------------------------------------------------------------------------
# Vectors
# --------------------------------------------------------------------------------------------
def enu_to_ned(v: ArrayLike) -> np.ndarray:
    """World vector(s) ENU -> NED, shape (..., 3): (e, n, u) -> (n, e, -u)."""
    a = np.asarray(v, dtype=float)
    return np.stack([a[..., 1], a[..., 0], -a[..., 2]], axis=-1)


def ned_to_enu(v: ArrayLike) -> np.ndarray:
    """World vector(s) NED -> ENU, shape (..., 3): (n, e, d) -> (e, n, -d)."""
    # T is its own inverse, so the same permutation and sign flip undo it.
    return enu_to_ned(v)


def flu_to_frd(v: ArrayLike) -> np.ndarray:
    """Body vector(s) FLU -> FRD, shape (..., 3): (x, y, z) -> (x, -y, -z).

    Applies to any body-frame vector, including body angular rates (rad/s)."""
    a = np.asarray(v, dtype=float)
    return np.stack([a[..., 0], -a[..., 1], -a[..., 2]], axis=-1)


def frd_to_flu(v: ArrayLike) -> np.ndarray:
    """Body vector(s) FRD -> FLU, shape (..., 3) (F is its own inverse)."""
    return flu_to_frd(v)


def body_rates_frd_from_flu(omega_flu: ArrayLike) -> np.ndarray:
    """Body angular rate FLU (rad/s) -> FRD (rad/s): (p, q, r) -> (p, -q, -r)."""
    return flu_to_frd(omega_flu)


def body_rates_flu_from_frd(omega_frd: ArrayLike) -> np.ndarray:
    """Body angular rate FRD (rad/s) -> FLU (rad/s): (p, q, r) -> (p, -q, -r)."""
    return flu_to_frd(omega_frd)


# --------------------------------------------------------------------------------------------
# Attitudes
# --------------------------------------------------------------------------------------------
def ned_frd_from_enu_flu(rotation: Rotation) -> Rotation:
    """Attitude R_enu_flu (FLU body -> ENU world) -> R_ned_frd = T R_enu_flu F."""
    return Rotation.from_matrix(ENU_TO_NED @ rotation.as_matrix() @ FLU_TO_FRD)


def enu_flu_from_ned_frd(rotation: Rotation) -> Rotation:
    """Attitude R_ned_frd (FRD body -> NED world) -> R_enu_flu = T R_ned_frd F."""
    return Rotation.from_matrix(ENU_TO_NED @ rotation.as_matrix() @ FLU_TO_FRD)


def xyzw_from_wxyz(q_wxyz: ArrayLike) -> np.ndarray:
    """Quaternion(s) (w, x, y, z) (MAVLink order) -> (x, y, z, w) (scipy order), shape (..., 4)."""
    q = np.asarray(q_wxyz, dtype=float)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def wxyz_from_xyzw(q_xyzw: ArrayLike) -> np.ndarray:
    """Quaternion(s) (x, y, z, w) (scipy order) -> (w, x, y, z) (MAVLink order), shape (..., 4)."""
    q = np.asarray(q_xyzw, dtype=float)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def rotation_enu_flu(roll: float, pitch: float, yaw: float) -> Rotation:
    """R_enu_flu from the paper's ZYX Euler angles (rad, ENU/FLU, yaw CCW from east).

    R = Rz(yaw) Ry(pitch) Rx(roll); its third column is the thrust direction of eq. (1)."""
    return Rotation.from_euler("ZYX", [yaw, pitch, roll])


def quaternion_ned_frd(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) rotating FRD body vectors into NED, for the paper's ZYX Euler
    angles (rad) of the FLU body in the ENU world.

    The sign of w is fixed non-negative so equal attitudes give equal quaternions."""
    q = wxyz_from_xyzw(ned_frd_from_enu_flu(rotation_enu_flu(roll, pitch, yaw)).as_quat())
    return -q if q[0] < 0.0 else q


def rotation_from_wxyz(q_wxyz: ArrayLike) -> Rotation:
    """scipy Rotation from a (w, x, y, z) quaternion (normalised by scipy)."""
    return Rotation.from_quat(xyzw_from_wxyz(q_wxyz))


def euler_enu_flu(q_wxyz: ArrayLike) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad, the paper's ZYX Euler angles of the FLU body in ENU, from a
    (w, x, y, z) quaternion rotating FRD body vectors into NED. Yaw in (-pi, pi]."""
    r_enu_flu = enu_flu_from_ned_frd(rotation_from_wxyz(q_wxyz))
    yaw, pitch, roll = r_enu_flu.as_euler("ZYX")
    return float(roll), float(pitch), float(yaw)


def yaw_ned_from_enu(yaw_enu: float) -> float:
    """Heading in NED (rad, clockwise from north) from ENU yaw (rad, CCW from east):
    pi/2 - yaw, not wrapped (keeps a continuous yaw continuous)."""
    return np.pi / 2.0 - yaw_enu


def yaw_enu_from_ned(yaw_ned: float) -> float:
    """ENU yaw (rad, CCW from east) from NED heading (rad, clockwise from north), not wrapped."""
    return np.pi / 2.0 - yaw_ned


# --------------------------------------------------------------------------------------------
# Geodesy: WGS-84, exact ECEF-based local tangent plane
# --------------------------------------------------------------------------------------------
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


def _ecef_to_ned_matrix(lat0_deg: float, lon0_deg: float) -> np.ndarray:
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
    return d_ecef @ _ecef_to_ned_matrix(origin_lat_deg, origin_lon_deg).T


def ned_to_geodetic(
    ned: ArrayLike, origin_lat_deg: float, origin_lon_deg: float, origin_alt_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """NED (..., 3), m, in the local tangent plane at the origin -> (lat_deg, lon_deg, alt_m)."""
    ecef = np.asarray(ned, dtype=float) @ _ecef_to_ned_matrix(
        origin_lat_deg, origin_lon_deg
    ) + geodetic_to_ecef(origin_lat_deg, origin_lon_deg, origin_alt_m)
    return ecef_to_geodetic(ecef)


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
