"""The inner attitude loop an autopilot runs at the physics rate.

Setpoints (SET_ATTITUDE_TARGET) arrive at about 50 Hz; the physics runs at 500 Hz. In between,
:class:`AttitudeSetpoints` extrapolates each vehicle's reference eta_d = (roll, pitch, yaw) with
its derivatives, so that the controller sees a smooth eta_d(t), eta_d'(t), eta_d''(t). Two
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

import math
from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from vehicle_sim.dynamics import (
    Fleet,
    body_accel_from_euler,
    body_rates_from_euler_rates,
    euler_rates_from_body_rates,
    quaternion_from_euler,
)
from vehicle_sim.kernel import setpoint_sample
from vehicle_sim.params import VehicleParams

MAX_EXTRAPOLATION = 0.1
"""Longest time a reference is extrapolated past its last sample, s."""

MAX_DIFFERENCING_GAP = 0.25
"""Samples further apart than this, s, are not differentiated: the stream restarted."""

MAX_MASKED_ACCEL = 20.0
"""Largest change of eta_d' per second, rad/s^2 on any axis, that differencing a rate-masked
stream may imply (about 1150 deg/s^2; a smooth 50 Hz stream of 0.2 rad at 0.5 Hz implies 2):
a bigger jump between two samples is a step, not a trajectory, and is flown without
feed-forward (at 50 Hz, any jump over 0.46 deg against the trend)."""

MAX_STAMP_AGE = 0.5
"""Oldest time_boot_ms, s before the vehicle's present, taken as the setpoint's time."""

MAX_STAMP_LEAD = 0.01
"""Latest time_boot_ms, s after the vehicle's present, taken as the setpoint's time (a
sender's estimate of the vehicle clock, by TIMESYNC, can run a little ahead)."""


RECORD_COLUMNS = 19
"""Columns of ``AttitudeSetpoints.record``."""

PX4_RATE_MAX = (float(np.radians(220.0)), float(np.radians(220.0)), float(np.radians(200.0)))
"""PX4's default MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX, rad/s."""


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angle wrapped to [-pi, pi), rad."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def _wrap(angle: float) -> float:
    """One angle wrapped to [-pi, pi), rad (the float twin of :func:`wrap_angle`)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def euler_from_wxyz(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX (roll, pitch, yaw), rad, of one quaternion (w, x, y, z) FRD -> NED (any norm).

    The closed form from the rotation matrix R (the kernel's): what
    ``Rotation.from_quat(q, scalar_first=True).as_euler("ZYX")[::-1]`` gives to about 1e-14
    (yaw and roll in (-pi, pi]), at a fiftieth of the cost for one rotation:
    roll = atan2(R21, R22), yaw = atan2(R10, R00), pitch = atan2(-R20, sqrt(R21^2 + R22^2))
    (this form keeps pitch accurate near +-90 deg, where asin(-R20) loses digits; sqrt, not
    hypot, because Python's and the compiled code's hypot differ in the last bit). Within
    about 1e-7 rad of pitch +-90 deg roll and yaw are not separable; scipy then reports roll
    0, this formula splits them as the rounding falls.
    """
    s = 1.0 / (w * w + x * x + y * y + z * z)
    r21 = 2.0 * (w * x + y * z) * s
    r22 = 1.0 - 2.0 * (x * x + y * y) * s
    r10 = 2.0 * (w * z + x * y) * s
    r00 = 1.0 - 2.0 * (y * y + z * z) * s
    r20 = 2.0 * (x * z - w * y) * s
    # + 0.0 turns atan2's -0.0 into the +0.0 scipy gives (a level attitude, bit for bit).
    return (math.atan2(r21, r22) + 0.0, math.atan2(-r20, math.sqrt(r21 * r21 + r22 * r22)) + 0.0,
            math.atan2(r10, r00) + 0.0)


def setpoint_time(time_boot_ms: int, k: int, rate_hz: int) -> tuple[float, bool]:
    """(vehicle time s, stamped) of a setpoint with ``time_boot_ms`` that arrived at physics
    step ``k`` (``rate_hz`` steps a second).

    The stamp is the setpoint's time when it is a plausible vehicle-clock stamp: at most
    ``MAX_STAMP_AGE`` s old and ``MAX_STAMP_LEAD`` s ahead of the vehicle's present, and not 0
    (what many senders put there) but at vehicle time 0, where it is the arrival time anyway;
    a stamp taken from this vehicle's telemetry (as the station's are) maps back to the very
    step it was sent at. Otherwise (0, the sender's own clock) the time is the arrival
    step's. Whether the stamps keep increasing is for the stream to tell
    (:meth:`AttitudeSetpoints.update` never differences across the two time bases)."""
    if time_boot_ms > 0 or k == 0:
        stamp_k = -((-time_boot_ms * rate_hz) // 1000)  # the first step of that whole ms
        if -MAX_STAMP_LEAD * rate_hz <= k - stamp_k <= MAX_STAMP_AGE * rate_hz:
            return stamp_k / rate_hz, True
    return k / rate_hz, False


def _gain(value: float | np.ndarray, name: str) -> np.ndarray:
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


class AttitudeSetpoints:
    """Per-vehicle attitude references from a setpoint stream, with extrapolation between samples.

    Each accepted setpoint stores eta_d (from its quaternion, yaw unwrapped against the previous
    one), eta_d' (from its body rates through W^-1, or by differencing consecutive eta_d when the
    rates are masked), and eta_d'' by differencing the eta_d' stream over the time between
    samples, low-pass filtered (first order, time constant ``rate_filter_tau`` s).

    A rate-masked stream (MAVSDK's ``offboard.set_attitude``, most hand-written clients) is
    differenced only where it is a trajectory: its first sample has no eta_d' (the next one
    gives the first rate, the one after that the first eta_d''), and a jump implying more than
    ``MAX_MASKED_ACCEL`` (a step) starts the stream afresh, so a step is flown as a step, with
    no feed-forward, instead of as a rate spike and its acceleration spikes. Sample times are
    the sender's stamps only when plausible (:func:`setpoint_time`), else arrival times, and
    samples of the two kinds are never differenced against each other.

    ``reference(t)`` extrapolates from the last sample with these derivatives. The difference
    quotient and the filter make eta_d'' late: for a steadily changing acceleration the estimate
    lags by half a sample interval plus the filter's delay (22 ms at 50 Hz, tau = 0.02 s), and
    holding it through the next interval adds up to one more interval. The acceleration
    feed-forward is where tracking accuracy comes from (see the tests for numbers), so
    ``lead_order`` projects the filtered eta_d'' forward over that known delay with the
    estimated jerk (order 1) and snap (order 2), the changes of the filtered eta_d'' between
    samples. Order 0 is the plain extrapolation eta_d + eta_d' s + eta_d'' s^2 / 2. Higher
    orders trade noise (each difference divides by the interval) for lag; they come into use
    only once enough consecutive samples exist to estimate them.
    """

    def __init__(self, n: int, rate_filter_tau: float = 0.02, lead_order: int = 2) -> None:
        if rate_filter_tau < 0:
            raise ValueError(f"rate_filter_tau: expected >= 0 s, got {rate_filter_tau}")
        if lead_order not in (0, 1, 2):
            raise ValueError(f"lead_order: expected 0, 1 or 2, got {lead_order}")
        self.n = n
        self.rate_filter_tau = rate_filter_tau
        self.lead_order = lead_order
        # One row per vehicle holds its whole sample, so that an update reads and writes one
        # row (a few hundred ns) instead of a dozen array elements; the named arrays below are
        # column views of it.
        self.record = np.zeros((n, RECORD_COLUMNS))
        """(n, 19) each vehicle's sample: thrust, time, eta_d, eta_d', eta_d'', jerk, snap,
        delay, interval (the arrays below, in that order)."""
        rec = self.record
        self.thrust: np.ndarray = rec[:, 0]
        """(n,) normalised collective thrust, 0..1."""
        self.time = rec[:, 1]
        """(n,) vehicle time of each vehicle's last sample, s."""
        self.eta = rec[:, 2:5]
        """(n, 3) eta_d at the last sample, rad (yaw unwrapped)."""
        self.eta_dot = rec[:, 5:8]
        """(n, 3) eta_d' at the last sample, rad/s."""
        self.eta_ddot = rec[:, 8:11]
        """(n, 3) filtered eta_d'' at the last sample, rad/s^2."""
        self.jerk = rec[:, 11:14]
        """(n, 3) change of the filtered eta_d'' per second at the last sample, rad/s^3."""
        self.snap = rec[:, 14:17]
        """(n, 3) change of ``jerk`` per second at the last sample, rad/s^4."""
        self.delay = rec[:, 17]
        """(n,) estimated lag of ``eta_ddot`` behind the true eta_d'', s."""
        self.interval = rec[:, 18]
        """(n,) time between the last two samples, s."""
        self._accel_count = np.zeros(n, dtype=np.int64)
        self._flags = np.zeros(n, dtype=np.int64)
        """(n,) bit 0: the vehicle has a sample; bit 1: the next one may be differenced."""

    def _unwrapped(self, i: int, q_wxyz: Sequence[float] | np.ndarray, last_yaw: float
                   ) -> tuple[float, float, float]:
        w, x, y, z = map(float, q_wxyz)
        roll, pitch, yaw = euler_from_wxyz(w, x, y, z)
        if self._flags[i] & 1:
            yaw = last_yaw + _wrap(yaw - last_yaw)
        return roll, pitch, yaw

    def warm_up(self) -> None:
        """Load the compiled update now (on copies: nothing changes)."""
        setpoint_sample(self.record.copy(), self._accel_count.copy(), self._flags.copy(), 0,
                        0.0, 1.0, 0.0, 0.0, 0.0, False, 0.0, 0.0, 0.0, 0.0,
                        self.rate_filter_tau, MAX_DIFFERENCING_GAP, False, MAX_MASKED_ACCEL)

    def update(
        self,
        i: int,
        t: float,
        q_wxyz: Sequence[float] | np.ndarray,
        body_rates: Sequence[float] | np.ndarray | None,
        thrust: float,
        stamped: bool = False,
    ) -> bool:
        """Store the setpoint vehicle ``i`` accepted, of vehicle time ``t`` (s); False when it
        was ignored (an older stamp than the stored sample's: reordered).

        ``q_wxyz`` attitude FRD -> NED; ``body_rates`` (p, q, r) FRD rad/s, or None when the
        setpoint masks them; ``thrust`` normalised collective, clipped to 0..1; ``stamped``:
        ``t`` is the sender's time_boot_ms (see :func:`setpoint_time`), else the arrival time.
        Samples are differenced only against one of the same time base; a sample of the same
        time replaces the stored one.

        One vehicle's sample is a handful of numbers, so this is one compiled call
        (`kernel.setpoint_sample`, numpy's per-call cost on 3-vectors would be most of the
        work): the arithmetic of :func:`euler_from_wxyz` and of the array formulas of
        :mod:`vehicle_sim.dynamics`, checked against them in the tests.
        """
        w, x, y, z = map(float, q_wxyz)
        if body_rates is None:
            p = q = r = 0.0
        else:
            p, q, r = map(float, body_rates)
        return bool(setpoint_sample(
            self.record, self._accel_count, self._flags, i, float(t), w, x, y, z,
            body_rates is not None, p, q, r, float(thrust), self.rate_filter_tau,
            MAX_DIFFERENCING_GAP, bool(stamped), MAX_MASKED_ACCEL))

    def hold(self, i: int, q_wxyz: np.ndarray, thrust: float, t: float | None = None) -> None:
        """Hold attitude ``q_wxyz`` with zero rates and accelerations (hold and land modes).

        The next streamed setpoint starts its derivative estimates afresh instead of
        differentiating against the held one.
        """
        self.eta[i] = self._unwrapped(i, q_wxyz, self.eta.item(i, 2))
        self.eta_dot[i] = 0.0
        self.eta_ddot[i] = 0.0
        self.jerk[i] = 0.0
        self.snap[i] = 0.0
        self.delay[i] = 0.0
        self._accel_count[i] = 0
        if t is not None:
            self.time[i] = t
        self.thrust[i] = min(max(float(thrust), 0.0), 1.0)
        self._flags[i] = 1  # a sample, not to be differenced against

    def reference(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(eta_d, eta_d', eta_d'') at vehicle time ``t`` (s), each (n, 3), rad, rad/s, rad/s^2.

        Taylor extrapolation over s = t - t_k from each vehicle's last sample t_k, s capped to
        [0, ``MAX_EXTRAPOLATION``]: eta_d + eta_d' s + a s^2 / 2 + j s^3 / 6 + c s^4 / 24, where
        (a, j, c) is the filtered eta_d'' and its lead terms projected over ``delay``.
        """
        s = np.clip(np.asarray(t, dtype=float) - self.time, 0.0, MAX_EXTRAPOLATION)[:, None]
        order = np.minimum(self.lead_order, self._accel_count - 1)[:, None]
        d = self.delay[:, None]
        snap = np.where(order >= 2, self.snap, 0.0)
        # The jerk is a difference of filtered values half an interval apart: move it to the
        # filtered acceleration's time before projecting both forward by the delay.
        jerk = np.where(order >= 1, self.jerk + snap * self.interval[:, None] / 2.0, 0.0)
        a0 = self.eta_ddot + jerk * d + snap * d**2 / 2.0
        j0 = jerk + snap * d
        eta = self.eta + self.eta_dot * s + a0 * s**2 / 2.0 + j0 * s**3 / 6.0 + snap * s**4 / 24.0
        eta_dot = self.eta_dot + a0 * s + j0 * s**2 / 2.0 + snap * s**3 / 6.0
        eta_ddot = a0 + j0 * s + snap * s**2 / 2.0
        return eta, eta_dot, eta_ddot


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
        kp: float | np.ndarray = (2.0, 2.0, 2.0),
        kd: float | np.ndarray = (3.0, 3.0, 3.0),
    ) -> None:
        self.params = params
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd")
        self._inertia = np.asarray(params.inertia, dtype=float)

    def torque(
        self, fleet: Fleet, eta_d: np.ndarray, eta_d_dot: np.ndarray, eta_d_ddot: np.ndarray
    ) -> np.ndarray:
        """(n, 3) body FRD torque, N m, for references in rad, rad/s, rad/s^2."""
        kp = _per_vehicle(self.kp, fleet.n, "kp")
        kd = _per_vehicle(self.kd, fleet.n, "kd")
        eta = fleet.euler()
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
        kp_att: float | np.ndarray = (6.5, 6.5, 2.8),
        kp_rate: float | np.ndarray = (18.0, 18.0, 12.0),
        ki_rate: float | np.ndarray = (24.0, 24.0, 6.0),
        kd_rate: float | np.ndarray = 0.0,
        rate_max: float | np.ndarray = PX4_RATE_MAX,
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
    ) -> np.ndarray:
        """(n, 3) body FRD torque, N m; ``dt`` s since the previous call (default ``self.dt``)."""
        n = fleet.n
        dt = self.dt if dt is None else dt
        if self._integral is None or self._integral.shape[0] != n:
            self._integral = np.zeros((n, 3))
            self._last_rates = fleet.rates.copy()
        omega = fleet.rates
        rot = Rotation.from_quat(fleet.quaternion, scalar_first=True)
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
