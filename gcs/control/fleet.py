"""The paper's laws, leader tracking (17) and time-varying formation (23), for the whole
fleet in one pass per tick: `FormationFleet`, the shipped `FormationLaw`
(`gcs.control.protocols`), the kind a mission's ``law: paper`` names (`gcs.control.kinds`).

Rows are agents in the graph's evaluation order (`FormationGraph.order()`, the leader first).
A follower's law needs its neighbours' acceleration and jerk of this tick, so the graph is
walked level by level: level 0 is the leader, and each next level is the longest run of the
order whose agents read only agents of earlier levels; within a level every edge (R_j R_i)
and every agent is computed at once, as arrays. An agent that reads one later in the order
(followers on a cycle) gets that one's values of the previous tick, as the per-agent path
does (zero before the first tick).

`gcs.control.laws` keeps the per-agent classes (`LeaderTracking`, `FollowerFormation`,
`MeasuredDerivatives`): they are the readable reference, and `tests/control/test_fleet.py` checks
this pass against them to 1e-12. `FormationFleet` is built from them and reads their
trajectory, labels and gains; it keeps its own yaw-unwrapping memory and every row's
integral state (`gcs.control.integral`, the optional extension of the paper; inactive when ki = 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from gcs.control.integral import PositionIntegral
from gcs.control.laws import FollowerFormation, LeaderTracking
from gcs.control.protocols import FleetCommand, FleetState, NeighbourDerivatives
from gcs.control.trajectory import unwrap

TWO_PI = 2.0 * math.pi
_INTEGRAL_STATE = ("z", "rate", "engaged", "_last_t")
"""What `PositionIntegral.update` changes."""
T = TypeVar("T")


class AgentRows(Mapping[int, T], Generic[T]):
    """Read-only mapping agent -> per-agent object, built from its row on first access: the
    per-agent view of fleet arrays for code that looks at one agent."""

    def __init__(self, agents: Sequence[int], of_row: Callable[[int], T]) -> None:
        self._row = {a: k for k, a in enumerate(agents)}
        self._of_row = of_row
        self._built: dict[int, T] = {}

    def __getitem__(self, agent: int) -> T:
        item = self._built.get(agent)
        if item is None:
            item = self._built[agent] = self._of_row(self._row[agent])
        return item

    def __iter__(self) -> Iterator[int]:
        return iter(self._row)

    def __len__(self) -> int:
        return len(self._row)


class FleetDerivatives:
    """`MeasuredDerivatives` for every row: backward-Euler filtered derivatives y_k = (tau
    y_(k-1) + x_k - x_(k-1)) / (tau + dt), velocity -> acceleration -> jerk and yaw rate ->
    yaw acceleration; the first update only primes the filters (derivatives 0)."""

    def __init__(self, dt: float, tau: float = 0.1) -> None:
        if not dt > 0.0:
            raise ValueError(f"dt: expected > 0 s, got {dt}")
        if not tau >= 0.0:
            raise ValueError(f"tau: expected >= 0 s, got {tau}")
        self.dt, self.tau = float(dt), float(tau)
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.value: NeighbourDerivatives | None = None
        """The latest derivatives, None before the first update."""

    def _step(self, y: np.ndarray, x: np.ndarray, last: np.ndarray, dt: np.ndarray
              ) -> np.ndarray:
        d = dt if y.ndim == 1 else dt[:, None]
        return (self.tau * y + (x - last)) / (self.tau + d)

    def update(self, velocity: np.ndarray, yaw_rate: np.ndarray,
               dt: np.ndarray | None = None) -> NeighbourDerivatives:
        """Feed every row's velocity (N, 3), m/s, and yaw rate (N,), rad/s, sampled dt (N,)
        s after its previous sample (None: the nominal period). A row with dt <= 0 brings no
        new sample (a repeat): it keeps its derivatives and filter state."""
        v, w = np.array(velocity, dtype=float), np.array(yaw_rate, dtype=float)
        step = np.full(len(w), self.dt) if dt is None else np.asarray(dt, dtype=float)
        if self._last is None or self.value is None:
            acc, jerk, yaw_acc = np.zeros_like(v), np.zeros_like(v), np.zeros_like(w)
        else:
            last_v, last_acc, last_w = self._last
            fresh = step > 0.0
            safe = np.where(fresh, step, 1.0)
            acc = self._step(self.value.acceleration, v, last_v, safe)
            jerk = self._step(self.value.jerk, acc, last_acc, safe)
            yaw_acc = self._step(self.value.yaw_acceleration, w, last_w, safe)
            if not fresh.all():
                acc = np.where(fresh[:, None], acc, self.value.acceleration)
                jerk = np.where(fresh[:, None], jerk, self.value.jerk)
                yaw_acc = np.where(fresh, yaw_acc, self.value.yaw_acceleration)
                v = np.where(fresh[:, None], v, last_v)
                w = np.where(fresh, w, last_w)
        self._last = (v, acc, w)
        self.value = NeighbourDerivatives(acc, jerk, yaw_acc, np.zeros_like(w))
        return self.value


@dataclass(frozen=True)
class _Level:
    """One level of the walk: rows start..stop of the order and their edges (R_j R_i),
    grouped by follower in the law's neighbour order."""

    rows: slice
    owner: np.ndarray
    """(E,) row of the follower i of each edge, relative to rows.start."""
    neighbour: np.ndarray
    """(E,) row of the neighbour j of each edge."""
    label: np.ndarray
    """(E, 3) c_ji, m, leader-yaw frame."""
    kp_edge: np.ndarray
    kd_edge: np.ndarray
    """(E, 3) the follower's gains on its edges."""
    kp: np.ndarray
    kd: np.ndarray
    """(n, 3) the followers' gains."""
    first: np.ndarray
    """(n,) the first edge of each follower (np.add.reduceat's offsets)."""
    count: np.ndarray
    """(n, 1) card N_i; `count_edge` (E, 1) the same on each edge."""
    count_edge: np.ndarray
    single: bool
    """Every follower of the level has one neighbour (the means are the values)."""

    def mean(self, per_edge: np.ndarray) -> np.ndarray:
        """Sum over each follower's edges of values already divided by card N_i."""
        return per_edge if self.single else np.add.reduceat(per_edge, self.first, axis=0)


