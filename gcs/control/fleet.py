"""The paper's laws, leader tracking (17) and time-varying formation (23), for the whole
fleet in one pass per tick: `FormationFleet`, the shipped `FormationLaw`
(`gcs.control.protocols`), the kind a mission's ``law: paper`` names (`gcs.control.kinds`).

Rows are agents in the graph's evaluation order (`FormationGraph.order()`, the leader first).
A follower's law needs its neighbours' acceleration and jerk of this tick, so the graph is
walked level by level: level 0 is the leader, and each next level is the longest run of the
order whose agents read only agents of earlier levels; within a level every edge (R_j R_i)
and every agent is computed at once, as arrays. When some follower reads one later in the
order (followers on a cycle), all followers form one level solved together, each with its
neighbours' r_j and r_j' of the same tick (`gcs.control.cycles`).

The yaw a follower reads from a neighbour, for psi_id and for C_ji = R(psi) c_ji (11)-(16),
is the leader's measured psi_n when the neighbour is the leader, and otherwise the yaw that
neighbour is commanded, psi_jd and psi_jd' (its measured one before the first tick): every
follower's psi_id is then the leader's psi_n relayed along the graph, as the paper's
psi_id = psi_n asks, in every option of the neighbour acceleration.

`gcs.control.laws` keeps the per-agent classes (`LeaderTracking`, `FollowerFormation`,
`MeasuredDerivatives`): they are the readable reference, and `tests/control/test_fleet.py` checks
this pass against them to 1e-12. `FormationFleet` is built from them and reads their
trajectory, labels and gains; it keeps its own yaw-unwrapping memory and every row's
integral state (`gcs.control.integral`, the optional extension of the paper; inactive when ki = 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Generic, TypeVar

import numpy as np

from gcs.control.cycles import CycleSolve
from gcs.control.edges import edge_terms
from gcs.control.integral import PositionIntegral
from gcs.control.laws import FollowerFormation, LeaderTracking
from gcs.control.levels import Level, level_of, walk_levels
from gcs.control.protocols import FlatOutput, FleetCommand, FleetState, NeighbourDerivatives
from gcs.control.trajectory import unwrap

TWO_PI = 2.0 * math.pi
_INTEGRAL_STATE = ("z", "rate", "engaged", "_last_t")
"""What `PositionIntegral.update` changes."""
T = TypeVar("T")


def _yaw_at(psi: np.ndarray, psi1: np.ndarray, psi2: np.ndarray, psi3: np.ndarray,
            h: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A yaw (rad) and its rate and acceleration h s later, by Taylor expansion in its
    derivatives with the jerk psi3 held (as `NeighbourState.at`)."""
    return (psi + psi1 * h + psi2 * h * h / 2.0 + psi3 * h**3 / 6.0,
            psi1 + psi2 * h + psi3 * h * h / 2.0, psi2 + psi3 * h)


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


