"""The setpoint intake: SET_ATTITUDE_TARGET samples into a smooth attitude reference.

Setpoints arrive at about 50 Hz; the physics runs at 500 Hz. In between,
:class:`AttitudeSetpoints` extrapolates each vehicle's reference eta_d = (roll, pitch, yaw) with
its derivatives, so that the attitude loop (:mod:`vehicle_sim.attitude`) sees a smooth
eta_d(t), eta_d'(t), eta_d''(t). :func:`setpoint_time` decides which clock a sample's time comes
from (the sender's stamp or the arrival step).

Angles are ZYX Euler angles of body FRD relative to NED, rad; rates rad/s; all arrays (n, ...)
over the vehicles of a :class:`~vehicle_sim.dynamics.Fleet`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from vehicle_sim.setpoint_kernel import setpoint_sample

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


LEAD_AFTER_REGULAR = 25
"""Consecutive samples at one interval (stamps spaced alike within ``REGULAR_TOLERANCE``,
arrivals within ``ARRIVAL_TOLERANCE``) before the lead terms (estimated jerk and snap) are
used: half a second of a 50 Hz stream.

The lead terms are second and third differences of the stream divided by the interval, so
they multiply any roughness of the stream by 1/interval^2 and more. A regular stream is what a
sender computing from synchronous samples sends (lockstep, a link of constant latency). A
stream whose intervals vary (lost or late setpoints, a sender flying on samples of varying
age over a radio with loss and jitter) is also a rough one: measured on the paper's formation
through 20 +/- 10 ms and 10 % loss, the followers' streams were 7e-5 rad/s rms off a smooth
curve in their rates, which the lead turned into 0.1-0.25 deg of attitude error and 4-17 cm
of formation error (5-9 mm without it). After an irregular interval (or a sample replaced at
the same instant) the stream is flown with the plain Taylor hold (order 0) until it has been
regular again for this many samples; a stream that never shows one keeps its lead."""

REGULAR_TOLERANCE = 1e-4
"""Largest change of the interval between samples' stamps, s, that still counts as regular."""

ARRIVAL_TOLERANCE = 0.008
"""Largest change of the interval between samples' arrivals, s, that still counts as regular.

A stream of regular stamps can still be rough: through a jittery link the sender's samples
of the other vehicles are of random age against the stamped one, and its setpoints carry
that (measured on two followers of the lemniscate through 40 +/- 10 ms each way: excursions
of 14-48 mm lasting seconds, 11-12 mm with the lead kept off, 9.4-9.9 mm without the link).
Such a link also spreads the arrivals, by up to twice its jitter, so a stream counts as
regular only where both its stamps and its arrivals are; lockstep and a link of constant
latency keep the lead. 8 ms is four physics steps at 500 Hz, more than a real-time sender's
tick lateness (p99 0.6-2.4 ms) moves an interval, and less than half of what +/- 10 ms does:
25 regular arrivals in a row through it were none in 10 million simulated (55 hours at
50 Hz; the longest run was 22)."""


RECORD_COLUMNS = 19
"""Columns of ``AttitudeSetpoints.record``."""


