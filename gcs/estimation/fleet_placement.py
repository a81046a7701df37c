"""From every vehicle's telemetry to the fleet's state arrays, once per tick.

`FleetPlacement.measure` does for all vehicles what `gcs.estimation.placement.Placement.measure`
does
for one: LOCAL_POSITION_NED + ATTITUDE (+ HIGHRES_IMU), NED/FRD, to positions, velocities,
yaws, yaw rates and measured accelerations in the mission's ENU frame, as arrays with one row
per agent in the evaluation order. Vehicles whose origin is not the mission's are placed by
their own `Placement` (exact geodesy, one row each); the rest, the common case, by the
permutation ENU <-> NED on all rows at once. `tests/estimation/test_fleet_estimation.py` checks the
result against `Placement.measure` to 1e-12.

With ``mocap`` the positions and velocities are a motion-capture lab's instead of the
autopilots' estimates: each vehicle's PX4 SIH ground truth (HIL_STATE_QUATERNION, the pose
the lab's bridge feeds its EKF, `gcs.sitl.px4_mocap`), put in its local NED about its own EKF
origin and then placed like LOCAL_POSITION_NED. It keeps LOCAL_POSITION_NED's time stamp
(HIL_STATE_QUATERNION's time_usec is not on the vehicle's boot clock; both stream at the
tick rate, so the pose is at most a sample newer than the stamp says). A vehicle whose
pose has not come yet flies on its estimate.

The result, `FleetMeasurement`, is also a read-only mapping sysid -> `Measurement` (built on
access), for code that looks at one vehicle.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from operator import attrgetter
from typing import Any

import numpy as np

from gcs.constants import G
from gcs.control.fleet import FleetState
from gcs.control.laws import AgentState
from gcs.control.rotations import rotate_zyx
from gcs.estimation.latency import MAX_GAP_S, YawAcceleration, move_yaw
from gcs.estimation.placement import Measurement, Placement
from gcs.estimation.velocity_observer import VelocityObserver
from mavwire.geodesy import geodetic_to_ned

_POSITION = attrgetter("time_boot_ms", "x", "y", "z", "vx", "vy", "vz")
_ATTITUDE = attrgetter("roll", "pitch", "yaw", "pitchspeed", "yawspeed", "time_boot_ms")
_IMU = attrgetter("xacc", "yacc", "zacc", "time_usec")
_NO_IMU = (math.nan, math.nan, math.nan, math.nan)


class FleetMeasurement(Mapping[int, Measurement]):
    """Every agent's state at its own latest vehicle timestamp; rows in `agents` order."""

    def __init__(self, agents: Sequence[int], time: np.ndarray, state: FleetState,
                 roll: np.ndarray, pitch: np.ndarray, specific_force_up: np.ndarray,
                 imu_time: np.ndarray | None = None) -> None:
        self.agents = list(agents)
        self.time = time
        """(N,) vehicle time of LOCAL_POSITION_NED, s."""
        self.state = state
        """ENU state arrays."""
        self.roll, self.pitch = roll, pitch
        """(N,) measured ENU/FLU Euler roll and pitch, rad (for the records)."""
        self.specific_force_up = specific_force_up
        """(N,) specific force along body up, m/s^2 (-zacc of HIGHRES_IMU); NaN without it."""
        self.imu_time = np.full(len(self.agents), np.nan) if imu_time is None else imu_time
        """(N,) vehicle time of HIGHRES_IMU (time_usec), s; NaN without it."""
        self._row = {a: k for k, a in enumerate(self.agents)}
        self._views: dict[int, Measurement] = {}

    @classmethod
    def from_measurements(cls, agents: Sequence[int], meas: Mapping[int, Measurement],
                          specific_force_up: Sequence[float] | None = None
                          ) -> FleetMeasurement:
        """Rows gathered from per-agent Measurements (specific force NaN unless given)."""
        ms = [meas[a] for a in agents]
        nan3 = np.full(3, np.nan)
        state = FleetState(
            position=np.array([m.state.position for m in ms], dtype=float),
            velocity=np.array([m.state.velocity for m in ms], dtype=float),
            yaw=np.array([m.state.yaw for m in ms], dtype=float),
            yaw_rate=np.array([m.state.yaw_rate for m in ms], dtype=float),
            acceleration=np.array([nan3 if m.state.acceleration is None
                                   else m.state.acceleration for m in ms], dtype=float))
        force = (np.full(len(ms), np.nan) if specific_force_up is None
                 else np.asarray(specific_force_up, dtype=float))
        return cls(agents, np.array([m.time for m in ms]), state,
                   np.array([m.roll for m in ms]), np.array([m.pitch for m in ms]), force)

    def __getitem__(self, sysid: int) -> Measurement:
        view = self._views.get(sysid)
        if view is None:
            k = self._row[sysid]
            s = self.state
            acc = s.acceleration[k]
            state = AgentState(s.position[k], s.velocity[k], float(s.yaw[k]),
                               float(s.yaw_rate[k]), None if np.isnan(acc[0]) else acc)
            view = Measurement(time=float(self.time[k]), state=state,
                               roll=float(self.roll[k]), pitch=float(self.pitch[k]))
            self._views[sysid] = view
        return view

    def __iter__(self) -> Iterator[int]:
        return iter(self.agents)

    def __len__(self) -> int:
        return len(self.agents)


