"""PX4's multicopter attitude and rate loops as they run an offboard attitude setpoint.

What PX4 v1.16 does with SET_ATTITUDE_TARGET (``mavlink_receiver.cpp``,
``handle_message_set_attitude_target``) with the type_mask the station sends it (3, roll and
pitch rates ignored: `gcs.autopilots.px4.Px4.attitude_type_mask`): it publishes a
``vehicle_attitude_setpoint`` (q_d, thrust along -z body, and ``yaw_sp_move_rate`` = the
message's body_yaw_rate, or NaN when bit 4 masks it); the body roll and pitch rates are not
used. (With neither of bits 1 and 2 set it would also publish a ``vehicle_rates_setpoint`` of
the message's rates, flown by the rate loop until the attitude controller's next output;
this loop does not model that.) The attitude
controller (``AttitudeControl::update``) then holds that setpoint until the next one (no
extrapolation, no angular-acceleration feed-forward) and computes

- the reduced attitude: the shortest rotation taking the body z axis to the desired one, then
  the yaw part of the remaining rotation scaled by MC_YAW_WEIGHT (0.4), so that tilt comes
  first;
- rate_sp = P .* 2 imag(canonical(q^-1 q_d_mixed)), with P = (MC_ROLL_P, MC_PITCH_P,
  MC_YAW_P / MC_YAW_WEIGHT) (6.5, 6.5, 2.8 / 0.4), plus yaw_sp_move_rate about the world z
  axis seen in body axes, each axis limited to MC_ROLLRATE_MAX, MC_PITCHRATE_MAX,
  MC_YAWRATE_MAX (220, 220, 200 deg/s);

and the rate controller (``RateControl``) a PID on the body-rate error with the derivative on
the measured rate, integrator limited (MC_*R_INT_LIM, 0.3 of the authority) and held while
landed. The thrust is the normalised collective as sent: with THR_MDL_FAC = 0 (default)
PX4's mixer and SIH's rotors are linear, and hover thrust is whatever the airframe needs
(MPC_THR_HOVER is not used on this path).

Quaternions (w, x, y, z) of body FRD relative to NED; rates rad/s; arrays (n, ...).
"""

from __future__ import annotations

import numpy as np

from vehicle_sim.attitude import PX4_RATE_MAX, Gain, _gain, _per_vehicle
from vehicle_sim.body import VehicleParams
from vehicle_sim.dynamics import Fleet
from vehicle_sim.quaternions import qmul

PX4_ATT_P = (6.5, 6.5, 2.8)
"""PX4's default MC_ROLL_P, MC_PITCH_P, MC_YAW_P, 1/s."""
PX4_YAW_WEIGHT = 0.4
"""PX4's default MC_YAW_WEIGHT."""


def qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def dcm_z(q: np.ndarray) -> np.ndarray:
    """(n, 3) third column of R(q): the body z axis in the world frame."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([2 * (w * y + x * z), 2 * (y * z - w * x), w * w - x * x - y * y + z * z], 1)


def _canonical(q: np.ndarray) -> np.ndarray:
    """The sign of q with w >= 0 (PX4's canonical(): first non-zero element positive)."""
    return np.where(q[:, :1] < 0.0, -q, q)


def shortest_rotation(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(n, 4) unit quaternion rotating unit vectors ``src`` onto ``dst`` by the shortest arc
    (PX4's Quaternion(src, dst) away from the antiparallel case, which the caller avoids)."""
    q = np.concatenate([np.sum(src * dst, axis=1, keepdims=True) + 1.0, np.cross(src, dst)], 1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def rate_setpoint(q: np.ndarray, q_d: np.ndarray, yaw_rate: np.ndarray, p_gain: np.ndarray,
                  yaw_weight: float, rate_max: np.ndarray) -> np.ndarray:
    """(n, 3) body-rate setpoint, rad/s, of PX4's AttitudeControl::update for attitude ``q``,
    setpoint ``q_d`` (n, 4), world-z yaw-rate feed-forward ``yaw_rate`` (n,) rad/s (NaN: none),
    gains ``p_gain`` (n, 3) 1/s (MC_*_P, unscaled), ``rate_max`` (n, 3) rad/s."""
    e_z, e_z_d = dcm_z(q), dcm_z(q_d)
    qd_red = shortest_rotation(e_z, e_z_d)
    # antiparallel thrust axes: PX4 takes the full attitude (qd_red = qd) instead
    flip = (np.abs(qd_red[:, 1]) > 1 - 1e-5) | (np.abs(qd_red[:, 2]) > 1 - 1e-5)
    qd_red = np.where(flip[:, None], q_d, qmul(qd_red, q))
    q_mix = _canonical(qmul(qconj(qd_red), q_d))
    w = np.clip(q_mix[:, 0], -1.0, 1.0)
    z = np.clip(q_mix[:, 3], -1.0, 1.0)
    zero = np.zeros_like(w)
    yaw_part = np.stack([np.cos(yaw_weight * np.arccos(w)), zero, zero,
                         np.sin(yaw_weight * np.arcsin(z))], axis=1)  # fmt: skip
    qd = qmul(qd_red, yaw_part)
    qe = _canonical(qmul(qconj(q), qd))
    gain = p_gain.copy()
    if yaw_weight > 1e-4:
        gain[:, 2] = gain[:, 2] / yaw_weight  # PX4 compensates the weight's rescaling
    rates = 2.0 * qe[:, 1:4] * gain
    ff = np.nan_to_num(yaw_rate)[:, None] * dcm_z(qconj(q))
    return np.clip(rates + ff, -rate_max, rate_max)


class Px4Attitude:
    """PX4's attitude P (reduced attitude, yaw weight, rate limits) and rate PID for a fleet.

    Rate gains are in physical units as for :class:`~vehicle_sim.attitude.RatePid` (PX4's
    normalised MC_*RATE_P/I/D times max torque / J); ``torque`` takes the held attitude
    setpoint and the yaw-rate feed-forward, nothing else from the stream.
    """

    def __init__(
        self,
        params: VehicleParams,
        kp_att: Gain = PX4_ATT_P,
        kp_rate: Gain = (18.0, 18.0, 12.0),
        ki_rate: Gain = (24.0, 24.0, 6.0),
        kd_rate: Gain = 0.0,
        rate_max: Gain = PX4_RATE_MAX,
        yaw_weight: float = PX4_YAW_WEIGHT,
        dt: float = 0.002,
    ) -> None:
        self.kp_att = _gain(kp_att, "kp_att")
        self.kp_rate = _gain(kp_rate, "kp_rate")
        self.ki_rate = _gain(ki_rate, "ki_rate")
        self.kd_rate = _gain(kd_rate, "kd_rate")
        self.rate_max = _gain(rate_max, "rate_max")
        if not 0.0 <= yaw_weight <= 1.0:
            raise ValueError(f"yaw_weight: expected 0..1, got {yaw_weight}")
        self.yaw_weight = yaw_weight
        self.dt = dt
        self._inertia = np.asarray(params.inertia, dtype=float)
        # The integrator may supply at most 30 % of the torque authority (MC_*R_INT_LIM).
        self._integral_limit = 0.3 * np.asarray(params.max_torque) / self._inertia
        self._integral: np.ndarray | None = None
        self._last_rates: np.ndarray | None = None
        self._kernel_gains: np.ndarray | None = None
        self._kernel_limit: np.ndarray | None = None
        self.rate_sp: np.ndarray | None = None
        """(n, 3) the last body-rate setpoint, rad/s."""

    def kernel_arrays(self, fleet: Fleet) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray]:
        """What the compiled step (`vehicle_sim.px4_kernel`) flies these loops with: the gains
        (n, 5, 3) (attitude P, rate P, I, D, rate limits), the integrator limits (3,), and the
        integrator and last rates (n, 3), which it updates in place (started here as
        :meth:`torque` starts them)."""
        n = fleet.n
        if self._integral is None or self._integral.shape[0] != n:
            self._integral = np.zeros((n, 3))
            self._last_rates = fleet.rates.copy()
        assert self._last_rates is not None
        if self._kernel_gains is None or self._kernel_gains.shape[0] != n:
            # the gains are fixed for this object's life (a parameter change builds a new one)
            gains = np.stack([_per_vehicle(g, n, name) for g, name in (
                (self.kp_att, "kp_att"), (self.kp_rate, "kp_rate"), (self.ki_rate, "ki_rate"),
                (self.kd_rate, "kd_rate"), (self.rate_max, "rate_max"))], axis=1)
            self._kernel_gains = np.ascontiguousarray(gains, dtype=float)
            self._kernel_limit = np.ascontiguousarray(self._integral_limit, dtype=float)
        assert self._kernel_limit is not None
        return self._kernel_gains, self._kernel_limit, self._integral, self._last_rates

    def torque(self, fleet: Fleet, q_d: np.ndarray, yaw_rate: np.ndarray,
               dt: float | None = None, attitude: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) body FRD torque, N m, for setpoints ``q_d`` (n, 4) and world-z yaw-rate
        feed-forward ``yaw_rate`` (n,) rad/s; ``dt`` s since the previous call; the loop
        closes on ``attitude`` (n, 4), the estimate (default: the truth)."""
        n = fleet.n
        dt = self.dt if dt is None else dt
        if self._integral is None or self._integral.shape[0] != n:
            self._integral = np.zeros((n, 3))
            self._last_rates = fleet.rates.copy()
        omega = fleet.rates
        rate_sp = rate_setpoint(fleet.quaternion if attitude is None else attitude, q_d, yaw_rate,
                                _per_vehicle(self.kp_att, n, "kp_att"), self.yaw_weight,
                                _per_vehicle(self.rate_max, n, "rate_max"))
        self.rate_sp = rate_sp
        rate_err = rate_sp - omega
        ki = _per_vehicle(self.ki_rate, n, "ki_rate")
        limit = self._integral_limit / np.maximum(ki, 1e-12)
        self._integral = np.clip(self._integral + rate_err * dt, -limit, limit)
        self._integral[fleet.landed] = 0.0
        rate_dot = (omega - self._last_rates) / dt
        self._last_rates = omega.copy()
        omega_dot_cmd = (_per_vehicle(self.kp_rate, n, "kp_rate") * rate_err
                         + ki * self._integral
                         - _per_vehicle(self.kd_rate, n, "kd_rate") * rate_dot)
        return self._inertia * omega_dot_cmd + np.cross(omega, self._inertia * omega)
