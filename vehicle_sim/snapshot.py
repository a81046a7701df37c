"""The fleet's state at one step, as telemetry reads it.

A :class:`Snapshot` is taken at a step where messages fall due (stamped with that step's
vehicle time) and converts lazily, once for all vehicles, so that a step where only attitude
is due does not pay for geodesy; the 50 Hz messages of the whole fleet are framed from it in
one compiled pass (:meth:`Snapshot.hot_blocks`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from mavwire import geodesy
from vehicle_sim.clock import StepTime
from vehicle_sim.fleet_frames import fleet_blocks
from vehicle_sim.origins import VehicleOrigins
from vehicle_sim.telemetry_kernel import (
    attitude_telemetry,
    geodetic_telemetry,
    target_telemetry,
)

EARTH_FIELD_NED_GAUSS = np.array([0.216, 0.011, 0.425])
"""Magnetic field at PX4's default home (WMM, about 2024), NED, gauss."""
TEMPERATURE_C = 25.0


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
        self.truth: Snapshot = self
        """The fleet's true state at this step (another snapshot when the reports are an
        estimator's, :mod:`vehicle_sim.sensors`); SIM_STATE is built from it."""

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
        # One memory layout whatever the arrays are views of (the fleet's state, the setpoint
        # record): each new layout is a compilation of its own, seconds long, that warm-up
        # would not have done before the clock started.
        c = np.ascontiguousarray
        return fleet_blocks(
            per_vehicle, compid, self.time_boot_ms, self.time_usec,
            (c(self._quaternion), c(self._rates), c(self._position), c(self._velocity),
             c(self._specific_force)),
            (local_map, local_offset, alt_m),
            (c(command.eta), c(command.eta_dot), c(command.thrust)),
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
    def geodetic_deg(self) -> list[list[float]]:
        """Per vehicle, (lat deg, lon deg, alt m) of the world position, unrounded."""
        r, home_ecef = _tangent_plane(self.origins.home)
        return geodetic_telemetry(self._position, r, home_ecef, *_WGS84.tolist()).tolist()

    @cached_property
    def world_velocity(self) -> list[list[float]]:
        """Per vehicle, velocity in the simulation's NED world frame, m/s."""
        return self._velocity.tolist()

    @cached_property
    def _target(self) -> list[list[float]]:
        c = np.ascontiguousarray  # one compiled layout (see hot_blocks)
        return target_telemetry(c(self._command.eta), c(self._command.eta_dot)).tolist()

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
