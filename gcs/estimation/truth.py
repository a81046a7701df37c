"""The simulator's truth beside the reports: SIM_STATE (or HIL_STATE_QUATERNION) placed in
the mission's ENU frame.

Simulators (ArduPilot SITL, vehicle_sim when its vehicles report an estimator's output) send
their true state as SIM_STATE; PX4's SIH sends its ground truth as HIL_STATE_QUATERNION
(latitude and longitude degE7, altitude mm, velocity NED cm/s) when asked for it; the record
keeps it beside what the station flew on, so that
an estimator's error can be told apart from the formation's. Real autopilots do not send it:
the columns then stay empty and nothing else changes. Its position is latitude and longitude
in degE7 (``lat_int``, ``lon_int``; the float degrees are single precision, metres off), so
the truth is quantised to about 1.1 cm north and 0.75 cm east at 47 deg latitude.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs.estimation.placement import GeodeticPoint
from mavwire.frames import ned_to_enu
from mavwire.geodesy import geodetic_to_ned

__all__ = ["TRUTH_COLUMNS", "truth_enu"]

#: Per agent, the truth's columns in log.csv (after the timing columns), ENU m and m/s.
TRUTH_COLUMNS: tuple[str, ...] = ("true_x", "true_y", "true_z", "true_vx", "true_vy", "true_vz")


def truth_enu(msg: Any, origin: GeodeticPoint) -> np.ndarray:
    """(6,) true position (ENU m about the mission origin) and velocity (ENU m/s) of a
    SIM_STATE or HIL_STATE_QUATERNION message; NaN without one (or one without lat_int /
    lon_int)."""
    if msg is None:
        return np.full(6, np.nan)
    if msg.get_type() == "HIL_STATE_QUATERNION":
        ned = geodetic_to_ned(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3,
                              origin.lat, origin.lon, origin.alt)
        v = np.array([msg.vx, msg.vy, msg.vz], dtype=float) / 100.0
        return np.concatenate([ned_to_enu(np.asarray(ned, dtype=float)), ned_to_enu(v)])
    lat_e7, lon_e7 = getattr(msg, "lat_int", 0), getattr(msg, "lon_int", 0)
    if lat_e7 == 0 and lon_e7 == 0:
        return np.full(6, np.nan)
    ned = geodetic_to_ned(lat_e7 * 1e-7, lon_e7 * 1e-7, float(msg.alt),
                          origin.lat, origin.lon, origin.alt)
    v = np.array([msg.vn, msg.ve, msg.vd], dtype=float)
    return np.concatenate([ned_to_enu(np.asarray(ned, dtype=float)), ned_to_enu(v)])
