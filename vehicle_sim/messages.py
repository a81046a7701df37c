"""What each telemetry message says: its field values from a fleet
:class:`~vehicle_sim.snapshot.Snapshot` and the vehicle's own status, as PX4 fills them.

Builders return the field values in the order of the message's pymavlink constructor, for
``mavwire.codec.encoder(id)``. The simulated vehicle is healthy: every sensor PX4 reports in
SYS_STATUS is present, enabled and healthy (MAVSDK's ``telemetry.health()`` reads its
calibration, local and global position from these bits, and "armable" from PREARM_CHECK); the
GPS has a 3D fix (GPS_RAW_INT) at the simulated position; the battery is a full 4S pack
(BATTERY_STATUS, and SYS_STATUS' battery fields).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from vehicle_sim.snapshot import TEMPERATURE_C, Snapshot

M = mavlink
SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_PREARM_CHECK
)
"""Sensors reported present, enabled and healthy in SYS_STATUS (a simulated vehicle is)."""

CELLS, CELL_MV = 4, 4050
"""A full 4S pack (the simulation has no battery model)."""
BATTERY_MV = CELLS * CELL_MV
UNUSED_CELL = 0xFFFF
"""BATTERY_STATUS.voltages of a cell that does not exist (UINT16_MAX)."""
GPS_SATELLITES = 10
GPS_HDOP, GPS_VDOP = 0.8, 1.0
GPS_H_ACC_MM, GPS_V_ACC_MM, GPS_VEL_ACC_MM_S = 400, 600, 200
"""What a good 3D fix reports (PX4 SITL's simulated receiver gives figures like these)."""


def pressure_hpa(alt_amsl_m: float) -> float:
    """International Standard Atmosphere static pressure at ``alt_amsl_m`` m, hPa."""
    return 1013.25 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 5.25588


class _AutopilotState(Protocol):
    # Read-only members: the autopilot computes them (properties), telemetry only reads them.
    @property
    def base_mode(self) -> int: ...
    @property
    def custom_mode(self) -> int: ...
    @property
    def system_status(self) -> int: ...

    def landed_state(self, landed: bool) -> int: ...


class _RxCounts(Protocol):
    def as_tuple(self) -> tuple[int, int, int, int]: ...


class VehicleStatus(Protocol):
    """What telemetry reads from a vehicle besides the fleet state (a OnboardLink)."""

    @property
    def autopilot(self) -> _AutopilotState: ...
    @property
    def rx(self) -> _RxCounts: ...


Fields = tuple[Any, ...]
"""A message's field values in the order of its pymavlink constructor (see codec)."""


def _att(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    return (s.time_boot_ms, *s.euler[i], *s.rates[i])


def _attq(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    return (s.time_boot_ms, *s.quaternion[i], *s.rates[i])


def _lpn(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    return (s.time_boot_ms, *s.local_position[i], *s.local_velocity[i])


def _imu(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    alt = s.origins.origins[i].alt_m - s.local_position[i][2]
    return (s.time_usec, *s.specific_force[i], *s.rates[i], *s.magnetic_field[i],
            pressure_hpa(alt), 0.0, alt, TEMPERATURE_C, 0x1FFF)


def _gpi(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    # The simulation has no geoid: heights above the WGS-84 ellipsoid are reported as AMSL.
    lat, lon, alt = s.geodetic[i]
    u = s.local_velocity[i]
    yaw = s.euler[i][2]
    hdg = round(math.degrees(yaw) * 100.0) % 36000
    rel = alt - s.origins.origins[i].alt_mm
    return (s.time_boot_ms, lat, lon, alt, rel,
            round(u[0] * 100), round(u[1] * 100), round(u[2] * 100), hdg)


def _gps_raw(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    # A 3D fix exactly at the simulated position (no geoid: the ellipsoid height is the AMSL).
    lat, lon, alt = s.geodetic[i]
    north, east, _ = s.local_velocity[i]
    ground_speed = math.hypot(north, east)
    cog = round(math.degrees(math.atan2(east, north)) * 100.0) % 36000
    return (s.time_usec, M.GPS_FIX_TYPE_3D_FIX, lat, lon, alt, round(GPS_HDOP * 100),
            round(GPS_VDOP * 100), round(ground_speed * 100), cog, GPS_SATELLITES, alt,
            GPS_H_ACC_MM, GPS_V_ACC_MM, GPS_VEL_ACC_MM_S, 0, 0)


def _battery(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    # Unknown figures as the message defines them: temperature INT16_MAX, currents and
    # energy -1, time remaining 0.
    cells = [CELL_MV] * CELLS + [UNUSED_CELL] * (10 - CELLS)
    return (0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 0x7FFF, cells, -1, -1, -1,
            100, 0, M.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0)


def _target(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    return (s.time_boot_ms, 0, s.target_quaternion[i], *s.target_rates[i], s.target_thrust[i])


def _heartbeat(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    ap = v.autopilot
    return (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, ap.base_mode, ap.custom_mode,
            ap.system_status, 3)


def _sys_status(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    counts = v.rx.as_tuple()
    c = [min(x, 65535) for x in counts]
    return (SENSORS, SENSORS, SENSORS, 0, BATTERY_MV, -1, 100, 0, min(sum(counts), 65535),
            c[0], c[1], c[2], c[3])


def _ext_state(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    return (M.MAV_VTOL_STATE_UNDEFINED, v.autopilot.landed_state(s.landed[i]))


def _home(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    o = s.origins.origins[i]
    return (o.lat_e7, o.lon_e7, o.alt_mm, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
            s.time_usec)


def _origin(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    o = s.origins.origins[i]
    return (o.lat_e7, o.lon_e7, o.alt_mm, s.time_usec)


def _sim_state(s: Snapshot, i: int, v: VehicleStatus) -> Fields:
    # The truth (whatever the other messages report), as simulators send it: attitude,
    # specific force and rates in FRD, position as lat/lon (degE7 in lat_int/lon_int; the
    # float degrees are single precision) and AMSL altitude, velocity in NED.
    t = s.truth
    q = t.quaternion[i]
    lat, lon, alt = t.geodetic_deg[i]
    vn, ve, vd = t.world_velocity[i]
    return (*q, *t.euler[i], *t.specific_force[i], *t.rates[i], lat, lon, alt, 0.0, 0.0,
            vn, ve, vd, round(lat * 1e7), round(lon * 1e7))


BUILDERS: dict[int, Callable[[Snapshot, int, VehicleStatus], Fields]] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: _heartbeat,
    M.MAVLINK_MSG_ID_SYS_STATUS: _sys_status,
    M.MAVLINK_MSG_ID_ATTITUDE: _att,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _attq,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _lpn,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: _imu,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: _target,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _ext_state,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _gpi,
    M.MAVLINK_MSG_ID_HOME_POSITION: _home,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: _origin,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: _gps_raw,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: _battery,
    M.MAVLINK_MSG_ID_SIM_STATE: _sim_state,
}
"""Field values of the state-derived messages, by id, for ``codec.encoder(id)`` (SYSTEM_TIME
depends on the clock: the server builds it)."""
