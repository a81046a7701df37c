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

import numpy as np

from mavwire.geodesy import DEFAULT_HOME, GeodeticOrigin, PlaneMap, ned_to_geodetic

__all__ = ["DEFAULT_HOME"]  # (with what follows) PX4 SITL's home, from mavwire.geodesy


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
        """local = M world + c for vehicle ``i``: the map from the home's plane to its
        origin's."""
        plane = PlaneMap.between(self.home, self.origins[i].degrees)
        self._m[i], self._c[i] = plane.m, plane.c

    def local_position(self, world_ned: np.ndarray) -> np.ndarray:
        """(n, 3) position in each vehicle's local NED, m, from world NED (n, 3), m."""
        return np.einsum("nij,nj->ni", self._m, world_ned) + self._c

    def local_velocity(self, world_ned: np.ndarray) -> np.ndarray:
        """(n, 3) velocity in each vehicle's local NED axes, m/s (the maps' rotation)."""
        return np.einsum("nij,nj->ni", self._m, world_ned)

    def geodetic(self, world_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lat deg, lon deg, alt m) of world NED positions (n, 3)."""
        return ned_to_geodetic(world_ned, *self.home)
