"""The inner attitude loop an autopilot runs at the physics rate.

The reference eta_d = (roll, pitch, yaw) and its derivatives come from the setpoint stream
(:class:`~vehicle_sim.setpoints.AttitudeSetpoints`), sampled at every physics step. Two
controllers share one interface, ``torque(fleet, eta_d, eta_d_dot, eta_d_ddot) -> (n, 3) N m``:

- :class:`ComputedTorque`: the paper's orientation law (26) for every agent (its (20) prints
  +eta_d' where +eta_d'' is meant), realised exactly on the rigid body by computed torque so
  that eta'' = tau~ (eq. (3)-(4)).
- :class:`RatePid`: a PX4-like cascade, quaternion attitude error -> body-rate setpoint (plus
  feed-forward rates) -> rate PID -> torque.

Angles are ZYX Euler angles of body FRD relative to NED, rad; rates rad/s; all arrays (n, ...)
over the vehicles of a :class:`~vehicle_sim.dynamics.Fleet`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vehicle_sim.body import VehicleParams
from vehicle_sim.dynamics import (
    Fleet,
    body_accel_from_euler,
    body_rates_from_euler_rates,
    euler_rates_from_body_rates,
    quaternion_from_euler,
)
from vehicle_sim.quaternions import euler_from_quaternion

PX4_RATE_MAX = (float(np.radians(220.0)), float(np.radians(220.0)), float(np.radians(200.0)))
"""PX4's default MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX, rad/s."""

Gain = float | Sequence[float] | np.ndarray
"""A gain: one value for every axis, one per axis (roll, pitch, yaw), or an (n, 3) array of
per-vehicle, per-axis values."""


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angle wrapped to [-pi, pi), rad."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def _gain(value: Gain, name: str) -> np.ndarray:
    """A gain as a (3,) or (n, 3) array; n is checked against the fleet at use."""
    g = np.asarray(value, dtype=float)
    if g.ndim == 0:
        g = np.full(3, float(g))
    if g.shape[-1:] != (3,) or g.ndim > 2:
        raise ValueError(f"{name}: expected a scalar, 3 values or an (n, 3) array, got {g.shape}")
    return g


def _per_vehicle(g: np.ndarray, n: int, name: str) -> np.ndarray:
    if g.ndim == 2 and g.shape[0] != n:
        raise ValueError(f"{name}: gains for {g.shape[0]} vehicles given to a fleet of {n}")
    return np.broadcast_to(g, (n, 3))


class ComputedTorque:
    """The paper's orientation law (26), realised exactly on the rigid body.

    tau~ = -K_D (eta' - eta_d') - K_P (eta - eta_d) + eta_d'' (yaw error wrapped to [-pi, pi)),
    then the torque that makes eta'' = tau~ (eq. (3)-(4)): omega' = W tau~ + W' eta' and
    tau = J omega' + omega x J omega. The closed-loop error then obeys e'' + K_D e' + K_P e = 0
    per axis, the N blocks of eq. (45) for the attitude. Defaults are the paper's
    k_p = 2, k_d = 3 (Section 5).
    """

    def __init__(
        self,
        params: VehicleParams,
        kp: Gain = (2.0, 2.0, 2.0),
        kd: Gain = (3.0, 3.0, 3.0),
    ) -> None:
        self.params = params
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd")
        self._inertia = np.asarray(params.inertia, dtype=float)

    def torque(
        self, fleet: Fleet, eta_d: np.ndarray, eta_d_dot: np.ndarray, eta_d_ddot: np.ndarray,
        attitude: np.ndarray | None = None,
    ) -> np.ndarray:
        """(n, 3) body FRD torque, N m, for references in rad, rad/s, rad/s^2; the loop
        closes on ``attitude`` (n, 4), the estimate (default: the truth)."""
        kp = _per_vehicle(self.kp, fleet.n, "kp")
        kd = _per_vehicle(self.kd, fleet.n, "kd")
        eta = fleet.euler() if attitude is None else euler_from_quaternion(attitude)
        eta_dot = euler_rates_from_body_rates(eta, fleet.rates)
        error = eta - eta_d
        error[:, 2] = wrap_angle(error[:, 2])
        tau_tilde = -kd * (eta_dot - eta_d_dot) - kp * error + eta_d_ddot
        omega = fleet.rates
        omega_dot = body_accel_from_euler(eta, eta_dot, tau_tilde)
        return self._inertia * omega_dot + np.cross(omega, self._inertia * omega)


