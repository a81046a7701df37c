"""Telemetry streams: which messages each vehicle sends, how often, and their contents.

Rates are held as whole physics steps per vehicle and stream, so scheduling is one array
comparison per step for the whole fleet, and in lockstep the schedule is exact and the same on
every run. Message contents come from a :class:`Snapshot` of the fleet taken at the step the
messages fall due (stamped with that step's vehicle time), built lazily so that a step where
only attitude is due does not pay for geodesy.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol

import numpy as np

os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v20 import common as mavlink

from mavwire import geodesy
from vehicle_sim.clock import StepTime
from vehicle_sim.fleet_frames import HOT_IDS, fleet_blocks
from vehicle_sim.kernel import (
    attitude_telemetry,
    due_streams,
    due_streams_split,
    geodetic_telemetry,
    target_telemetry,
)
from vehicle_sim.origins import VehicleOrigins

M = mavlink
DEFAULT_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 0.5,
}
"""Default stream rates, Hz, by message id (MAVLINK.md)."""

STREAM_IDS: list[int] = list(DEFAULT_RATES_HZ)
HOT_FIRST = STREAM_IDS.index(HOT_IDS[0])
HOT_LAST = HOT_FIRST + len(HOT_IDS) - 1
assert STREAM_IDS[HOT_FIRST:HOT_LAST + 1] == list(HOT_IDS)
NEVER = np.iinfo(np.int64).max
"""``StreamSchedule.next_due`` of a stream that is off."""

# REQUEST_DATA_STREAM groups (as MAVProxy asks for them) -> our streams.
DATA_STREAM_GROUPS: dict[int, list[int]] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: [M.MAVLINK_MSG_ID_HIGHRES_IMU],
    M.MAV_DATA_STREAM_EXTENDED_STATUS: [M.MAVLINK_MSG_ID_SYS_STATUS,
                                        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE],
    M.MAV_DATA_STREAM_RAW_CONTROLLER: [M.MAVLINK_MSG_ID_ATTITUDE_TARGET],
    M.MAV_DATA_STREAM_POSITION: [M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                                 M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT],
    M.MAV_DATA_STREAM_EXTRA1: [M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION],
    M.MAV_DATA_STREAM_EXTRA2: [M.MAVLINK_MSG_ID_ATTITUDE_TARGET],
    M.MAV_DATA_STREAM_EXTRA3: [M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_HOME_POSITION,
                               M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN],
}
DATA_STREAM_GROUPS[M.MAV_DATA_STREAM_ALL] = sorted(
    {m for ids in DATA_STREAM_GROUPS.values() for m in ids}
)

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

EARTH_FIELD_NED_GAUSS = np.array([0.216, 0.011, 0.425])
"""Magnetic field at PX4's default home (WMM, about 2024), NED, gauss."""
BATTERY_MV = 16200  # a full 4S pack; the simulation has no battery model
TEMPERATURE_C = 25.0


def pressure_hpa(alt_amsl_m: float) -> float:
    """International Standard Atmosphere static pressure at ``alt_amsl_m`` m, hPa."""
    return 1013.25 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 5.25588