class FleetPlacement:
    """Every vehicle's telemetry to the mission ENU frame (see the module docstring)."""

    def __init__(self, agents: Sequence[int], placements: Mapping[int, Placement],
                 velocity_hz: float | None = None, compiled: bool = True,
                 mocap: bool = False) -> None:
        """mocap: positions and velocities from the motion capture (module docstring).
        velocity_hz: the horizontal velocity from the position and the accelerometer,
        observed with this bandwidth (`gcs.estimation.velocity_observer`); None: as reported.
        compiled: the rows placed by one kernel call (`gcs.estimation.compiled.place_rows`,
        equal bit for bit); False: by the numpy forms, the reference."""
        self.compiled = compiled
        self.mocap = mocap
        self.agents = list(agents)
        self.placements = [placements[a] for a in self.agents]
        self.own_origin = [k for k, p in enumerate(self.placements) if not p.shared]
        """Rows placed through their own origin's geodesy."""
        self.yaw_acceleration = YawAcceleration(len(self.agents))
        """psi'' of every row from its ATTITUDE samples (NED, rad/s^2)."""
        self.velocity_observer = (None if velocity_hz is None
                                  else VelocityObserver(len(self.agents), velocity_hz))

    def measure(self, latest: Sequence[Mapping[str, Any]]) -> FleetMeasurement:
        """latest: each agent's latest message per type (rows in `agents` order), with
        LOCAL_POSITION_NED and ATTITUDE present and HIGHRES_IMU optional."""
        lp = np.array([_POSITION(m["LOCAL_POSITION_NED"]) for m in latest], dtype=float)
        if self.mocap:
            self._mocap_rows(latest, lp)
        att = np.array([_ATTITUDE(m["ATTITUDE"]) for m in latest], dtype=float)
        imus = [m.get("HIGHRES_IMU") for m in latest]
        imu = np.array([_NO_IMU if i is None else _IMU(i) for i in imus], dtype=float)
        return self.from_arrays(lp, att, imu[:, :3], imu[:, 3] * 1e-6)

    def _mocap_rows(self, latest: Sequence[Mapping[str, Any]], lp: np.ndarray) -> None:
        """Overwrite lp's x, y, z, vx, vy, vz (local NED about each vehicle's own origin, m,
        m/s) with the vehicle's motion-capture pose, where one has come."""
        for k, m in enumerate(latest):
            pose = m.get("HIL_STATE_QUATERNION")
            if pose is None:
                continue
            o = self.placements[k].origin
            lp[k, 1:4] = np.asarray(geodetic_to_ned(pose.lat * 1e-7, pose.lon * 1e-7,
                                                    pose.alt * 1e-3, o.lat, o.lon, o.alt),
                                    dtype=float).ravel()
            lp[k, 4:7] = (pose.vx / 100.0, pose.vy / 100.0, pose.vz / 100.0)  # cm/s

    def from_arrays(self, lp: np.ndarray, att: np.ndarray, f_frd: np.ndarray,
                    imu_time: np.ndarray | None = None) -> FleetMeasurement:
        """lp (N, 7): time_boot_ms, x, y, z, vx, vy, vz (ms, m, m/s; NED); att (N, 6): roll,
        pitch, yaw, pitchspeed, yawspeed, time_boot_ms (rad, rad/s, ms; NED/FRD); f_frd (N, 3):
        HIGHRES_IMU xacc, yacc, zacc (m/s^2, FRD), NaN rows without one; imu_time (N,): its
        time_usec in s (None: unknown)."""
        if self.compiled:
            return self._from_arrays_compiled(lp, att, f_frd, imu_time)
        position = lp[:, [2, 1, 3]] * np.array([1.0, 1.0, -1.0])  # NED -> ENU
        for k in self.own_origin:
            position[k] = self.placements[k].position_enu(lp[k, 1:4])
        velocity = lp[:, [5, 4, 6]] * np.array([1.0, 1.0, -1.0])
        phi, theta, psi = att[:, 0], att[:, 1], att[:, 2]
        q, r = att[:, 3], att[:, 4]
        psi_dot_ned = (q * np.sin(phi) + r * np.cos(phi)) / np.cos(theta)
        # ATTITUDE may be sampled at another time than the position (PX4 streams them at
        # different rates, a radio loses and delays them apart): the yaw and its rate, which
        # C(t) = R(psi) c and C' turn into metres and m/s, are moved to the position's time
        # with the yaw rate and the yaw acceleration seen in the ATTITUDE samples
        # (`gcs.estimation.latency`); equal stamps: no change.
        psi_ddot = self.yaw_acceleration.update(att[:, 5] * 1e-3, psi_dot_ned)
        psi_at_position, psi_dot_ned = move_yaw(psi, psi_dot_ned, psi_ddot,
                                                (lp[:, 0] - att[:, 5]) * 1e-3)
        # measured, not differentiated: the specific force in NED plus gravity, then ENU
        a_ned = rotate_zyx(phi, theta, psi, f_frd)
        a_ned[:, 2] += G
        acceleration = a_ned[:, [1, 0, 2]] * np.array([1.0, 1.0, -1.0])
        if self.velocity_observer is not None:
            velocity[:, :2] = self.velocity_observer.update(lp[:, 0] * 1e-3, position,
                                                            velocity, acceleration)
        state = FleetState(position=position, velocity=velocity, yaw=np.pi / 2.0 - psi_at_position,
                           yaw_rate=-psi_dot_ned, acceleration=acceleration)
        return FleetMeasurement(self.agents, lp[:, 0] * 1e-3, state, phi.copy(), -theta,
                                -f_frd[:, 2], imu_time)

    def _from_arrays_compiled(self, lp: np.ndarray, att: np.ndarray, f_frd: np.ndarray,
                              imu_time: np.ndarray | None) -> FleetMeasurement:
        """`from_arrays` by `place_rows`, then the rows on their own origin and the velocity
        observer as there."""
        from gcs.estimation.compiled import place_rows  # numba: loaded on first use

        n = len(lp)
        position, velocity, acceleration = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        yaw, yaw_rate = np.empty(n), np.empty(n)
        ya = self.yaw_acceleration
        place_rows(lp, att, f_frd, G, ya.tau, MAX_GAP_S, ya.last_time, ya.last_rate, ya.value,
                   position, velocity, yaw, yaw_rate, acceleration)
        for k in self.own_origin:
            position[k] = self.placements[k].position_enu(lp[k, 1:4])
        if self.velocity_observer is not None:
            velocity[:, :2] = self.velocity_observer.update(lp[:, 0] * 1e-3, position,
                                                            velocity, acceleration)
        state = FleetState(position=position, velocity=velocity, yaw=yaw, yaw_rate=yaw_rate,
                           acceleration=acceleration)
        return FleetMeasurement(self.agents, lp[:, 0] * 1e-3, state, att[:, 0].copy(),
                                -att[:, 1], -f_frd[:, 2], imu_time)
