"""The optional integral term of the position laws: an extension of the paper, not its law.

The paper's laws (17) and (23) are PD: with xi_i'' = r_i + d_i, a steady disturbance d_i
(wind on a dragging airframe, a wrong hover thrust: an acceleration, m/s^2, i.e. a force over
the mass) leaves the steady-state error e_i = d_i / k_p per axis. With ``ki`` > 0 on an axis
the law gains the state z_i = integral of e_i dt (m s) and the term -K_I z_i:

    r_i = (the paper's r_i) - K_I z_i,        z_i' = e_i,

so the error obeys e_i''' + k_d e_i'' + k_p e_i' + k_i e_i = d_i' and a constant d_i leaves no
steady error (z_i settles at d_i / k_i). Each axis's closed loop is s^3 + k_d s^2 + k_p s + k_i,
stable (Routh-Hurwitz) iff k_p, k_d, k_i > 0 and k_i < k_p k_d (`gcs.control.stability`). ki = 0 on
every axis (the default) is the paper's law exactly: no state, no term.

Anti-windup, three mechanisms (all leave the linear loop above untouched while they do not
act):
- clamp: |k_i z_i| never exceeds ``limit`` (m/s^2, per axis): the integral can never ask for
  more acceleration than that, however long an error lasts;
- conditional integration at the start: an axis starts integrating only once its error has
  first come within ``zone`` (m), and from then on integrates whatever the error: the
  start-up transient (the climb from the ground, a formation far from its slots) is the PD
  part's to remove, and integrating it would only overshoot; a disturbance that builds up
  later (a steady wind pushing the formation 1.6 m downwind at k_p = 1) is integrated;
- conditional integration on the output: while the agent's last setpoint was saturated
  (normalised thrust clamped at 0 or 1, ``hold``), z is frozen: the vehicle cannot do more, so
  the error then says nothing the integral could fix.

Discretisation: at each new sample, dt s after the previous one, z += e dt (the error of this
sample), then the clamp; the law uses the new z. The first sample, and one not newer than the
latest (dt <= 0: a repeat or an older one), does not integrate. z' (for r_i', the rate
feed-forward) is e where the axis integrated and 0 where it is clamped, held or not yet
engaged.

In the heading frame (``heading``, the mission's ``integral_frame: heading``) the horizontal
error is integrated in the agent's yaw frame (x ahead, y left; z stays vertical) and the term
turned back: with R = R(psi), psi the agent's commanded yaw,

    z_h' = R^T e,    term = -R K_I z_h,    term' = -R K_I z_h' - psi' J R K_I z_h,

J the rotation by +90 deg about z. A disturbance fixed in the vehicle's body (an estimator's
tilt error of a tenth of a degree is g sin(0.1 deg) = 0.017 m/s^2) then settles into z_h
however the agent turns; in the world frame it turns with the heading, and an integral there
only follows it below its own bandwidth. With psi constant both frames are the same loop.

One class for one agent ((3,) arrays, `gcs.control.laws`) and for the fleet ((N, 3) rows,
`gcs.control.fleet`, updated level by level).
"""

from __future__ import annotations

from types import EllipsisType

import numpy as np
from numpy.typing import ArrayLike

from gcs.control.rotations import turn_about_up


