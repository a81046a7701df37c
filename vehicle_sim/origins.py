"""Where each vehicle's local NED frame sits: its origin, and the map from the shared world.

The physics runs every vehicle in one shared world frame: NED in the tangent plane at the
configured home (the mission origin). Each vehicle reports positions relative to its own
origin (as a real EKF does), announced in GPS_GLOBAL_ORIGIN and HOME_POSITION:

- shared origins (default): every origin is the home, so local NED = world NED;
- distinct origins: each origin is the geodetic point under the vehicle's spawn position
  (on the ground, z = 0), quantised to what the wire carries (degE7, mm), and the local
  position is computed from that quantised origin, so a station converting back through the
  reported numbers agrees with the truth to far better than 0.1 mm.

World NED (home plane) -> ECEF -> local NED (origin plane) is a rigid motion, so each map
is held as local = M world + c, exact up to rounding, and costs one matrix product.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.frames import geodetic_to_ned, ned_to_geodetic

DEFAULT_HOME = (47.397742, 8.545594, 488.0)
"""PX4 SITL's default home: latitude deg, longitude deg, altitude m (WGS-84)."""

_BASIS_M = 1000.0  # long basis vectors keep the rounding of the ECEF round trip negligible


@dataclass(frozen=True)
class GeodeticOrigin:
    """An origin as sent on the wire: latitude/longitude in degE7, altitude in mm."""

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

    @classmethod
    def quantised(cls, lat_deg: float, lon_deg: float, alt_m: float) -> GeodeticOrigin:
        return cls(round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1e3))


class VehicleOrigins:
    """Per-vehicle origins and the world -> local maps, over n vehicles."""

    def __init__(
        self,
        home: tuple[float, float, float],
        spawn_world_ned: np.ndarray,
        distinct: bool,
    ) -> None:
        """``home`` (lat deg, lon deg, alt m); ``spawn_world_ned`` (n, 3) NED m in the home
        plane; ``distinct`` gives each vehicle the quantised point under its spawn."""
        self.home = home
        """Home (lat deg, lon deg, alt m): the world frame's tangent point, as configured."""
        n = len(spawn_world_ned)
        self.n = n
        self.distinct = distinct
        self.origins: list[GeodeticOrigin] = []
        self._m = np.tile(np.eye(3), (n, 1, 1))
        self._c = np.zeros((n, 3))
        if not distinct:
            self.origins = [GeodeticOrigin.quantised(*home)] * n
            # The world frame is the home plane; with the home as every origin the maps are
            # identities, except the sub-cm offset quantising the home itself introduces.
            for i in range(n):
                self._fit(i)
            return
        ground = np.array(spawn_world_ned, dtype=float)
        ground[:, 2] = 0.0
        lat, lon, alt = ned_to_geodetic(ground, *home)
        for i in range(n):
            self.origins.append(GeodeticOrigin.quantised(float(lat[i]), float(lon[i]),
                                                         float(alt[i])))
            self._fit(i)

    def _fit(self, i: int) -> None:
        """local = M world + c for vehicle ``i``, from four exact point conversions."""
        o = self.origins[i]
        pts = np.vstack([np.zeros(3), _BASIS_M * np.eye(3)])
        lat, lon, alt = ned_to_geodetic(pts, *self.home)
        local = geodetic_to_ned(lat, lon, alt, o.lat_deg, o.lon_deg, o.alt_m)
        self._c[i] = local[0]
        self._m[i] = ((local[1:] - local[0]) / _BASIS_M).T

    def local_position(self, world_ned: np.ndarray) -> np.ndarray:
        """(n, 3) position in each vehicle's local NED, m, from world NED (n, 3), m."""
        return np.einsum("nij,nj->ni", self._m, world_ned) + self._c

    def local_velocity(self, world_ned: np.ndarray) -> np.ndarray:
        """(n, 3) velocity in each vehicle's local NED axes, m/s (the maps' rotation)."""
        return np.einsum("nij,nj->ni", self._m, world_ned)

    def geodetic(self, world_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lat deg, lon deg, alt m) of world NED positions (n, 3)."""
        return ned_to_geodetic(world_ned, *self.home)