def _wrap(angle: float) -> float:
    """One angle wrapped to [-pi, pi), rad (the float twin of :func:`wrap_angle`)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def euler_from_wxyz(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX (roll, pitch, yaw), rad, of one quaternion (w, x, y, z) FRD -> NED (any norm).

    The closed form from the rotation matrix R (the compiled code's): what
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


def setpoint_time(time_boot_ms: int, k: int, rate_hz: int, use_stamp: bool = True
                  ) -> tuple[float, bool]:
    """(vehicle time s, stamped) of a setpoint with ``time_boot_ms`` that arrived at physics
    step ``k`` (``rate_hz`` steps a second).

    ``use_stamp`` False (parameter SIM_SP_STAMP 0) ignores the stamp altogether, as PX4 and
    ArduPilot do: every setpoint is the reference of the step it arrives at, so whatever
    latency the loop has (the sample's way down, the sender's wait, the setpoint's way up) is
    flown uncompensated, unless the sender predicts (`gcs.estimation.prediction`).

    The stamp is the setpoint's time when it is a plausible vehicle-clock stamp: at most
    ``MAX_STAMP_AGE`` s old and ``MAX_STAMP_LEAD`` s ahead of the vehicle's present, and not 0
    (what many senders put there) but at vehicle time 0, where it is the arrival time anyway;
    a stamp taken from this vehicle's telemetry (as the station's are) maps back to the very
    step it was sent at. Otherwise (0, the sender's own clock) the time is the arrival
    step's. Whether the stamps keep increasing is for the stream to tell
    (:meth:`AttitudeSetpoints.update` never differences across the two time bases)."""
    if use_stamp and (time_boot_ms > 0 or k == 0):
        stamp_k = -((-time_boot_ms * rate_hz) // 1000)  # the first step of that whole ms
        if -MAX_STAMP_LEAD * rate_hz <= k - stamp_k <= MAX_STAMP_AGE * rate_hz:
            return stamp_k / rate_hz, True
    return k / rate_hz, False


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
        self._regular = [LEAD_AFTER_REGULAR] * n
        """Per vehicle, consecutive samples at the interval before them since the last
        irregular one (`LEAD_AFTER_REGULAR`; a stream is trusted until it shows an
        irregularity); a list, as it is read and written one vehicle at a time."""
        self._arrival = [(math.nan, math.nan)] * n
        """Per vehicle, the latest accepted sample's arrival time and the interval since the
        one before, s (`ARRIVAL_TOLERANCE`)."""
        self._lead = np.zeros(n, dtype=np.int64)
        """(n,) what :meth:`lead_count` returns, kept up to date as samples come in (the
        physics reads it at every event, far more often than samples change it)."""
        self._flags = np.zeros(n, dtype=np.int64)
        """(n,) bit 0: the vehicle has a sample; bit 1: the next one may be differenced."""
        self.use_stamp = np.ones(n, dtype=bool)
        """(n,) whether a setpoint's time_boot_ms may be its time (SIM_SP_STAMP; see
        :func:`setpoint_time`); False: every setpoint is of its arrival step."""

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
        arrival: float | None = None,
    ) -> bool:
        """Store the setpoint vehicle ``i`` accepted, of vehicle time ``t`` (s); False when it
        was ignored (an older stamp than the stored sample's: reordered). ``arrival``: the
        vehicle time it arrived at, s (None: ``t``), for the regularity of the stream's
        arrivals (`ARRIVAL_TOLERANCE`).

        ``q_wxyz`` attitude FRD -> NED; ``body_rates`` (p, q, r) FRD rad/s, or None when the
        setpoint masks them; ``thrust`` normalised collective, clipped to 0..1; ``stamped``:
        ``t`` is the sender's time_boot_ms (see :func:`setpoint_time`), else the arrival time.
        Samples are differenced only against one of the same time base; a sample of the same
        time replaces the stored one.

        One vehicle's sample is a handful of numbers, so this is one compiled call
        (`setpoint_kernel.setpoint_sample`, numpy's per-call cost on 3-vectors would be most of the
        work): the arithmetic of :func:`euler_from_wxyz` and of the array formulas of
        :mod:`vehicle_sim.dynamics`, checked against them in the tests.
        """
        w, x, y, z = map(float, q_wxyz)
        if body_rates is None:
            p = q = r = 0.0
        else:
            p, q, r = map(float, body_rates)
        dt = float(t) - self.time.item(i)
        last_interval = self.interval.item(i)
        accepted = bool(setpoint_sample(
            self.record, self._accel_count, self._flags, i, float(t), w, x, y, z,
            body_rates is not None, p, q, r, float(thrust), self.rate_filter_tau,
            MAX_DIFFERENCING_GAP, bool(stamped), MAX_MASKED_ACCEL))
        if accepted:
            count = self._accel_count.item(i)
            regular = self._regular[i]
            arrived = float(t) if arrival is None else float(arrival)
            last_arrival, last_gap = self._arrival[i]
            gap = arrived - last_arrival
            self._arrival[i] = (arrived, gap)
            if dt == 0.0:
                regular = 0  # the same instant again, with other content
            elif count > 1:  # an interval before this one to compare with
                alike = (abs(dt - last_interval) <= REGULAR_TOLERANCE
                         and not abs(gap - last_gap) > ARRIVAL_TOLERANCE)  # NaN: no gap yet
                regular = regular + 1 if alike else 0
            self._regular[i] = regular
            self._lead[i] = count if regular >= LEAD_AFTER_REGULAR else min(count, 1)
        return accepted

    def lead_count(self) -> np.ndarray:
        """(n,) the derivative-sample counts that decide the lead order (order = count - 1,
        at most ``lead_order``): the counts themselves once a stream has been regular for
        ``LEAD_AFTER_REGULAR`` samples, else at most 1 (the plain Taylor hold). The array
        the intake keeps up to date: read it, do not write it."""
        return self._lead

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
        self._lead[i] = 0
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
        order = np.minimum(self.lead_order, self.lead_count() - 1)[:, None]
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
