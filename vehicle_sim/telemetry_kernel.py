"""Compiled telemetry conversions: attitude, tracked target and geodetic position.

What telemetry needs per vehicle and step (ZYX angles and a field in body axes from a
quaternion, the tracked attitude's quaternion and body rates, latitude, longitude and altitude
from a world NED position), written out per vehicle and compiled with numba: one call for the
fleet instead of a dozen numpy calls (`snapshot.Snapshot`), and the same row functions inside
the compiled framing (`fleet_frames`). Each is tested equal to scipy or `mavwire.frames`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from mavwire.jit_cache import disk_cache_available

# Compiled code is cached on disk (beside this file, or numba's user cache directory), so
# only a first start compiles; where no cache directory is writable it compiles in memory.
_CACHE = disk_cache_available(__file__)


# -- telemetry ------------------------------------------------------------------------------
# One vehicle's conversions write into a row ``out`` so that the fleet functions below and the
# compiled framing (`fleet_frames`) share them: the same numbers whichever path frames them.
@numba.njit(cache=_CACHE)
def attitude_row(out: np.ndarray, w: float, x: float, y: float, z: float, bx: float, by: float,
                 bz: float) -> None:
    """``out[:6]``: ZYX (roll, pitch, yaw) rad of quaternion (w, x, y, z) FRD -> NED (any
    norm), as scipy's ``as_euler("ZYX")`` gives them (roll and yaw in (-pi, pi], the closed form
    of `setpoints.euler_from_wxyz`), then the NED vector (bx, by, bz) in body axes, R^T b."""
    s = 1.0 / (w * w + x * x + y * y + z * z)
    r00 = 1.0 - 2.0 * (y * y + z * z) * s
    r01 = 2.0 * (x * y - w * z) * s
    r02 = 2.0 * (x * z + w * y) * s
    r10 = 2.0 * (x * y + w * z) * s
    r11 = 1.0 - 2.0 * (x * x + z * z) * s
    r12 = 2.0 * (y * z - w * x) * s
    r20 = 2.0 * (x * z - w * y) * s
    r21 = 2.0 * (y * z + w * x) * s
    r22 = 1.0 - 2.0 * (x * x + y * y) * s
    # + 0.0 turns atan2's -0.0 into the +0.0 scipy reports (level vehicles, on the wire)
    out[0] = math.atan2(r21, r22) + 0.0
    out[1] = math.atan2(-r20, math.sqrt(r21 * r21 + r22 * r22)) + 0.0
    out[2] = math.atan2(r10, r00) + 0.0
    out[3] = r00 * bx + r10 * by + r20 * bz
    out[4] = r01 * bx + r11 * by + r21 * bz
    out[5] = r02 * bx + r12 * by + r22 * bz


@numba.njit(cache=_CACHE)
def target_row(out: np.ndarray, ph: float, th: float, ps: float, phd: float, thd: float,
               psd: float) -> None:
    """``out[:7]``: the quaternion (w, x, y, z) of ZYX angles (roll, pitch, yaw) rad, as
    scipy's ``from_euler("ZYX", (yaw, pitch, roll))`` composes it (no sign change for yaw
    beyond +-pi), then the body rates W(eta) eta' rad/s of the angle rates."""
    cr, sr = math.cos(0.5 * ph), math.sin(0.5 * ph)
    cp, sp = math.cos(0.5 * th), math.sin(0.5 * th)
    cy, sy = math.cos(0.5 * ps), math.sin(0.5 * ps)
    out[0] = cy * cp * cr + sy * sp * sr
    out[1] = cy * cp * sr - sy * sp * cr
    out[2] = cy * sp * cr + sy * cp * sr
    out[3] = sy * cp * cr - cy * sp * sr
    sph, cph = math.sin(ph), math.cos(ph)
    sth, cth = math.sin(th), math.cos(th)
    out[4] = phd - sth * psd
    out[5] = cph * thd + sph * cth * psd
    out[6] = -sph * thd + cph * cth * psd


@numba.njit(cache=_CACHE)
def geodetic_row(out: np.ndarray, north: float, east: float, down: float,
                 ned_to_ecef: np.ndarray, home_ecef: np.ndarray, a: float, b: float, e2: float,
                 ep2: float, f: float) -> None:
    """``out[:3]``: (lat deg, lon deg, alt m) of a world NED point m: ECEF = p R + home
    (``ned_to_ecef`` R (3, 3) with rows N, E, D in ECEF), then Bowring's iteration on the
    ellipsoid (a, b, e^2, e'^2, f); `mavwire.geodesy.ned_to_geodetic` step for step."""
    r = ned_to_ecef
    x = (north * r[0, 0] + east * r[1, 0] + down * r[2, 0]) + home_ecef[0]
    y = (north * r[0, 1] + east * r[1, 1] + down * r[2, 1]) + home_ecef[1]
    z = (north * r[0, 2] + east * r[1, 2] + down * r[2, 2]) + home_ecef[2]
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    beta = math.atan2(z * a, p * b)
    lat = beta
    for _ in range(4):
        lat = math.atan2(z + ep2 * b * math.sin(beta) ** 3, p - e2 * a * math.cos(beta) ** 3)
        beta = math.atan2((1.0 - f) * math.sin(lat), math.cos(lat))
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    nu = a / math.sqrt(1.0 - e2 * sin_lat**2)
    out[0] = math.degrees(lat)
    out[1] = math.degrees(lon)
    out[2] = p * cos_lat + z * sin_lat - a**2 / nu


@numba.njit(cache=_CACHE)
def attitude_telemetry(quaternion: np.ndarray, field_ned: np.ndarray) -> np.ndarray:
    """(n, 6) per vehicle: `attitude_row` of quaternions (n, 4) and the NED vector
    ``field_ned`` (3,)."""
    n = quaternion.shape[0]
    out = np.empty((n, 6))
    for i in range(n):
        attitude_row(out[i], quaternion[i, 0], quaternion[i, 1], quaternion[i, 2],
                     quaternion[i, 3], field_ned[0], field_ned[1], field_ned[2])
    return out


@numba.njit(cache=_CACHE)
def target_telemetry(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """(n, 7) per vehicle: `target_row` of ZYX angles ``eta`` (n, 3) and their rates."""
    n = eta.shape[0]
    out = np.empty((n, 7))
    for i in range(n):
        target_row(out[i], eta[i, 0], eta[i, 1], eta[i, 2], eta_dot[i, 0], eta_dot[i, 1],
                   eta_dot[i, 2])
    return out


@numba.njit(cache=_CACHE)
def geodetic_telemetry(world_ned: np.ndarray, ned_to_ecef: np.ndarray, home_ecef: np.ndarray,
                       a: float, b: float, e2: float, ep2: float, f: float) -> np.ndarray:
    """(n, 3) per vehicle: `geodetic_row` of world NED positions (n, 3) m."""
    n = world_ned.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        geodetic_row(out[i], world_ned[i, 0], world_ned[i, 1], world_ned[i, 2], ned_to_ecef,
                     home_ecef, a, b, e2, ep2, f)
    return out
