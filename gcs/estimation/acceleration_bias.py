"""The slow horizontal bias of each agent's measured acceleration, read as its estimator's tilt.

An autopilot flies on its estimator, and its estimator's attitude can be off by a few
hundredths of a degree for minutes (ArduCopter SITL's EKF: +0.06 deg in roll and pitch, in
body axes). That does two things the position loop cannot tell from a real error:

- the station reads each agent's acceleration from the reported attitude and specific force
  (`gcs.estimation.fleet_placement`), so it reads g delta that is not there. That
  acceleration is e'' in r' (the rate feed-forward), and the attitude loop, told to turn at
  that rate, stands off its target;
- the vehicle holds its estimate on the target, so its thrust points delta away from what
  was asked: it flies g sin(delta) (R B) short of what it was sent.

B shows against the velocity's own derivative, which the estimator's position fixes keep
right on average. Per agent, at each new sample (spacing dt s), in its yaw frame (R = R(psi),
x along the heading, y to its left; ENU):

    d = (v - v_prev) / dt                       what the velocity did over the interval
    B <- B + alpha (R^T ((a + a_prev) / 2 - d) - B),   alpha = min(dt / tau, 1)

horizontal only, not on the ground, and not across a gap of more than ``max_gap`` (the mean
of two accelerations is no longer the interval's). The station then flies a - R B as the measured
acceleration and sends u = r + R B, u' = r' + psi' J R B (J the quarter turn), the laws' own r
unchanged (a follower feeds forward its neighbour's r, which the neighbour now flies). B is
the telemetry's error whatever is flown, so it is not inside the position loop and cannot
ring with the PD (an integral term, the closed-loop alternative, does: s^3 + k_d s^2 +
k_p s + k_i).

Why not the shortfall itself, u - d: an autopilot flies u 0.1-0.2 s late, and the lag times
the slots' jerk is a shortfall fixed in the yaw frame too (0.03-0.13 m/s^2 on ArduCopter
SITL); sending it back made the paper mission's leader 102 mm RMS off instead of 28. Taking
the measurement's bias as the tilt is wrong where the accelerometer itself is biased and the
estimator's attitude is not; then leave it off. Off (``tau`` None) by default.
"""

from __future__ import annotations

import numpy as np

from gcs.control.rotations import turn_about_up

__all__ = ["AccelerationBias"]


def _to_heading(v: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 2) R(psi)^T of the horizontal part of (N, 3) ENU vectors."""
    return turn_about_up(v, np.cos(yaw), -np.sin(yaw))[:, :2]


def _to_world(h: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 3) ENU R(psi) of (N, 2) yaw-frame vectors, zero up."""
    return turn_about_up(np.column_stack([h, np.zeros(len(yaw))]), np.cos(yaw), np.sin(yaw))


class AccelerationBias:
    """B of n agents (module docstring), m/s^2, each row in its agent's yaw frame."""

    def __init__(self, n: int, tau: float, max_gap: float = 0.1,
                 value: np.ndarray | None = None) -> None:
        """tau: the estimate's time constant, s (slower than the vehicle's estimator
        corrects its velocity: that velocity follows its attitude for a few seconds);
        max_gap: the longest sample spacing compared, s; value: (n, 2) the estimates to
        start from (zero)."""
        self.tau = tau
        self.max_gap = max_gap
        self.value = np.zeros((n, 2)) if value is None else np.array(value, dtype=float)
        """(n, 2) B, m/s^2, yaw frame (x ahead, y left)."""
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # velocity, acceleration
        self._raw: np.ndarray | None = None

    def correct(self, acceleration: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """(N, 3) ENU the measured acceleration less R B (the raw one is kept for
        `update`)."""
        self._raw = acceleration
        return acceleration - _to_world(self.value, yaw)

    def update(self, dt: np.ndarray, velocity: np.ndarray, yaw: np.ndarray,
               airborne: np.ndarray) -> None:
        """Feed every row its new sample: dt (N,) s since its previous one (0: a repeat,
        nothing changes), velocity (N, 3) ENU m/s, yaw (N,) rad, with the acceleration last
        given to `correct`; rows on the ground or without an accelerometer (NaN) keep their
        estimates, as do rows without a velocity or a yaw, and samples spaced more than
        ``max_gap`` (the next one is compared with them)."""
        raw = self._raw
        if raw is None:
            return
        last, self._last = self._last, (velocity.copy(), raw.copy())
        if last is None:
            return
        v0, a0 = last
        fresh = ((dt > 0.0) & (dt <= self.max_gap) & airborne & np.isfinite(yaw)
                 & np.isfinite(raw).all(axis=1) & np.isfinite(a0).all(axis=1)
                 & np.isfinite(velocity).all(axis=1) & np.isfinite(v0).all(axis=1))
        step = np.where(fresh, dt, 1.0)
        d = (velocity - v0) / step[:, None]
        alpha = np.minimum(step / self.tau, 1.0)[:, None]
        seen = _to_heading(0.5 * (raw + a0) - d, yaw)
        # np.where, not alpha 0: a NaN row times 0 is NaN
        self.value = np.where(fresh[:, None], self.value + alpha * (seen - self.value),
                              self.value)

    def compensate(self, r: np.ndarray, r_dot: np.ndarray, yaw: np.ndarray,
                   yaw_rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, u') to send for the laws' (r, r') (N, 3) ENU: r + R B and r' + psi' J R B,
        with yaw (N,) rad and yaw_rate (N,) rad/s."""
        push = _to_world(self.value, yaw)
        turn = np.column_stack([-push[:, 1], push[:, 0], np.zeros(len(yaw))])
        return r + push, r_dot + yaw_rate[:, None] * turn
