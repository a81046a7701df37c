"""The auxiliary control laws: leader tracking (17) and time-varying formation (23).

Both laws output the auxiliary acceleration r_i of (7), xi_i'' = r_i (ENU, m/s^2), which the
mapping (6) (gcs.control.mapping) turns into attitude and thrust. Each law also returns r_i', the
time derivative of r_i under (7), which the mapping differentiates into the feed-forward
body rates, and the desired yaw psi_id with its derivatives.

Where a follower's neighbour data comes from is the caller's choice, fixed per run:
- "commanded" (the paper's "accelerations are calculated mathematically"): the neighbour's
  own Command gives its acceleration r_j, jerk r_j', yaw psi_jd and yaw derivatives; position
  and velocity are measured. `NeighbourState.from_command` builds it.
- "measured": acceleration and jerk come from filtered differentiation of the measured
  velocity, and the leader's yaw acceleration from its measured yaw rate
  (`MeasuredDerivatives` builds it); a follower neighbour's yaw and yaw derivatives are
  still the ones it is commanded, psi_n relayed (`gcs.control.fleet`).

Beyond the paper, both laws take an optional integral term of the position error (gains.ki,
`gcs.control.integral`); with ki = 0, the default, they are exactly (17) and (23).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from gcs.control.formation import offset, offset_jerk
from gcs.control.integral import PositionIntegral
from gcs.control.protocols import Command
from gcs.control.trajectory import Trajectory, unwrap

AXES = ("x", "y", "z")
NEIGHBOUR_SOURCES = ("commanded", "measured")


def _per_axis(name: str, value: ArrayLike, zero: bool = False) -> np.ndarray:
    """A scalar or a 3-sequence as a (3,) float array of finite numbers > 0 (Theorem 1), or
    >= 0 when ``zero`` is allowed (ki)."""
    a = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    for axis, k in zip(AXES, a, strict=True):
        if not (np.isfinite(k) and (k >= 0.0 if zero else k > 0.0)):
            need = ">= 0" if zero else "> 0 (Theorem 1)"
            raise ValueError(f"gain {name} on axis {axis}: expected a finite number {need}, "
                             f"got {k}")
    return a


DEFAULT_INTEGRAL_LIMIT = 2.0
"""m/s^2: the most acceleration the integral term may ask for, per axis (anti-windup clamp)."""
DEFAULT_INTEGRAL_ZONE = 1.0
"""m: an axis starts integrating once its error has come within this (anti-windup: the
start-up transient is left to the PD part, gcs.control.integral)."""


@dataclass(frozen=True)
class Gains:
    """Diagonal gains of one agent's law: K_P = diag(kp) (19)/(25), K_D = diag(kd) (18)/(24),
    and the optional integral gain K_I = diag(ki) with its clamp (`gcs.control.integral`, an
    extension
    of the paper; ki = 0, the default, is the paper's PD law exactly).

    Accepts scalars or 3-sequences (x, y, z); every kp, kd must be > 0 (Theorem 1), every ki
    >= 0 and every limit > 0."""

    kp: np.ndarray
    """Proportional gains per axis x, y, z, 1/s^2."""
    kd: np.ndarray
    """Derivative gains per axis x, y, z, 1/s."""
    ki: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Integral gains per axis x, y, z, 1/s^3 (0: no integral on that axis)."""
    limit: np.ndarray = field(default_factory=lambda: np.full(3, DEFAULT_INTEGRAL_LIMIT))
    """Anti-windup clamp per axis, m/s^2: |k_i z| <= limit."""
    zone: np.ndarray = field(default_factory=lambda: np.full(3, DEFAULT_INTEGRAL_ZONE))
    """Anti-windup per axis, m: integrate from the first sample with |e| <= zone on."""
    frame: Literal["world", "heading"] = "world"
    """Where the integral is kept: the world's axes, or the agent's yaw frame (x ahead, y
    left), where a disturbance fixed in the vehicle's body stays fixed."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _per_axis("kp", self.kp))
        object.__setattr__(self, "kd", _per_axis("kd", self.kd))
        object.__setattr__(self, "ki", _per_axis("ki", self.ki, zero=True))
        object.__setattr__(self, "limit", _per_axis("integral limit", self.limit))
        object.__setattr__(self, "zone", _per_axis("integral zone", self.zone))
        if self.frame not in ("world", "heading"):
            raise ValueError(f"integral frame: expected 'world' or 'heading', got {self.frame!r}")

    @classmethod
    def of(cls, kp: float | Sequence[float], kd: float | Sequence[float],
           ki: float | Sequence[float] = 0.0,
           limit: float | Sequence[float] = DEFAULT_INTEGRAL_LIMIT,
           zone: float | Sequence[float] = DEFAULT_INTEGRAL_ZONE,
           frame: Literal["world", "heading"] = "world") -> Gains:
        """Gains from scalars (same on every axis) or 3-sequences (x, y, z)."""
        kp_, kd_, ki_, limit_, zone_ = (np.asarray(g, dtype=float)
                                        for g in (kp, kd, ki, limit, zone))
        return cls(kp_, kd_, ki_, limit_, zone_, frame)

    def integral(self) -> PositionIntegral:
        """A fresh integral state for these gains (one agent)."""
        return PositionIntegral(self.ki, self.limit, self.zone,
                                heading=self.frame == "heading")


PAPER_GAINS = Gains.of(1.0, 1.0)
"""Section 5: k_p = k_d = 1 on every axis of every agent."""


@dataclass(frozen=True)
class AgentState:
    """What the station knows of one agent, ENU world."""

    position: np.ndarray
    """xi_i, ENU, m."""
    velocity: np.ndarray
    """xi_i', ENU, m/s."""
    yaw: float = 0.0
    """psi_i, rad, ENU (counter-clockwise from east)."""
    yaw_rate: float = 0.0
    """psi_i', rad/s."""
    acceleration: np.ndarray | None = None
    """xi_i'' as measured (specific force rotated to ENU, plus gravity), m/s^2; None when
    unknown. The laws' r_i' then uses it instead of assuming xi_i'' = r_i (7): while the
    attitude loop lags, that assumption makes the rate feed-forward disagree with the actual
    derivative of the desired attitude, and with the paper's slow attitude gains the
    disagreement alone destabilises the loop."""

    def own_acceleration(self, r: np.ndarray) -> np.ndarray:
        """xi_i'' for r_i': the measured one when known, else r_i (7)."""
        return r if self.acceleration is None else np.asarray(self.acceleration, dtype=float)


@dataclass(frozen=True)
class NeighbourState:
    """Neighbour j as seen by agent i: its state plus its acceleration and jerk."""

    state: AgentState
    """Position and velocity (measured), yaw psi_j and yaw rate psi_j'."""
    acceleration: np.ndarray
    """xi_j'', ENU, m/s^2."""
    jerk: np.ndarray
    """xi_j''', ENU, m/s^3."""
    yaw_acceleration: float = 0.0
    """psi_j'', rad/s^2."""
    yaw_jerk: float = 0.0
    """psi_j''', rad/s^3 (only enters r_i'; 0 when unknown)."""

    def at(self, dt: float) -> NeighbourState:
        """This neighbour ``dt`` s later (earlier for dt < 0), by Taylor expansion in its own
        derivatives: xi + xi' dt + xi'' dt^2/2 + xi^(3) dt^3/6, xi' + xi'' dt + xi^(3) dt^2/2,
        xi'' + xi^(3) dt (jerk held), and the same for the yaw.

        Law (23) compares agent i with its neighbour j at one instant: e_i(t) = xi_i(t) -
        xi_j(t) - R(psi_j(t)) c. Two vehicles' samples are taken at different times (other
        stream phases, other rates, one delayed on the link); using j's sample as if it were
        taken at i's sample time would add (xi_j' + C') (t_i - t_j) to the error, 1 cm at
        0.5 m/s and 20 ms. The station therefore moves j's state to i's sample time with this.
        ``at(0.0)`` is this very object (lockstep samples are simultaneous)."""
        if dt == 0.0:
            return self
        st = self.state
        a = np.asarray(self.acceleration, dtype=float)
        j = np.asarray(self.jerk, dtype=float)
        dt2, dt3 = dt * dt / 2.0, dt * dt * dt / 6.0
        v0 = np.asarray(st.velocity, dtype=float)
        position = np.asarray(st.position, dtype=float) + v0 * dt + a * dt2 + j * dt3
        velocity = v0 + a * dt + j * dt2
        ya, yj = self.yaw_acceleration, self.yaw_jerk
        yaw = st.yaw + st.yaw_rate * dt + ya * dt2 + yj * dt3
        yaw_rate = st.yaw_rate + ya * dt + yj * dt2
        measured = None if st.acceleration is None else np.asarray(st.acceleration) + j * dt
        return NeighbourState(AgentState(position, velocity, yaw, yaw_rate, measured),
                              a + j * dt, j, ya + yj * dt, yj)

    @classmethod
    def from_command(cls, measured: AgentState, command: Command) -> NeighbourState:
        """The "commanded" option: measured position and velocity; acceleration r_j, jerk
        r_j' and the yaw psi_jd with its derivatives from the neighbour's own Command."""
        return cls(AgentState(measured.position, measured.velocity, command.yaw,
                              command.yaw_rate),
                   command.r, command.r_dot, command.yaw_acceleration, command.yaw_jerk)


class Differentiator:
    """First-order filtered derivative y = s / (tau s + 1) x at a fixed step dt, discretised
    by backward Euler: y_k = (tau y_(k-1) + x_k - x_(k-1)) / (tau + dt).

    A step in x of size d gives y = d / (tau + dt) decaying with time constant tau, s; a ramp
    of slope a gives y -> a. Works on scalars and arrays alike."""

    def __init__(self, dt: float, tau: float) -> None:
        if not dt > 0.0:
            raise ValueError(f"dt: expected > 0 s, got {dt}")
        if not tau >= 0.0:
            raise ValueError(f"tau: expected >= 0 s, got {tau}")
        self.dt, self.tau = float(dt), float(tau)
        self._last: np.ndarray | None = None
        self.value: np.ndarray = np.zeros(())

    def update(self, x: ArrayLike, dt: float | None = None) -> np.ndarray:
        """Feed the next sample, taken ``dt`` s after the previous one (the fixed step when
        None); returns the derivative. The first sample only primes the filter (derivative
        0); a sample not newer than the previous one (dt <= 0: repeated or reordered) is
        not differentiated (the value stays)."""
        x = np.asarray(x, dtype=float)
        step = self.dt if dt is None else float(dt)
        if self._last is None:
            self.value = np.zeros_like(x)
        elif step <= 0.0:
            return self.value
        else:
            self.value = (self.tau * self.value + (x - self._last)) / (self.tau + step)
        self._last = x.copy()
        return self.value


class MeasuredDerivatives:
    """The "measured" option: one neighbour's acceleration, jerk and yaw acceleration from
    telemetry by cascaded filtered differentiation (velocity -> acceleration -> jerk,
    yaw rate -> yaw acceleration). Call `update` once per new sample, with the samples'
    real spacing (dt s; the fixed step when None)."""

    def __init__(self, dt: float, tau: float = 0.1) -> None:
        self._acc = Differentiator(dt, tau)
        self._jerk = Differentiator(dt, tau)
        self._yaw_acc = Differentiator(dt, tau)

    def update(self, measured: AgentState, dt: float | None = None) -> NeighbourState:
        acc = self._acc.update(measured.velocity, dt)
        jerk = self._jerk.update(acc, dt)
        yaw_acc = float(self._yaw_acc.update(measured.yaw_rate, dt))
        return NeighbourState(measured, acc.copy(), jerk.copy(), yaw_acc)


class LeaderTracking:
    """Trajectory tracking law of the leader, (17):
        r_n = -K_D (xi_n' - m') - K_P (xi_n - m) + m'',
    and, with xi_n'' = r_n (7), its derivative
        r_n' = -K_D (r_n - m'') - K_P (xi_n' - m') + m'''.
    The desired yaw psi_nd is the trajectory's (heading atan2(m'_y, m'_x) by default),
    unwrapped to stay continuous and near the agent's yaw at the first command.

    With gains.ki > 0 (an extension of the paper, `gcs.control.integral`) r_n gains -K_I z_n,
    z_n' = xi_n - m, and r_n' gains -K_I z_n'."""

    def __init__(self, trajectory: Trajectory, gains: Gains) -> None:
        self.trajectory = trajectory
        self.gains = gains
        self.integral = gains.integral()
        """The integral term's state (inactive when ki = 0: the paper's law)."""
        self._last_yaw: float | None = None

    def command(self, t: float, state: AgentState) -> Command:
        """Command at mission time t, s, for the leader's state (ENU)."""
        m = self.trajectory.sample(t)
        kp, kd = self.gains.kp, self.gains.kd
        e = np.asarray(state.position, dtype=float) - m.position
        e_dot = np.asarray(state.velocity, dtype=float) - m.velocity
        r = -kd * e_dot - kp * e + m.acceleration
        integral = self.integral
        if integral.active:
            r = r + integral.update(t, e, yaw=m.yaw, yaw_rate=m.yaw_rate)
        r_dot = -kd * (state.own_acceleration(r) - m.acceleration) - kp * e_dot + m.jerk
        if integral.active:
            r_dot = r_dot + integral.rate_term()
        yaw = unwrap(state.yaw if self._last_yaw is None else self._last_yaw, m.yaw)
        self._last_yaw = yaw
        return Command(r, r_dot, yaw, m.yaw_rate, m.yaw_acceleration, m.yaw_jerk, e, e_dot)


class FollowerFormation:
    """Time-varying formation law of a follower i, (23), applied per edge (R_j R_i) with the
    neighbour j in place of the leader n:
        r_ij = -K_D (xi_i' - xi_j' - C_ji') - K_P (xi_i - xi_j - C_ji) + xi_j'' + C_ji'',
        C_ji = R(psi_j) c_ji (11), C_ji', C_ji'' by (13)-(16),
    and r_i the mean of r_ij over j in N_i (for the leader-centred graph, N_i = {R_n} and
    this is exactly (23)). psi_id = psi_j (the mean over N_i). With xi_i'' = r_i (7),
        r_ij' = -K_D (r_i - xi_j'' - C_ji'') - K_P (xi_i' - xi_j' - C_ji') + xi_j''' + C_ji'''.

    With gains.ki > 0 (an extension of the paper, `gcs.control.integral`) r_i gains -K_I z_i with
    z_i' = e_i, the mean edge error, and r_i' gains -K_I z_i'.
    """

    def __init__(self, labels: Mapping[int, ArrayLike], gains: Gains) -> None:
        """labels: j -> c_ji (m, leader-yaw frame) for every neighbour j in N_i."""
        if not labels:
            raise ValueError("a follower needs at least one neighbour (labels is empty)")
        self.labels = {int(j): np.asarray(c, dtype=float) for j, c in labels.items()}
        self.gains = gains
        self.integral = gains.integral()
        """The integral term's state (inactive when ki = 0: the paper's law)."""
        self._last_yaw: float | None = None

    def command(self, t: float, state: AgentState,
                neighbours: Mapping[int, NeighbourState]) -> Command:
        """Command at agent i's sample time t, s, on the mission clock, for agent i's state
        and its neighbours' (ENU). (23) itself does not use t (the time enters through the
        neighbours); the integral term's step does."""
        missing = [j for j in self.labels if j not in neighbours]
        if missing:
            raise ValueError(f"neighbour states missing for agents {missing}")
        kp, kd = self.gains.kp, self.gains.kd
        xi = np.asarray(state.position, dtype=float)
        xi_dot = np.asarray(state.velocity, dtype=float)
        n = len(self.labels)
        r = np.zeros(3)
        feed = np.zeros(3)  # mean of xi_j'' + C'' (enters r_i' through r_i - xi_j'' - C'')
        rest = np.zeros(3)  # mean of -K_P e' + xi_j''' + C'''
        e_mean, e_dot_mean = np.zeros(3), np.zeros(3)
        for j, c in self.labels.items():
            nb = neighbours[j]
            psi, psi1 = nb.state.yaw, nb.state.yaw_rate
            psi2, psi3 = nb.yaw_acceleration, nb.yaw_jerk
            big_c, big_c1, big_c2 = offset(c, psi, psi1, psi2)
            big_c3 = offset_jerk(c, psi, psi1, psi2, psi3)
            e = xi - np.asarray(nb.state.position, dtype=float) - big_c
            e_dot = xi_dot - np.asarray(nb.state.velocity, dtype=float) - big_c1
            ff = np.asarray(nb.acceleration, dtype=float) + big_c2
            r += (-kd * e_dot - kp * e + ff) / n
            feed += ff / n
            rest += (-kp * e_dot + np.asarray(nb.jerk, dtype=float) + big_c3) / n
            e_mean += e / n
            e_dot_mean += e_dot / n
        yaw, yaw1, yaw2, yaw3 = self._desired_yaw(state, neighbours)
        integral = self.integral
        if integral.active:
            r = r + integral.update(t, e_mean, yaw=yaw, yaw_rate=yaw1)
        r_dot = -kd * (state.own_acceleration(r) - feed) + rest
        if integral.active:
            r_dot = r_dot + integral.rate_term()
        return Command(r, r_dot, yaw, yaw1, yaw2, yaw3, e_mean, e_dot_mean)

    def _desired_yaw(self, state: AgentState, neighbours: Mapping[int, NeighbourState]
                     ) -> tuple[float, float, float, float]:
        """psi_id = psi_j and its derivatives, averaged over N_i (angles unwrapped to the
        first neighbour's before averaging), then unwrapped to stay continuous."""
        nbs = [neighbours[j] for j in self.labels]
        ref = nbs[0].state.yaw
        yaw = float(np.mean([unwrap(ref, nb.state.yaw) for nb in nbs]))
        yaw = unwrap(state.yaw if self._last_yaw is None else self._last_yaw, yaw)
        self._last_yaw = yaw
        return (yaw, float(np.mean([nb.state.yaw_rate for nb in nbs])),
                float(np.mean([nb.yaw_acceleration for nb in nbs])),
                float(np.mean([nb.yaw_jerk for nb in nbs])))