class RatePid:
    """PX4-like cascade: attitude P on the quaternion error, then a body-rate PID.

    rate_sp = K_att rotvec(R^T R_d) + R^T R_d omega_d (omega_d = W(eta_d) eta_d', the
    feed-forward rates), limited to ``rate_max``; then
    omega'_cmd = K_rate (rate_sp - omega) + K_i int(rate_sp - omega) - K_d omega'_meas + alpha_d,
    tau = J omega'_cmd + omega x J omega, with alpha_d the reference's angular acceleration.
    Gains are in physical units (rate P in 1/s is the rate-loop bandwidth, about 18 rad/s by
    default) rather than PX4's normalised ones; the attitude P defaults are PX4's MC_ROLL_P,
    MC_PITCH_P, MC_YAW_P (6.5, 6.5, 2.8), the integral gains keep PX4's I/P ratios (1.33 and
    0.5 1/s) and the rate limits are its 220/220/200 deg/s.
    The integrator is clamped and held at zero while landed, as PX4 does.
    """

    def __init__(
        self,
        params: VehicleParams,
        kp_att: Gain = (6.5, 6.5, 2.8),
        kp_rate: Gain = (18.0, 18.0, 12.0),
        ki_rate: Gain = (24.0, 24.0, 6.0),
        kd_rate: Gain = 0.0,
        rate_max: Gain = PX4_RATE_MAX,
        dt: float = 0.002,
    ) -> None:
        self.params = params
        self.kp_att = _gain(kp_att, "kp_att")
        self.kp_rate = _gain(kp_rate, "kp_rate")
        self.ki_rate = _gain(ki_rate, "ki_rate")
        self.kd_rate = _gain(kd_rate, "kd_rate")
        self.rate_max = _gain(rate_max, "rate_max")
        self.dt = dt
        self._inertia = np.asarray(params.inertia, dtype=float)
        # The integrator may supply at most 30 % of the torque authority (PX4's MC_*R_INT_LIM).
        self._integral_limit = 0.3 * np.asarray(params.max_torque) / self._inertia
        self._integral: np.ndarray | None = None
        self._last_rates: np.ndarray | None = None

    def reset(self, i: int | slice | np.ndarray | None = None) -> None:
        """Forget the integrator of vehicles ``i`` (all when None), e.g. on arming."""
        if i is None or self._integral is None:
            self._integral = None
            self._last_rates = None
        else:
            self._integral[i] = 0.0

    def torque(
        self,
        fleet: Fleet,
        eta_d: np.ndarray,
        eta_d_dot: np.ndarray,
        eta_d_ddot: np.ndarray,
        dt: float | None = None,
        attitude: np.ndarray | None = None,
    ) -> np.ndarray:
        """(n, 3) body FRD torque, N m; ``dt`` s since the previous call (default
        ``self.dt``); the loop closes on ``attitude`` (n, 4), the estimate (default: the
        truth)."""
        n = fleet.n
        dt = self.dt if dt is None else dt
        if self._integral is None or self._integral.shape[0] != n:
            self._integral = np.zeros((n, 3))
            self._last_rates = fleet.rates.copy()
        omega = fleet.rates
        # imported here, not with the module: only the rate controller uses it, and importing
        # scipy.spatial is half a second of a start
        from scipy.spatial.transform import Rotation

        rot = Rotation.from_quat(fleet.quaternion if attitude is None else attitude,
                                 scalar_first=True)
        rot_d = Rotation.from_quat(quaternion_from_euler(eta_d), scalar_first=True)
        err = rot.inv() * rot_d  # desired attitude seen from the current body frame
        omega_ff = err.apply(body_rates_from_euler_rates(eta_d, eta_d_dot))
        alpha_ff = err.apply(body_accel_from_euler(eta_d, eta_d_dot, eta_d_ddot))
        rate_max = _per_vehicle(self.rate_max, n, "rate_max")
        rate_sp = np.clip(
            _per_vehicle(self.kp_att, n, "kp_att") * err.as_rotvec() + omega_ff,
            -rate_max,
            rate_max,
        )
        rate_err = rate_sp - omega
        ki = _per_vehicle(self.ki_rate, n, "ki_rate")
        self._integral = np.clip(
            self._integral + rate_err * dt,
            -self._integral_limit / np.maximum(ki, 1e-12),
            self._integral_limit / np.maximum(ki, 1e-12),
        )
        self._integral[fleet.landed] = 0.0
        rate_dot = (omega - self._last_rates) / dt
        self._last_rates = omega.copy()
        omega_dot_cmd = (
            _per_vehicle(self.kp_rate, n, "kp_rate") * rate_err
            + ki * self._integral
            - _per_vehicle(self.kd_rate, n, "kd_rate") * rate_dot
            + alpha_ff
        )
        return self._inertia * omega_dot_cmd + np.cross(omega, self._inertia * omega)