class FormationFleet:
    """(17) for the leader and (23) for every follower, for all agents per call (see the
    module docstring). Rows follow `agents`, the evaluation order."""

    def __init__(self, order: Sequence[int], laws: Mapping[int, LeaderTracking | FollowerFormation]
                 ) -> None:
        self.agents = [int(a) for a in order]
        if not self.agents:
            raise ValueError("a fleet needs at least one agent")
        self.row = {a: k for k, a in enumerate(self.agents)}
        leader = laws[self.agents[0]]
        if not isinstance(leader, LeaderTracking):
            raise ValueError(f"agent {self.agents[0]} comes first in the order but its law is "
                             "not the leader's tracking law (17)")
        self.leader = leader
        self.levels: list[_Level] = []
        self._times: np.ndarray | None = None
        self._t = 0.0
        follower_laws = []
        for a in self.agents[1:]:
            law = laws[a]
            if not isinstance(law, FollowerFormation):
                raise ValueError(f"agent {a}: expected the formation law (23), got "
                                 f"{type(law).__name__}")
            unknown = [j for j in law.labels if j not in self.row]
            if unknown:
                raise ValueError(f"agent {a} follows agents {unknown} outside the fleet")
            follower_laws.append(law)
        self._build_levels(follower_laws)
        n = len(self.agents)
        gains = [leader.gains] + [law.gains for law in follower_laws]
        self.integral = PositionIntegral(np.array([g.ki for g in gains]),
                                         np.array([g.limit for g in gains]),
                                         np.array([g.zone for g in gains]), rows=n)
        """Every row's integral term (`gcs.control.integral`; inactive when every ki = 0, the
        paper's
        law); set ``integral.hold`` per row for conditional integration."""
        self._last_yaw = np.full(n, np.nan)
        # what every agent offers its followers: (acc 3, jerk 3, yaw acc, yaw jerk)
        self._offered = np.zeros((n, 8))

    def _build_levels(self, laws: list[FollowerFormation]) -> None:
        """Level of row k >= 1: one more than the deepest earlier neighbour's, and never
        below row k-1's, so that each level is a run of the order and a neighbour later in
        the order is never computed before its reader."""
        level_of = [0]
        for k, law in enumerate(laws, start=1):
            earlier = [level_of[self.row[j]] for j in law.labels if self.row[j] < k]
            level_of.append(max(level_of[-1], 1 + max(earlier, default=0)))
        start = 1
        for k in range(2, len(self.agents) + 1):
            if k == len(self.agents) or level_of[k] != level_of[start]:
                self.levels.append(self._level(start, k, laws[start - 1:k - 1]))
                start = k

    def _level(self, start: int, stop: int, laws: list[FollowerFormation]) -> _Level:
        owner: list[int] = []  # per edge: the follower's index in the level
        neighbour: list[int] = []  # per edge: j's row
        label: list[np.ndarray] = []  # per edge: c_ji, m
        first: list[int] = []  # per follower: its first edge
        count: list[int] = []  # per follower: card N_i
        kp_e: list[np.ndarray] = []
        kd_e: list[np.ndarray] = []
        for i, law in enumerate(laws):
            first.append(len(owner))
            count.append(len(law.labels))
            for j, c in law.labels.items():
                owner.append(i)
                neighbour.append(self.row[j])
                label.append(c)
                kp_e.append(law.gains.kp)
                kd_e.append(law.gains.kd)
        counts = np.asarray(count, dtype=float)[:, None]
        return _Level(rows=slice(start, stop), owner=np.asarray(owner),
                      neighbour=np.asarray(neighbour), label=np.asarray(label, dtype=float),
                      kp_edge=np.asarray(kp_e), kd_edge=np.asarray(kd_e),
                      kp=np.asarray([law.gains.kp for law in laws]),
                      kd=np.asarray([law.gains.kd for law in laws]),
                      first=np.asarray(first), count=counts, count_edge=counts[owner],
                      single=bool(np.all(counts == 1.0)))

    def command(self, t: float, state: FleetState,
                measured: NeighbourDerivatives | None = None,
                times: np.ndarray | None = None) -> FleetCommand:
        """Every agent's command at mission time t, s (the leader's reference time) for the
        state of every row. measured: the "measured" option's derivatives, which followers
        then read in place of their neighbours' commanded r_j, r_j', psi_jd'', psi_jd'''
        (None: the commanded ones, the paper's "calculated mathematically").

        times: (N,) each row's sample time, s, on one clock. Law (23) compares agent i with
        its neighbour j at one instant, but two vehicles' samples are taken at different
        times (other stream phases and rates, a late link): using j's sample as if it were
        taken at i's would add (xi_j' + C') (t_i - t_j) to the error, 1 cm at 0.5 m/s and
        20 ms. So each edge moves j's state to t_i by Taylor expansion in j's own
        derivatives (as `NeighbourState.at`). None (lockstep: simultaneous samples): no
        shift."""
        self._times = times
        self._t = t
        n = len(self.agents)
        out = FleetCommand(r=np.empty((n, 3)), r_dot=np.empty((n, 3)), yaw=np.empty(n),
                           yaw_rate=np.empty(n), yaw_acceleration=np.empty(n),
                           yaw_jerk=np.empty(n), error=np.empty((n, 3)),
                           error_rate=np.empty((n, 3)))
        offered = self._offered
        if measured is not None:
            offered[:, 0:3] = measured.acceleration
            offered[:, 3:6] = measured.jerk
            offered[:, 6] = measured.yaw_acceleration
            offered[:, 7] = measured.yaw_jerk
        self._leader(t, state, out)
        if measured is None:
            self._offer(slice(0, 1), out)
        for level in self.levels:
            self._followers(level, state, out)
            if measured is None:
                self._offer(level.rows, out)
        return out

    def errors(self, t: float, state: FleetState, measured: NeighbourDerivatives | None = None,
               times: np.ndarray | None = None) -> np.ndarray:
        """(N, 3) e_i of (35)/(36) that `command` would give for this state, changing nothing
        (yaw memory, integral state, offered values are as before): the record's error of the
        measured state when the laws were flown on a predicted one (`gcs.estimation.prediction`)."""
        integral = self.integral
        last_yaw, offered, times_kept, t_kept = (self._last_yaw.copy(), self._offered.copy(),
                                                 self._times, self._t)
        kept_integral = [getattr(integral, a).copy() for a in _INTEGRAL_STATE]
        try:
            return self.command(t, state, measured, times).error
        finally:
            self._last_yaw[:], self._offered[:] = last_yaw, offered
            self._times, self._t = times_kept, t_kept
            for name, value in zip(_INTEGRAL_STATE, kept_integral, strict=True):
                getattr(integral, name)[...] = value

    def _row_times(self, rows: slice) -> np.ndarray | float:
        """Follower rows' own sample times, s (the integral's step): `times` when given,
        else the command's t."""
        return self._t if self._times is None else self._times[rows]

    def _offer(self, rows: slice, out: FleetCommand) -> None:
        """The commanded option: rows offer r, r', psi_d'', psi_d''' to their followers."""
        self._offered[rows, 0:3] = out.r[rows]
        self._offered[rows, 3:6] = out.r_dot[rows]
        self._offered[rows, 6] = out.yaw_acceleration[rows]
        self._offered[rows, 7] = out.yaw_jerk[rows]

    def _leader(self, t: float, state: FleetState, out: FleetCommand) -> None:
        """(17) on row 0; see `LeaderTracking.command`."""
        m = self.leader.trajectory.sample(t)
        kp, kd = self.leader.gains.kp, self.leader.gains.kd
        e = state.position[0] - m.position
        e_dot = state.velocity[0] - m.velocity
        r = -kd * e_dot - kp * e + m.acceleration
        integral, row = self.integral, slice(0, 1)
        if integral.active:
            r = r + integral.update(self._t, e[None, :], row)[0]  # t: the leader's time
        own = state.own_acceleration(row, r[None, :])[0]
        out.r[0] = r
        out.r_dot[0] = -kd * (own - m.acceleration) - kp * e_dot + m.jerk
        if integral.active:
            out.r_dot[0] += integral.rate_term(row)[0]
        last = self._last_yaw[0]
        yaw = unwrap(float(state.yaw[0]) if math.isnan(last) else float(last), m.yaw)
        self._last_yaw[0] = yaw
        out.yaw[0], out.yaw_rate[0] = yaw, m.yaw_rate
        out.yaw_acceleration[0], out.yaw_jerk[0] = m.yaw_acceleration, m.yaw_jerk
        out.error[0], out.error_rate[0] = e, e_dot

    def _followers(self, lv: _Level, state: FleetState, out: FleetCommand) -> None:
        """(23) on every edge of the level, then the mean over each follower's edges; see
        `FollowerFormation.command` and `gcs.control.formation.offset` / `offset_jerk`."""
        j, rows = lv.neighbour, lv.rows
        own = rows.start + lv.owner
        psi, psi1 = state.yaw[j], state.yaw_rate[j]
        nb = self._offered[j]
        psi2, psi3 = nb[:, 6], nb[:, 7]
        pos_j, vel_j, acc_j = state.position[j], state.velocity[j], nb[:, 0:3]
        times = self._times
        if times is not None:
            h = times[own] - times[j]  # (E,) s from j's sample to i's
            if np.any(h != 0.0):
                h1, h2, h3 = h[:, None], (h * h / 2.0)[:, None], (h**3 / 6.0)[:, None]
                jerk = nb[:, 3:6]
                pos_j = pos_j + vel_j * h1 + acc_j * h2 + jerk * h3
                vel_j = vel_j + acc_j * h1 + jerk * h2
                acc_j = acc_j + jerk * h1
                psi = psi + psi1 * h + psi2 * h * h / 2.0 + psi3 * h**3 / 6.0
                psi1 = psi1 + psi2 * h + psi3 * h * h / 2.0
                psi2 = psi2 + psi3 * h
        c, s = np.cos(psi), np.sin(psi)
        cx, cy, cz = lv.label[:, 0], lv.label[:, 1], lv.label[:, 2]
        # R(psi) c, dR/dpsi c and d^2R/dpsi^2 c, per edge
        rc = np.stack([c * cx - s * cy, s * cx + c * cy, cz], axis=1)
        d1c = np.stack([-s * cx - c * cy, c * cx - s * cy, np.zeros_like(cx)], axis=1)
        d2c = np.stack([-c * cx + s * cy, -s * cx - c * cy, np.zeros_like(cx)], axis=1)
        big_c1 = d1c * psi1[:, None]
        big_c2 = d1c * psi2[:, None] + d2c * (psi1**2)[:, None]
        big_c3 = d1c * (psi3 - psi1**3)[:, None] + 3.0 * d2c * psi1[:, None] * psi2[:, None]
        e = state.position[own] - pos_j - rc
        e_dot = state.velocity[own] - vel_j - big_c1
        ff = acc_j + big_c2
        n_e = lv.count_edge
        r = lv.mean((-lv.kd_edge * e_dot - lv.kp_edge * e + ff) / n_e)
        feed = lv.mean(ff / n_e)
        rest = lv.mean((-lv.kp_edge * e_dot + nb[:, 3:6] + big_c3) / n_e)
        e_mean = lv.mean(e / n_e)
        integral = self.integral
        if integral.active:
            r = r + integral.update(self._row_times(rows), e_mean, rows)
            rest = rest + integral.rate_term(rows)
        out.r[rows] = r
        out.r_dot[rows] = -lv.kd * (state.own_acceleration(rows, r) - feed) + rest
        out.error[rows] = e_mean
        out.error_rate[rows] = lv.mean(e_dot / n_e)
        # psi_id: neighbour yaws unwrapped to each follower's first neighbour, averaged
        ref = psi[lv.first][lv.owner]
        near = psi + TWO_PI * np.round((ref - psi) / TWO_PI)
        count = lv.count[:, 0]
        yaw = lv.mean(near) / count
        last = self._last_yaw[rows]
        previous = np.where(np.isnan(last), state.yaw[rows], last)
        yaw = yaw + TWO_PI * np.round((previous - yaw) / TWO_PI)
        self._last_yaw[rows] = yaw
        out.yaw[rows] = yaw
        out.yaw_rate[rows] = lv.mean(psi1) / count
        out.yaw_acceleration[rows] = lv.mean(psi2) / count
        out.yaw_jerk[rows] = lv.mean(psi3) / count
