"""What a vehicle reports: an estimator's output, not the truth.

An autopilot flies on its estimator (PX4's EKF2), whose output differs from the truth in
ways a ground station sees: position and velocity errors that wander slowly (the fused GNSS
and baro errors; modelled as first-order Gauss-Markov processes, standard deviation sigma,
correlation time tau), a delay (the output lags the truth by ``delay`` s), attitude errors
(Gauss-Markov too), and an IMU with white noise (density, per sqrt(Hz) at the sample rate)
and a turn-on bias per axis. Per vehicle and quantity the processes come from one seeded
generator, advanced only at the steps where telemetry is taken, so a lockstep run gives the
same reports every time. The truth itself goes out as SIM_STATE (as simulators do).

The vehicle's own attitude loop closes on the reported attitude, as an autopilot's closes on
its estimator's: with an attitude error delta the body settles at R_d exp(-delta), and its
thrust points off the commanded direction by delta (g sin(0.06 deg) = 0.01 m/s^2 for
ArduCopter's measured EKF tilt). ``attitude_flown: false`` only reports the error. Position
and velocity errors are only reported (the station flies on them, the vehicle's own loop is
the attitude loop).

Defaults: all zero (the reports are the truth). Gauss-Markov step over dt:
x <- x e^(-dt/tau) + sigma sqrt(1 - e^(-2 dt/tau)) n, n ~ N(0, 1), stationary from the
start (x_0 ~ N(0, sigma^2)).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

Vec3 = tuple[float, float, float]
_ZERO: Vec3 = (0.0, 0.0, 0.0)


@functools.cache
def _rotation() -> Any:
    """scipy's Rotation, imported at first use, not with the module: only attitude noise uses
    it, and importing scipy.spatial is half a second of a start. Cached because a
    function-level ``from scipy.spatial.transform import Rotation`` went through the import
    machinery at every report (scipy's lazy submodules): two fifths of the report's time."""
    from scipy.spatial.transform import Rotation

    return Rotation


@dataclass(frozen=True)
class SensorConfig:
    """Error model of the reports (module docstring); SI units, NED / FRD axes."""

    position: Vec3 = _ZERO
    """Position error sigma (north, east, down), m."""
    position_tau: float = 2.0
    """Its correlation time, s."""
    velocity: Vec3 = _ZERO
    """Velocity error sigma (north, east, down), m/s."""
    velocity_tau: float = 0.5
    delay: float = 0.0
    """How far the reported position and velocity lag the truth, s."""
    attitude: Vec3 = _ZERO
    """Attitude error sigma (roll, pitch, yaw), rad (a small rotation in body axes)."""
    attitude_tau: float = 1.0
    attitude_bias: Vec3 = _ZERO
    """A constant attitude error (roll, pitch, yaw), rad, body axes, every vehicle alike."""
    attitude_flown: bool = True
    """Whether the attitude loop closes on the reported attitude (module docstring)."""
    gyro_noise: float = 0.0
    """Gyro white noise density, rad/s per sqrt(Hz)."""
    gyro_bias: float = 0.0
    """Gyro turn-on bias sigma, rad/s."""
    accel_noise: float = 0.0
    """Accelerometer white noise density, m/s^2 per sqrt(Hz)."""
    accel_bias: float = 0.0
    """Accelerometer turn-on bias sigma, m/s^2."""

    @property
    def enabled(self) -> bool:
        """Whether the reports differ from the truth at all."""
        return any(
            (any(v != 0.0 for v in getattr(self, f.name)) if isinstance(getattr(self, f.name),
                                                                         tuple)
             else getattr(self, f.name) != 0.0)
            for f in fields(self) if not f.name.endswith(("_tau", "_flown")))

    @property
    def attitude_on(self) -> bool:
        """Whether the reported attitude differs from the truth."""
        return self.attitude != _ZERO or self.attitude_bias != _ZERO

    @property
    def flies_attitude_error(self) -> bool:
        """Whether the attitude loops close on an attitude off the truth."""
        return self.attitude_flown and self.attitude_on

    @classmethod
    def from_dict(cls, data: Any) -> SensorConfig:
        """From a JSON object; ValueError "key: what was expected" on a bad one."""
        if not isinstance(data, dict):
            raise ValueError(f"expected a JSON object, got {data!r}")
        names = {f.name: f for f in fields(cls)}
        out: dict[str, Any] = {}
        for key, value in data.items():
            if key not in names:
                raise ValueError(f"{key}: unknown key (expected one of: {', '.join(names)})")
            if isinstance(getattr(cls(), key), bool):
                if not isinstance(value, bool):
                    raise ValueError(f"{key}: expected true or false, got {value!r}")
                out[key] = value
                continue
            vector = isinstance(getattr(cls(), key), tuple)
            signed = key == "attitude_bias"  # an error, not a sigma
            items = value if vector and isinstance(value, list) else [value]
            good = (len(items) == (3 if vector else 1)
                    and all(isinstance(v, int | float) and not isinstance(v, bool)
                            and math.isfinite(v) and (signed or v >= 0) for v in items))
            if good and key.endswith("_tau"):
                good = items[0] > 0
            if not good:
                what = ("a list of 3 numbers" if signed else "a list of 3 numbers >= 0"
                        if vector else "a number > 0" if key.endswith("_tau")
                        else "a number >= 0")
                raise ValueError(f"{key}: expected {what}, got {value!r}")
            out[key] = tuple(float(v) for v in items) if vector else float(items[0])
        return cls(**out)


class _GaussMarkov:
    """(n, 3) first-order Gauss-Markov processes of standard deviations ``sigma`` (3,)."""

    def __init__(self, rng: np.random.Generator, n: int, sigma: Vec3, tau: float) -> None:
        self.sigma = np.asarray(sigma, dtype=float)
        self.tau = tau
        self.value = rng.standard_normal((n, 3)) * self.sigma

    def advance(self, rng: np.random.Generator, dt: float) -> np.ndarray:
        if dt > 0.0:
            a = math.exp(-dt / self.tau)
            self.value = (self.value * a
                          + self.sigma * math.sqrt(1.0 - a * a) * rng.standard_normal(
                              self.value.shape))
        return self.value


@dataclass
class Reports:
    """The fleet as reported at one step: NED/FRD arrays as the snapshot takes them."""

    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    rates: np.ndarray
    specific_force: np.ndarray


class SensorModel:
    """The reports of n vehicles (module docstring), from the truth at telemetry steps."""

    HISTORY_S = 2.0
    """How much truth is kept for the delay, s (delays beyond it use the oldest)."""

    def __init__(self, config: SensorConfig, n: int, seed: int) -> None:
        self.config = config
        self.n = n
        # one generator for the fleet, seeded from the world's seed (and not the physics)
        self.rng = np.random.default_rng([seed, 0x5E45])
        c = config
        self.position_error = _GaussMarkov(self.rng, n, c.position, c.position_tau)
        self.velocity_error = _GaussMarkov(self.rng, n, c.velocity, c.velocity_tau)
        self.attitude_error = _GaussMarkov(self.rng, n, c.attitude, c.attitude_tau)
        self.gyro_bias = self.rng.standard_normal((n, 3)) * c.gyro_bias
        self.accel_bias = self.rng.standard_normal((n, 3)) * c.accel_bias
        self.flown_error = np.zeros((n, 3))
        """(n, 3) the attitude error the vehicles' attitude loops fly on now, rotation vector
        in body axes, rad (updated in place at each report; zero with ``attitude_flown``
        false)."""
        self._flown()
        self._t: float | None = None
        self._history: list[tuple[float, np.ndarray, np.ndarray]] = []

    def _flown(self) -> None:
        if self.config.flies_attitude_error:
            self.flown_error[:] = self.attitude_error.value + np.asarray(self.config.attitude_bias)

    def _delayed(self, t: float, position: np.ndarray, velocity: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Truth position and velocity at t - delay, linear between the kept samples."""
        hist = self._history
        hist.append((t, position.copy(), velocity.copy()))
        while len(hist) > 2 and hist[1][0] < t - self.HISTORY_S:
            hist.pop(0)
        want = t - self.config.delay
        if self.config.delay <= 0.0:
            return position, velocity
        if want <= hist[0][0]:
            return hist[0][1], hist[0][2]
        for j in range(len(hist) - 1, 0, -1):
            t0, p0, v0 = hist[j - 1]
            if t0 <= want:
                t1, p1, v1 = hist[j]
                u = (want - t0) / (t1 - t0) if t1 > t0 else 1.0
                return p0 + u * (p1 - p0), v0 + u * (v1 - v0)
        return hist[0][1], hist[0][2]

    def report(self, t: float, position: np.ndarray, velocity: np.ndarray,
               quaternion: np.ndarray, rates: np.ndarray, specific_force: np.ndarray,
               landed: np.ndarray, rate_hz: float) -> Reports:
        """The reports at vehicle time ``t`` s from the truth (NED/FRD), telemetry at about
        ``rate_hz`` (the white noise's bandwidth is half of it)."""
        dt = 0.0 if self._t is None else t - self._t
        if self._t is not None and dt <= 0.0:
            dt = 0.0
        self._t = t
        rng = self.rng
        c = self.config
        p_true, v_true = self._delayed(t, position, velocity)
        pos = p_true + self.position_error.advance(rng, dt)
        vel = v_true + self.velocity_error.advance(rng, dt)
        att = self.attitude_error.advance(rng, dt) + np.asarray(c.attitude_bias)
        self._flown()
        q = quaternion
        if c.attitude_on:
            rotation = _rotation()
            r = rotation.from_quat(quaternion, scalar_first=True) * rotation.from_rotvec(att)
            q = r.as_quat(scalar_first=True)
            q = np.where(q[:, :1] < 0.0, -q, q)  # the same hemisphere as the truth's w >= 0
        bandwidth = math.sqrt(rate_hz / 2.0)
        gyro = rates + self.gyro_bias + (
            c.gyro_noise * bandwidth * rng.standard_normal((self.n, 3)) if c.gyro_noise else 0.0)
        accel = specific_force + self.accel_bias + (
            c.accel_noise * bandwidth * rng.standard_normal((self.n, 3))
            if c.accel_noise else 0.0)
        # a vehicle on the ground reports where it sits (its estimator knows it has landed)
        pos = np.where(landed[:, None], position + (pos - p_true), pos)
        return Reports(np.ascontiguousarray(pos), np.ascontiguousarray(vel),
                       np.ascontiguousarray(q), np.ascontiguousarray(gyro),
                       np.ascontiguousarray(accel))