class FormationFleet:
    """(17) for the leader and (23) for every follower, for all agents per call (see the
    module docstring). Rows follow `agents`, the evaluation order."""

    def __init__(self, order: Sequence[int], laws: Mapping[int, LeaderTracking | FollowerFormation],
                 compiled: bool = True) -> None:
        """compiled: each level's edges by one kernel call (`gcs.control.edges`, equal bit
        for bit); False: by their numpy form, the reference."""
        self.compiled = compiled
        self.agents = [int(a) for a in order]
        if not self.agents:
            raise ValueError("a fleet needs at least one agent")
        self.row = {a: k for k, a in enumerate(self.agents)}
        leader = laws[self.agents[0]]
        if not isinstance(leader, LeaderTracking):
            raise ValueError(f"agent {self.agents[0]} comes first in the order but its law is "
                             "not the leader's tracking law (17)")
        self.leader = leader
        self._times: np.ndarray | None = None
        self._simultaneous = True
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
        self.levels = walk_levels(self.row, follower_laws)
        self.cycles: CycleSolve | None = None
        """The followers' joint solve when some read one at or after their own level."""
        if any(bool(np.any(lv.neighbour >= lv.rows.start)) for lv in self.levels):
            self.levels = [level_of(self.row, 1, len(self.agents), follower_laws)]
            lv = self.levels[0]
            self.cycles = CycleSolve(lv.owner, lv.neighbour, lv.count_edge[:, 0], 1,
                                     len(self.agents) - 1)
        n = len(self.agents)
        gains = [leader.gains] + [law.gains for law in follower_laws]
        self.integral = PositionIntegral(np.array([g.ki for g in gains]),
                                         np.array([g.limit for g in gains]),
                                         np.array([g.zone for g in gains]), rows=n,
                                         heading=[g.frame == "heading" for g in gains])
        """Every row's integral term (`gcs.control.integral`; inactive when every ki = 0, the
        paper's law); set ``integral.hold`` per row for conditional integration."""
        self._last_yaw = np.full(n, np.nan)
        # what every agent offers its followers: (acc 3, jerk 3, yaw acc, yaw jerk, yaw,
        # yaw rate)
        self._offered = np.zeros((n, 10))
        self._relayed = False  # no command yet: a follower's yaw is its measured one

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
        # every row sampled at one finite instant (lockstep): no edge's neighbour is moved,
        # whatever the level (`_compiled_level` checks its own edges otherwise)
        self._simultaneous = times is None or (
            math.isfinite(times[0]) and bool((times == times[0]).all()))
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
        if not self._relayed:
            offered[:, 8], offered[:, 9] = state.yaw, state.yaw_rate
            self._relayed = True
        offered[0, 8], offered[0, 9] = state.yaw[0], state.yaw_rate[0]  # psi_n, measured
        m = self.leader.trajectory.sample(t)
        if not self._compiled_leader(state, out, m, commanded=measured is None):
            self._leader(state, out, m)
            if measured is None:
                self._offer(slice(0, 1), out)
        if self.cycles is not None:
            self._relay_fixed_point()
        for level in self.levels:
            if not self._compiled_level(level, state, out, commanded=measured is None):
                self._followers(level, state, out, commanded=measured is None)
                self._offer(level.rows, out, derivatives=measured is None)
        return out

    def _compiled_level(self, lv: Level, state: FleetState, out: FleetCommand,
                        commanded: bool) -> bool:
        """`_followers` and `_offer` of one level in one kernel call
        (`gcs.control.compiled.follower_level`, equal bit for bit) where it covers the level:
        compiled, no cycle, no integral, every neighbour's sample at its reader's time (in
        lockstep, always). False: nothing done."""
        if not self.compiled or self.cycles is not None or self.integral.active:
            return False
        times = self._times
        if not self._simultaneous and times is not None and bool(
                (times[lv.rows.start + lv.owner] - times[lv.neighbour] != 0.0).any()):
            return False
        import gcs.control.compiled as kernels  # numba: loaded on first use

        kernels.follower_level(
            self._offered, lv.neighbour, lv.owner, lv.first, lv.count[:, 0], lv.single,
            lv.label, lv.kp_edge, lv.kd_edge, lv.kp, lv.kd, state.position, state.velocity,
            state.acceleration, lv.rows.start, self._last_yaw, state.yaw, commanded, out.r,
            out.r_dot, out.yaw, out.yaw_rate, out.yaw_acceleration, out.yaw_jerk, out.error,
            out.error_rate)
        return True

    def _relay_fixed_point(self) -> None:
        """Followers solved together: the yaw each offers is where the relay settles, the
        leader's yaw and its derivatives moved to the follower's own sample time (the
        relay's mean of equal values is that value)."""
        offered = self._offered
        psi, psi1, psi2, psi3 = offered[0, 8], offered[0, 9], offered[0, 6], offered[0, 7]
        h = 0.0 if self._times is None else self._times[1:] - self._times[0]
        offered[1:, 8], offered[1:, 9], offered[1:, 6] = _yaw_at(psi, psi1, psi2, psi3, h)
        offered[1:, 7] = psi3

    def errors(self, t: float, state: FleetState, measured: NeighbourDerivatives | None = None,
               times: np.ndarray | None = None) -> np.ndarray:
        """(N, 3) e_i of (35)/(36) that `command` would give for this state, changing nothing
        (yaw memory, integral state, offered values are as before): the record's error of the
        measured state when the laws were flown on a predicted one (`gcs.estimation.prediction`)."""
        with self._kept():
            return self.command(t, state, measured, times).error

    @contextmanager
    def _kept(self) -> Iterator[None]:
        """Whatever a command changes is as before on leaving: the yaw memory, the integral
        state, the sample times and what the rows offer their followers."""
        integral = self.integral
        last_yaw, offered_kept = self._last_yaw.copy(), self._offered.copy()
        times_kept, t_kept, relayed = self._times, self._t, self._relayed
        simultaneous = self._simultaneous
        kept_integral = [getattr(integral, a).copy() for a in _INTEGRAL_STATE]
        try:
            yield
        finally:
            self._last_yaw[:] = last_yaw
            self._offered[:] = offered_kept
            self._times, self._t, self._relayed = times_kept, t_kept, relayed
            self._simultaneous = simultaneous
            for name, value in zip(_INTEGRAL_STATE, kept_integral, strict=True):
                getattr(integral, name)[...] = value

    def _row_times(self, rows: slice) -> np.ndarray | float:
        """Follower rows' own sample times, s (the integral's step): `times` when given,
        else the command's t."""
        return self._t if self._times is None else self._times[rows]

    def _offer(self, rows: slice, out: FleetCommand, derivatives: bool = True) -> None:
        """Rows offer their followers r, r' (the commanded option: `derivatives`) and the
        yaw they command with its derivatives, psi_d to psi_d''' (the leader: in the
        commanded option, its yaw acceleration and jerk; its yaw is measured). So every
        follower's psi_id is psi_n (the paper, after (28)), relayed along the graph. Reading
        a follower's measured yaw instead would close a loop through the vehicles' attitude
        dynamics around every cycle of followers, and at 50 Hz that loop oscillates at half
        the rate."""
        if derivatives:
            self._offered[rows, 0:3] = out.r[rows]
            self._offered[rows, 3:6] = out.r_dot[rows]
        if derivatives or rows.start > 0:
            self._offered[rows, 6] = out.yaw_acceleration[rows]
            self._offered[rows, 7] = out.yaw_jerk[rows]
        if rows.start > 0:
            self._offered[rows, 8] = out.yaw[rows]
            self._offered[rows, 9] = out.yaw_rate[rows]

    def _compiled_leader(self, state: FleetState, out: FleetCommand, m: FlatOutput,
                         commanded: bool) -> bool:
        """`_leader` and its `_offer` with law (17)'s arithmetic in one kernel call
        (`gcs.control.compiled.leader_row`, equal bit for bit) where it covers it: compiled,
        no integral, m(t) as float arrays. False: nothing done."""
        if not self.compiled or self.integral.active:
            return False
        import gcs.control.compiled as kernels  # numba: loaded on first use

        gains = self.leader.gains
        try:
            kernels.leader_row(m.position, m.velocity, m.acceleration, m.jerk, gains.kp,
                               gains.kd, state.position, state.velocity, state.acceleration,
                               commanded, out.r, out.r_dot, out.error, out.error_rate,
                               self._offered)
        except TypeError:  # a user's trajectory's m(t) not as float64 arrays: numpy's form
            return False
        self._leader_yaw(state, out, m)
        if commanded:
            self._offered[0, 6], self._offered[0, 7] = m.yaw_acceleration, m.yaw_jerk
        return True

    def _leader_yaw(self, state: FleetState, out: FleetCommand, m: FlatOutput) -> None:
        """psi_nd unwrapped against the leader's last one, with its derivatives, on row 0."""
        last = self._last_yaw[0]
        yaw = unwrap(float(state.yaw[0]) if math.isnan(last) else float(last), m.yaw)
        self._last_yaw[0] = yaw
        out.yaw[0], out.yaw_rate[0] = yaw, m.yaw_rate
        out.yaw_acceleration[0], out.yaw_jerk[0] = m.yaw_acceleration, m.yaw_jerk

    def _leader(self, state: FleetState, out: FleetCommand, m: FlatOutput) -> None:
        """(17) on row 0 for m(t) ``m``; see `LeaderTracking.command`."""
        kp, kd = self.leader.gains.kp, self.leader.gains.kd
        e = state.position[0] - m.position
        e_dot = state.velocity[0] - m.velocity
        r = -kd * e_dot - kp * e + m.acceleration
        integral, row = self.integral, slice(0, 1)
        if integral.active:
            r = r + integral.update(self._t, e[None, :], row, m.yaw, m.yaw_rate)[0]  # t: its own
        own = state.own_acceleration(row, r[None, :])[0]
        out.r[0] = r
        out.r_dot[0] = -kd * (own - m.acceleration) - kp * e_dot + m.jerk
        if integral.active:
            out.r_dot[0] += integral.rate_term(row)[0]
        self._leader_yaw(state, out, m)
        out.error[0], out.error_rate[0] = e, e_dot

    def _followers(self, lv: Level, state: FleetState, out: FleetCommand,
                   commanded: bool = True) -> None:
        """(23) on every edge of the level, then the mean over each follower's edges; see
        `FollowerFormation.command` and `gcs.control.formation.offset` / `offset_jerk`."""
        j, rows = lv.neighbour, lv.rows
        own = rows.start + lv.owner
        # followers on a cycle, commanded: their r_j, r_j' come from the joint solve
        solve = self.cycles if commanded else None
        nb = self._offered[j]
        psi, psi1, psi2, psi3 = nb[:, 8], nb[:, 9], nb[:, 6], nb[:, 7]
        pos_j, vel_j, acc_j = state.position[j], state.velocity[j], nb[:, 0:3]
        jerk_j = nb[:, 3:6]
        times = self._times
        if times is not None:
            h = times[own] - times[j]  # (E,) s from j's sample to i's
            if (h != 0.0).any():
                h1, h2, h3 = h[:, None], (h * h / 2.0)[:, None], (h**3 / 6.0)[:, None]
                pos_j = pos_j + vel_j * h1 + acc_j * h2 + jerk_j * h3
                vel_j = vel_j + acc_j * h1 + jerk_j * h2
                acc_j = acc_j + jerk_j * h1
                psi, psi1, psi2 = _yaw_at(psi, psi1, psi2, psi3, h)
        if solve is not None:
            # a follower neighbour's r_j and r_j' come from the solve below; the shift of
            # its state to t_i (by last tick's values) stays
            joint = solve.joint[:, None]
            acc_j = np.where(joint, acc_j - nb[:, 0:3], acc_j)
            jerk_j = np.where(joint, 0.0, jerk_j)
        e, e_dot, r_edge, ff, rest_edge = edge_terms(
            psi, psi1, psi2, psi3, lv.label, lv.kp_edge, lv.kd_edge, state.position[own],
            state.velocity[own], pos_j, vel_j, acc_j, jerk_j, self.compiled)
        r, feed, rest, e_mean = (lv.share(x) for x in (r_edge, ff, rest_edge, e))
        # psi_id: neighbour yaws unwrapped to each follower's first, averaged (one: psi + 0.0)
        if lv.single:
            yaw = psi + 0.0
        else:
            ref = psi[lv.first][lv.owner]
            yaw = lv.average(psi + TWO_PI * np.round((ref - psi) / TWO_PI))
        last = self._last_yaw[rows]
        previous = np.where(np.isnan(last), state.yaw[rows], last)
        yaw = yaw + TWO_PI * np.round((previous - yaw) / TWO_PI)
        self._last_yaw[rows] = yaw
        out.yaw[rows] = yaw
        out.yaw_rate[rows] = lv.average(psi1)
        out.yaw_acceleration[rows] = lv.average(psi2)
        out.yaw_jerk[rows] = lv.average(psi3)
        integral = self.integral
        if integral.active:
            r = r + integral.update(self._row_times(rows), e_mean, rows, yaw,
                                    out.yaw_rate[rows])
            rest = rest + integral.rate_term(rows)
        r_dot = -lv.kd * (state.own_acceleration(rows, r) - feed) + rest
        if solve is not None:
            r_own, r = r, solve.accelerations(r)
            r_dot = solve.jerks(r_dot, r_own, r, np.isnan(state.acceleration[rows]), lv.kd)
        out.r[rows] = r
        out.r_dot[rows] = r_dot
        out.error[rows] = e_mean
        out.error_rate[rows] = lv.share(e_dot)
