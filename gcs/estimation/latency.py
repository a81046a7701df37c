"""Bringing a vehicle's attitude sample to its position sample's time.

A vehicle streams LOCAL_POSITION_NED and ATTITUDE as separate messages: on PX4 (and
vehicle_sim's px4 profile) ATTITUDE comes 14 ms behind the position, and over a radio that
loses and delays each datagram on its own the station's freshest ATTITUDE is 14, 34 or 54 ms
older than the freshest position, or newer, changing from tick to tick. The formation law
turns the followed agent's yaw rate into metres per second (C' = dR/dpsi c psi', |c| = 1.4 m
in the paper's mission), so a yaw rate taken at a random instant is noise on the followers'
command: measured on the paper's mission through 20 +/- 10 ms and 10 % loss, the leader's yaw
rate as the station used it was 4.5e-5 rad/s rms off a smooth curve, which made the followers'
r_i and body-rate feed-forward 7e-5 (m/s^2, rad/s) rms rough, a thousand times the leader's;
a vehicle that differentiates its setpoint stream for the feed-forward turns that into tenths
of a degree of attitude error and centimetres of formation error.

The yaw was already moved to the position's time with the yaw rate; `YawAcceleration`
estimates psi'' from consecutive ATTITUDE samples (difference quotient of the yaw rate over
their own stamps, low-pass filtered) so that the yaw rate is moved too (and the yaw to second
order). Equal stamps (lockstep) change nothing.

Units: s, rad, rad/s, rad/s^2; NED yaw (the caller's frame); rows as the caller's.
"""

from __future__ import annotations

import math

import numpy as np

MAX_GAP_S = 0.25
"""ATTITUDE samples further apart than this, vehicle s, are not differenced (a link that was
down): the estimate starts afresh."""

FILTER_TAU_S = 0.05
"""Time constant of the first-order filter on the difference quotient, s (a noisy gyro's
yaw rate over 20 ms would otherwise make psi'' noise of 70 times its own)."""


def libm_exp(x: np.ndarray) -> np.ndarray:
    """exp by the C library's, as the compiled placement's kernel takes it
    (`gcs.estimation.compiled.place_rows`): numpy's own exp differs from it in the last bit for
    some values on CPUs where numpy uses its AVX-512 loops (as its power does,
    `gcs.control.edges.libm_cube`)."""
    return np.array([math.exp(v) for v in x.tolist()], dtype=float).reshape(x.shape)


class YawAcceleration:
    """Per row, psi'' from the yaw rates of its ATTITUDE samples at their own stamps."""

    def __init__(self, n: int, tau: float = FILTER_TAU_S) -> None:
        if not tau >= 0.0:
            raise ValueError(f"tau: expected >= 0 s, got {tau}")
        self.tau = tau
        self.last_time = np.full(n, np.nan)
        """(N,) each row's latest ATTITUDE time, s (NaN: none yet)."""
        self.last_rate = np.full(n, np.nan)
        """(N,) its yaw rate, rad/s."""
        self.value = np.zeros(n)
        """(N,) filtered psi'' at each row's latest ATTITUDE sample, rad/s^2 (0 unknown)."""

    def update(self, time: np.ndarray, yaw_rate: np.ndarray) -> np.ndarray:
        """Each row's latest ATTITUDE sample: its time (N,) s and yaw rate (N,) rad/s.
        A row whose time did not advance keeps its value. Returns `value`."""
        t = np.asarray(time, dtype=float)
        w = np.asarray(yaw_rate, dtype=float)
        dt = t - self.last_time
        new = ~(dt <= 0.0)  # NaN (a first sample) counts as new
        ok = new & (dt <= MAX_GAP_S)
        if np.any(ok):
            d = dt[ok]
            quotient = (w[ok] - self.last_rate[ok]) / d
            alpha = 1.0 - libm_exp(-d / self.tau) if self.tau > 0.0 else np.ones_like(d)
            self.value[ok] += alpha * (quotient - self.value[ok])
        restart = new & ~ok
        self.value[restart] = 0.0
        self.last_time[new] = t[new]
        self.last_rate[new] = w[new]
        return self.value


def move_yaw(yaw: np.ndarray, yaw_rate: np.ndarray, yaw_acceleration: np.ndarray,
             h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(yaw, yaw rate) moved by h s (N,) to second order: psi + psi' h + psi'' h^2 / 2 and
    psi' + psi'' h."""
    return (yaw + yaw_rate * h + yaw_acceleration * h * h / 2.0,
            yaw_rate + yaw_acceleration * h)