class StreamSchedule:
    """Stream intervals and next due steps for n vehicles; 0 interval means off."""

    def __init__(self, n: int, steps: StepTime) -> None:
        self.steps = steps
        self._col = {mid: c for c, mid in enumerate(STREAM_IDS)}
        self.default_interval = np.array(
            [steps.steps_in_seconds(1.0 / DEFAULT_RATES_HZ[mid]) for mid in STREAM_IDS]
        )
        self.interval = np.tile(self.default_interval, (n, 1))
        """(n, S) steps between sends; 0 = off."""
        self.next_due = np.zeros((n, len(STREAM_IDS)), dtype=np.int64)
        """(n, S) step at which each stream is next sent (all due at step 0); ``NEVER`` when
        the stream is off."""
        self._next = 0  # the smallest of next_due, -1 when it must be recomputed

    def __contains__(self, msg_id: int) -> bool:
        return msg_id in self._col

    def set_interval_us(self, i: int, msg_id: int, interval_us: float, k: int) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, > 0 interval in µs.

        The stream restarts at step ``k`` (sent at once) so a client sees the change."""
        c = self._col[msg_id]
        self._next = -1
        if interval_us < 0:
            self.interval[i, c] = 0
            self.next_due[i, c] = NEVER
            return
        if interval_us == 0:
            self.interval[i, c] = self.default_interval[c]
        else:
            self.interval[i, c] = self.steps.steps_in_seconds(interval_us * 1e-6)
        self.next_due[i, c] = k

    def set_rate_hz(self, i: int, msg_id: int, rate_hz: float, k: int) -> None:
        """REQUEST_DATA_STREAM semantics: rate in Hz, 0 = off."""
        self.set_interval_us(i, msg_id, 1e6 / rate_hz if rate_hz > 0 else -1, k)

    def interval_us(self, i: int, msg_id: int) -> int:
        """Current interval in µs, -1 when off (MESSAGE_INTERVAL semantics)."""
        steps = int(self.interval[i, self._col[msg_id]])
        return -1 if steps == 0 else steps * 1_000_000 // self.steps.rate_hz

    def warm_up(self) -> None:
        """Load the compiled scans of :meth:`due` now (no-op scans, nothing changes)."""
        due_streams(self.next_due.copy(), self.interval, -1)
        due_streams_split(self.next_due.copy(), self.interval, -1, HOT_FIRST, HOT_LAST, -1)

    def due_split(self, k: int, skip: int | None = None
                  ) -> tuple[list[int], list[int], list[int], int] | None:
        """:meth:`due` for framing the hot messages (``fleet_frames.HOT_IDS``, consecutive
        streams) as one block per vehicle: (the other due streams as flat indices
        vehicle * S + stream column in vehicle then stream order, per vehicle the bits of its
        due hot messages, per vehicle how many of the others come before its block, the bits
        of all vehicles or-ed), or None when nothing is due. Stream ``skip`` (a message id) is
        rescheduled but not returned."""
        nxt = self.next_step()
        if nxt is None or k < nxt:
            return None
        col = -1 if skip is None else self._col[skip]
        cold, bits, before, union, self._next = due_streams_split(
            self.next_due, self.interval, k, HOT_FIRST, HOT_LAST, col)
        return cold.tolist(), bits.tolist(), before.tolist(), union

    def next_step(self) -> int | None:
        """The earliest step any enabled stream of any vehicle is due, None if all are off."""
        nxt = self._next
        if nxt < 0:
            nxt = self._next = int(self.next_due.min())
        return None if nxt == NEVER else nxt

    def due(self, k: int) -> list[tuple[int, int]]:
        """(vehicle, message id) pairs due at step ``k``, in vehicle then stream order; each
        due stream is rescheduled one interval later (or from ``k`` if it fell behind)."""
        nxt = self.next_step()
        if nxt is None or k < nxt:
            return []
        hits, self._next = due_streams(self.next_due, self.interval, k)
        s = len(STREAM_IDS)
        ids = STREAM_IDS
        return [(f // s, ids[f % s]) for f in hits.tolist()]


@dataclass
class CommandState:
    """What the inner loop tracks per vehicle: (n, 3) ZYX (roll, pitch, yaw) rad and their
    rates rad/s, (n,) normalised collective 0..1 (zero when disarmed)."""

    eta: np.ndarray
    eta_dot: np.ndarray
    thrust: np.ndarray


@functools.cache
def _tangent_plane(home: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(R, ECEF m) of the world frame's tangent plane at ``home`` (lat deg, lon deg, alt m):
    R's rows are north, east, down in ECEF, so that ECEF = p_ned R + ECEF(home)."""
    lat, lon = math.radians(home[0]), math.radians(home[1])
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    r = np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0], [-cl * co, -cl * so, -sl]])
    return r, geodesy.geodetic_to_ecef(*home)


@functools.lru_cache(maxsize=4)
def _local_maps(origins: VehicleOrigins) -> tuple[np.ndarray, np.ndarray]:
    """(A (n, 3, 3), b (n, 3)) with local = A world + b for each vehicle, read back through
    the origins' own conversions (exactly: A's columns are the images of the unit vectors,
    b that of the origin)."""
    n = origins.n
    columns = [origins.local_velocity(np.tile(e, (n, 1))) for e in np.eye(3)]
    return np.ascontiguousarray(np.stack(columns, axis=2)), origins.local_position(np.zeros((n, 3)))


@functools.lru_cache(maxsize=4)
def _origin_altitudes(origins: VehicleOrigins) -> tuple[np.ndarray, list[int]]:
    """(n,) each vehicle's origin altitude in m and in mm (HIGHRES_IMU's pressure altitude and
    GLOBAL_POSITION_INT's relative altitude are from it)."""
    return np.array([o.alt_m for o in origins.origins]), [o.alt_mm for o in origins.origins]


_WGS84 = np.array([geodesy.WGS84_A, geodesy.WGS84_B, geodesy.WGS84_E2, geodesy.WGS84_EP2,
                   geodesy.WGS84_F])
"""WGS-84 (a m, b m, e^2, e'^2, f) for the compiled geodesy."""