class PositionIntegral:
    """z = integral of e dt per axis (m s), with the anti-windup of the module docstring."""

    def __init__(self, ki: ArrayLike, limit: ArrayLike, zone: ArrayLike,
                 rows: int | None = None, heading: ArrayLike = False) -> None:
        """ki: 1/s^3 per axis, >= 0; limit: m/s^2, > 0; zone: m, > 0 (each (3,), or (N, 3)
        for N rows); rows: N for the fleet's (N, 3) state, None for one agent's (3,);
        heading: integrate in the yaw frame (per row for the fleet; see the module
        docstring), else in the world frame."""
        shape = (3,) if rows is None else (rows, 3)
        self.heading = np.broadcast_to(np.asarray(heading, dtype=bool), shape[:-1]).copy()
        """Per row: the integral is kept in the agent's yaw frame."""
        self.turns = bool(self.heading.any())
        self._c = np.ones(shape[:-1])
        self._s = np.zeros(shape[:-1])
        self._yaw_rate = np.zeros(shape[:-1])
        """cos psi, sin psi, psi' of the latest update (1, 0, 0 on world-frame rows)."""
        self._term = np.zeros(shape)
        """-R K_I z_h of the latest update, world axes (the heading frame's rate turns it)."""
        self.ki = np.broadcast_to(np.asarray(ki, dtype=float), shape).copy()
        self.limit = np.broadcast_to(np.asarray(limit, dtype=float), shape).copy()
        self.zone = np.broadcast_to(np.asarray(zone, dtype=float), shape).copy()
        if np.any(self.ki < 0.0) or not np.all(np.isfinite(self.ki)):
            raise ValueError(f"ki: expected finite numbers >= 0, got {self.ki.tolist()}")
        if not np.all(self.limit > 0.0):
            raise ValueError(f"integral limit: expected > 0 m/s^2, got {self.limit.tolist()}")
        if not np.all(self.zone > 0.0):
            raise ValueError(f"integral zone: expected > 0 m, got {self.zone.tolist()}")
        self.active = bool(np.any(self.ki > 0.0))
        """Any axis with an integral (else the paper's law: nothing to do)."""
        with np.errstate(divide="ignore"):
            self.bound = np.where(self.ki > 0.0, self.limit / self.ki, 0.0)
        """|z| bound per axis, m s (0 where ki = 0: no state)."""
        self.z = np.zeros(shape)
        """The integral of e, m s."""
        self.rate = np.zeros(shape)
        """z' of the latest update, m."""
        self.hold = np.zeros(shape[:-1], dtype=bool)
        """Conditional integration: True (per agent) freezes z at the next update."""
        self.engaged = np.zeros(shape, dtype=bool)
        """Per axis: its error has come within the zone (it integrates from then on)."""
        self._last_t = np.full(shape[:-1], np.nan)

    @classmethod
    def inactive(cls, rows: int) -> PositionIntegral:
        """No integral term on any of ``rows`` agents (ki = 0 everywhere): the state a
        `FormationLaw` without one keeps, for the station's anti-windup hold."""
        return cls(np.zeros(3), np.ones(3), np.ones(3), rows=rows)

    def update(self, t: ArrayLike, e: np.ndarray, rows: slice | None = None,
               yaw: ArrayLike = 0.0, yaw_rate: ArrayLike = 0.0) -> np.ndarray:
        """A sample at time t (s; scalar, or one per row) with error e (m); returns the term
        -K_I z to add to r (m/s^2). Call once per command; ``rows``: only those rows of the
        fleet's state (a level of the graph walk), None: all; yaw, yaw_rate: the agents'
        commanded psi (rad, ENU) and psi' (rad/s), used by heading-frame rows."""
        at = ... if rows is None else rows
        z, bound = self.z[at], self.bound[at]
        if not self.active:
            return np.zeros_like(z)
        if self.turns:
            heading = self.heading[at]
            self._c[at] = np.where(heading, np.cos(yaw), 1.0)
            self._s[at] = np.where(heading, np.sin(yaw), 0.0)
            self._yaw_rate[at] = np.where(heading, yaw_rate, 0.0)
            e = self._turn(e, at, -1.0)
        t = np.broadcast_to(np.asarray(t, dtype=float), self._last_t[at].shape)
        dt = t - self._last_t[at]  # NaN at the first sample
        self._last_t[at] = np.fmax(self._last_t[at], t)  # an older sample moves nothing
        step = np.where(np.isfinite(dt) & (dt > 0.0) & ~self.hold[at], dt, 0.0)[..., None]
        self.engaged[at] |= np.abs(e) <= self.zone[at]
        step = np.where(self.engaged[at], step, 0.0)
        raw = z + e * step
        # z' is e only where z actually moved by it (not at the clamp, not held)
        self.rate[at] = np.where((step > 0.0) & (np.abs(raw) < bound), e, 0.0)
        self.z[at] = np.clip(raw, -bound, bound)
        term = -self.ki[at] * self.z[at]
        if not self.turns:
            return term
        self._term[at] = self._turn(term, at, 1.0)
        return self._term[at].copy()  # a view would change with the next update

    def rate_term(self, rows: slice | None = None) -> np.ndarray:
        """-K_I z' of the latest update, m/s^3 (adds to r'); ``rows`` as in `update`. In
        the heading frame also the term's turn with the yaw, -psi' J R K_I z_h."""
        at = ... if rows is None else rows
        rate = -self.ki[at] * self.rate[at]
        if not self.turns:
            return rate
        term = self._term[at]
        turned = self._turn(rate, at, 1.0)
        w = self._yaw_rate[at]
        turned[..., 0] -= w * term[..., 1]  # psi' J v = psi' (-v_y, v_x, 0)
        turned[..., 1] += w * term[..., 0]
        return turned

    def _turn(self, v: np.ndarray, at: slice | EllipsisType, sign: float) -> np.ndarray:
        """v (m or m/s^2, (..., 3)) turned by +psi (``sign`` 1: yaw frame to world) or -psi
        (-1: world to yaw frame) about z, with the latest update's psi per row."""
        return turn_about_up(v, self._c[at], sign * self._s[at])