class Snapshot:
    """Fleet state at one step, converted once for all vehicles and read per message.

    Conversions run when a message first needs them, on the arrays given here, not on
    copies: a snapshot describes the step it was taken at only until the physics steps
    again (the server takes one per step that sends anything)."""

    def __init__(
        self,
        k: int,
        steps: StepTime,
        position: np.ndarray,
        velocity: np.ndarray,
        quaternion: np.ndarray,
        rates: np.ndarray,
        specific_force: np.ndarray,
        landed: np.ndarray,
        origins: VehicleOrigins,
        command: CommandState,
    ) -> None:
        self.k = k
        self.time_boot_ms = steps.millis(k)
        self.time_usec = steps.micros(k)
        self._position = position
        self._velocity = velocity
        self._quaternion = quaternion
        self._rates = rates
        self._specific_force = specific_force
        self._landed = landed
        self.origins = origins
        self._command = command

    @cached_property
    def landed(self) -> list[bool]:
        """Per vehicle, on the ground."""
        return self._landed.tolist()

    @cached_property
    def _local_position(self) -> np.ndarray:
        return self.origins.local_position(self._position)

    @cached_property
    def _local_velocity(self) -> np.ndarray:
        return self.origins.local_velocity(self._velocity)

    @cached_property
    def local_position(self) -> list[list[float]]:
        """Per vehicle, position in its local NED, m."""
        return self._local_position.tolist()

    @cached_property
    def local_velocity(self) -> list[list[float]]:
        """Per vehicle, velocity in its local NED, m/s."""
        return self._local_velocity.tolist()

    def hot_blocks(self, due: list[int], seq0: list[int], sysid: list[int], compid: int,
                   landed_state: list[int] | None = None,
                   acks: tuple[list[int], list[int]] | None = None) -> tuple[bytes, list[int]]:
        """The streams ``HOT_IDS`` of every vehicle as frames, one block per vehicle: vehicle
        i's is ``data[ends[i]:ends[i + 1]]``, with the streams of bits ``due[i]`` and sequence
        numbers from ``seq0[i]`` (see fleet_frames). ``landed_state``: per vehicle, for
        EXTENDED_SYS_STATE (where due); ``acks``: per vehicle SYSTEM_TIME's (time_unix_usec,
        time_boot_ms), for bit ``ACK_BIT``."""
        n = len(due)
        local_map, local_offset = _local_maps(self.origins)
        alt_m, alt_mm = _origin_altitudes(self.origins)
        r, home_ecef = _tangent_plane(self.origins.home)
        command = self._command
        zeros = [0] * n
        unix, ms = (zeros, zeros) if acks is None else acks
        per_vehicle = np.array([due, seq0, sysid, zeros if landed_state is None else landed_state,
                                unix, ms, alt_mm], np.int64)
        return fleet_blocks(
            per_vehicle, compid, self.time_boot_ms, self.time_usec,
            (self._quaternion, self._rates, self._position, self._velocity,
             self._specific_force),
            (local_map, local_offset, alt_m),
            (command.eta, command.eta_dot, command.thrust),
            EARTH_FIELD_NED_GAUSS, TEMPERATURE_C, (r, home_ecef, _WGS84))

    @cached_property
    def quaternion(self) -> list[list[float]]:
        """Per vehicle, (w, x, y, z) FRD -> NED."""
        return self._quaternion.tolist()

    @cached_property
    def _attitude(self) -> list[list[float]]:
        # One compiled pass for the fleet: scipy's Rotation costs tens of µs a call, more
        # than everything else a telemetry step does for a few vehicles.
        return attitude_telemetry(self._quaternion, EARTH_FIELD_NED_GAUSS).tolist()

    @cached_property
    def euler(self) -> list[list[float]]:
        """Per vehicle, ZYX (roll, pitch, yaw) rad, yaw in (-pi, pi]."""
        return [row[:3] for row in self._attitude]

    @cached_property
    def rates(self) -> list[list[float]]:
        """Per vehicle, body FRD rates (p, q, r), rad/s."""
        return self._rates.tolist()

    @cached_property
    def specific_force(self) -> list[list[float]]:
        """Per vehicle, accelerometer reading in FRD, m/s^2."""
        return self._specific_force.tolist()

    @cached_property
    def magnetic_field(self) -> list[list[float]]:
        """Per vehicle, the earth field in body FRD, gauss."""
        return [row[3:] for row in self._attitude]

    @cached_property
    def geodetic(self) -> list[tuple[int, int, int]]:
        """Per vehicle, (lat degE7, lon degE7, alt mm) of the world position: what
        ``origins.geodetic`` gives, in one compiled pass (a tenth of the numpy cost)."""
        r, home_ecef = _tangent_plane(self.origins.home)
        geo = geodetic_telemetry(self._position, r, home_ecef, *_WGS84.tolist())
        return [(round(a * 1e7), round(b * 1e7), round(c * 1e3)) for a, b, c in geo.tolist()]

    @cached_property
    def _target(self) -> list[list[float]]:
        return target_telemetry(self._command.eta, self._command.eta_dot).tolist()

    @cached_property
    def target_quaternion(self) -> list[list[float]]:
        """Per vehicle, the tracked attitude as (w, x, y, z)."""
        return [row[:4] for row in self._target]

    @cached_property
    def target_rates(self) -> list[list[float]]:
        """Per vehicle, the tracked body rates, rad/s (W(eta_d) eta_d')."""
        return [row[4:] for row in self._target]

    @cached_property
    def target_thrust(self) -> list[float]:
        return self._command.thrust.tolist()


class _AutopilotState(Protocol):
    base_mode: int
    custom_mode: int
    system_status: int

    def landed_state(self, landed: bool) -> int: ...


class _RxCounts(Protocol):
    def as_tuple(self) -> tuple[int, int, int, int]: ...


class VehicleStatus(Protocol):
    """What telemetry reads from a vehicle besides the fleet state (a VehicleLink)."""

    autopilot: _AutopilotState
    rx: _RxCounts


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
}
"""Field values of the state-derived messages, by id, for ``codec.encoder(id)`` (SYSTEM_TIME
depends on the clock: the server builds it)."""
