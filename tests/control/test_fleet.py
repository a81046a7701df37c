"""The fleet pass (gcs.control.fleet, gcs.control.fleet_mapping) equals the per-agent laws and
mapping.

The reference is the per-agent path the station used to run: in graph order, each agent's
`LeaderTracking` / `FollowerFormation` command with its neighbours' commands of this tick
(or of the previous tick for a neighbour later in the order), then
`attitude_from_acceleration`. Random graphs, states, gains and several ticks in a row (so
the yaw unwrapping memory is exercised); every output within 1e-12.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gcs.control.fleet import FleetState, FormationFleet, NeighbourDerivatives
from gcs.control.fleet_derivatives import FleetDerivatives
from gcs.control.fleet_mapping import attitude_targets
from gcs.control.formation import FormationGraph
from gcs.control.laws import (
    AgentState,
    Command,
    FollowerFormation,
    Gains,
    LeaderTracking,
    MeasuredDerivatives,
    NeighbourState,
)
from gcs.control.mapping import attitude_from_acceleration
from gcs.control.trajectory import Circle, Lemniscate

TOL = {"rtol": 1e-12, "atol": 1e-12}
GRAPH_KINDS = ("centred", "tree", "multi", "cycle")


def random_graph(kind: str, n: int, rng: np.random.Generator) -> FormationGraph:
    """A valid formation graph on agent ids 1..n of the given kind: leader-centred, a tree
    (chains included), several neighbours per follower, or several neighbours with mutual
    edges between followers (a cycle in the information flow)."""
    ids = [int(v) for v in rng.permutation(np.arange(1, n + 1))]
    leader, potential = ids[0], {v: rng.normal(0.0, 3.0, 3) for v in ids}
    labels: dict[tuple[int, int], np.ndarray] = {}
    for k, i in enumerate(ids[1:], start=1):
        if kind == "centred":
            parents = [leader]
        elif kind == "tree":
            parents = [ids[int(rng.integers(0, k))]]
        else:
            size = int(rng.integers(1, min(k, 3) + 1))
            parents = [ids[int(p)] for p in rng.choice(k, size=size, replace=False)]
        for j in parents:
            labels[(j, i)] = potential[i] - potential[j]
    if kind == "cycle":
        between = [(j, i) for (j, i) in labels if j != leader]
        for j, i in between[: max(1, len(between) // 2)]:
            labels[(i, j)] = potential[j] - potential[i]
    graph = FormationGraph(sorted(ids), leader, labels)
    graph.validate()
    return graph


def random_gains(rng: np.random.Generator) -> Gains:
    """kp, kd; half the time an integral term (ki below kp kd on every axis, some axes 0)
    with its clamp, in the world or the heading frame."""
    kp, kd = rng.uniform(0.2, 5.0, 3), rng.uniform(0.2, 5.0, 3)
    if rng.random() < 0.5:
        return Gains(kp, kd)
    ki = rng.uniform(0.0, 0.9, 3) * kp * kd * (rng.random(3) < 0.8)
    frame = "heading" if rng.random() < 0.5 else "world"
    return Gains(kp, kd, ki, rng.uniform(0.3, 3.0, 3), rng.uniform(0.5, 8.0, 3), frame)


def random_holds(agents: list[int], laws: dict, fleet: FormationFleet,
                 rng: np.random.Generator) -> None:
    """The same conditional-integration holds (a saturated last setpoint) on both paths."""
    hold = rng.random(len(agents)) < 0.2
    fleet.integral.hold[:] = hold
    for k, a in enumerate(agents):
        laws[a].integral.hold = np.bool_(hold[k])


def build_laws(graph: FormationGraph, rng: np.random.Generator
               ) -> dict[int, LeaderTracking | FollowerFormation]:
    """As the runner builds them: (17) for the leader, (23) over N_i in vertex order."""
    trajectory = (Lemniscate(period=float(rng.uniform(10.0, 80.0))) if rng.random() < 0.5
                  else Circle(radius=2.0, period=float(rng.uniform(10.0, 80.0))))
    laws: dict[int, LeaderTracking | FollowerFormation] = {
        graph.leader: LeaderTracking(trajectory, random_gains(rng))}
    for i in graph.followers:
        laws[i] = FollowerFormation({j: graph.label(j, i) for j in graph.neighbours(i)},
                                    random_gains(rng))
    return laws


def random_states(agents: list[int], rng: np.random.Generator) -> dict[int, AgentState]:
    return {a: AgentState(rng.normal(0.0, 5.0, 3), rng.normal(0.0, 2.0, 3),
                          float(rng.uniform(-3 * math.pi, 3 * math.pi)), float(rng.normal()),
                          None if rng.random() < 0.3 else rng.normal(0.0, 3.0, 3))
            for a in agents}


def _same(a: Command, b: Command) -> bool:
    """Two commands equal to rounding (the fixed point of a cycle's walks is reached)."""
    x = np.concatenate([a.r, a.r_dot, [a.yaw, a.yaw_rate, a.yaw_acceleration, a.yaw_jerk]])
    y = np.concatenate([b.r, b.r_dot, [b.yaw, b.yaw_rate, b.yaw_acceleration, b.yaw_jerk]])
    return bool(np.allclose(x, y, rtol=1e-15, atol=1e-15))


def fleet_state(agents: list[int], states: dict[int, AgentState]) -> FleetState:
    nan3 = np.full(3, np.nan)
    return FleetState(
        position=np.array([states[a].position for a in agents]),
        velocity=np.array([states[a].velocity for a in agents]),
        yaw=np.array([states[a].yaw for a in agents]),
        yaw_rate=np.array([states[a].yaw_rate for a in agents]),
        acceleration=np.array([nan3 if states[a].acceleration is None
                               else states[a].acceleration for a in agents]))


class ReferencePath:
    """The per-agent pass in graph order. Followers on a cycle read each other's commands of
    the same tick: the pass is repeated on copies of the laws (their yaw memory and integral
    state untouched) until no command moves, then flown once more on the laws themselves.
    Moving such a neighbour to the reader's sample time takes its acceleration and jerk of
    the tick before (the feed-forward is this tick's)."""

    def __init__(self, graph: FormationGraph, laws: dict) -> None:
        self.graph, self.laws, self.order = graph, laws, graph.order()
        z = np.zeros(3)
        self.commands = {a: Command(z, z, 0.0, 0.0, 0.0) for a in graph.vertices}
        self.commanded: set[int] = set()
        self.cyclic = bool(graph.back_edges())

    def seen(self, j: int, states: dict[int, AgentState]) -> AgentState:
        """Neighbour j's state as its followers read it: measured, with the yaw and yaw
        rate it is commanded when it is a follower that has been commanded (the relayed
        psi_n)."""
        s = states[j]
        if j == self.graph.leader or j not in self.commanded:
            return s
        c = self.commands[j]
        return AgentState(s.position, s.velocity, c.yaw, c.yaw_rate, s.acceleration)

    def tick(self, t: float, states: dict[int, AgentState],
             measured: dict[int, tuple[np.ndarray, np.ndarray, float]] | None,
             times: dict[int, float] | None = None) -> dict[int, Command]:
        self.last = dict(self.commands)
        if self.cyclic and not self.commanded:
            # The relay's yaws around a cycle have more than one fixed point: averages
            # unwrapped from yaws far apart (random states) can settle wound by 2 pi k / m
            # around an m-cycle. The station takes psi_n relayed (the paper's psi_id = psi_n);
            # the iteration starts there so that it finds that one.
            lead = states[self.graph.leader]
            for a in self.order:
                if a != self.graph.leader:
                    c = self.commands[a]
                    self.commands[a] = Command(c.r, c.r_dot, lead.yaw, lead.yaw_rate, 0.0)
                    self.commanded.add(a)
        for _ in range(400 if self.cyclic else 0):
            before = dict(self.commands)
            self.walk(copy.deepcopy(self.laws), t, states, measured, times)
            if all(_same(before[a], self.commands[a]) for a in self.order):
                break
        return self.walk(self.laws, t, states, measured, times)

    def walk(self, laws: dict, t: float, states: dict[int, AgentState],
             measured: dict[int, tuple[np.ndarray, np.ndarray, float]] | None,
             times: dict[int, float] | None) -> dict[int, Command]:
        for i in self.order:
            law = laws[i]
            if isinstance(law, LeaderTracking):
                self.commands[i] = law.command(t, states[i])
                continue
            nbs = {}
            for j in self.graph.neighbours(i):
                if measured is not None:
                    acc, jerk, *yaw = measured[j]
                    if j != self.graph.leader and j in self.commanded:  # relayed
                        yaw = [self.commands[j].yaw_acceleration, self.commands[j].yaw_jerk]
                    nbs[j] = NeighbourState(self.seen(j, states), acc, jerk, *yaw)
                else:
                    c = self.commands[j]
                    nbs[j] = NeighbourState(self.seen(j, states), c.r, c.r_dot,
                                            c.yaw_acceleration, c.yaw_jerk)
                if times is not None and self.cyclic and measured is None \
                        and j != self.graph.leader:
                    last, now = self.last[j], nbs[j]
                    moved = NeighbourState(now.state, last.r, last.r_dot,
                                           now.yaw_acceleration, now.yaw_jerk
                                           ).at(times[i] - times[j])
                    nbs[j] = NeighbourState(moved.state, now.acceleration
                                            + (moved.acceleration - last.r), now.jerk,
                                            moved.yaw_acceleration, moved.yaw_jerk)
                elif times is not None:
                    nbs[j] = nbs[j].at(times[i] - times[j])
            own_t = t if times is None else times[i]  # a follower's own sample time
            self.commands[i] = law.command(own_t, states[i], nbs)
            self.commanded.add(i)
        return dict(self.commands)


@settings(max_examples=120, deadline=None)
@given(kind=st.sampled_from(GRAPH_KINDS), n=st.integers(1, 9),
       source=st.sampled_from(("commanded", "measured")), mapping=st.sampled_from(("paper",
                                                                                  "exact")),
       seed=st.integers(0, 2**32 - 1))
@example(kind="cycle", n=8, source="commanded", mapping="paper", seed=4294967294)
def test_fleet_pass_equals_the_per_agent_path(kind: str, n: int, source: str, mapping: str,
                                              seed: int) -> None:
    rng = np.random.default_rng(seed)
    graph = random_graph(kind, max(n, 2) if kind != "centred" else n, rng)
    laws = build_laws(graph, rng)
    reference = ReferencePath(graph, laws)
    fleet = FormationFleet(graph.order(), laws)
    agents = fleet.agents
    assert agents == graph.order()
    hover = rng.uniform(0.2, 0.8, len(agents))
    t = float(rng.uniform(0.0, 100.0))
    for _ in range(3):
        states = random_states(agents, rng)
        measured = None
        derivatives = None
        if source == "measured":
            derivatives = NeighbourDerivatives(rng.normal(size=(len(agents), 3)),
                                               rng.normal(size=(len(agents), 3)),
                                               rng.normal(size=len(agents)),
                                               np.zeros(len(agents)))
            measured = {a: (derivatives.acceleration[k], derivatives.jerk[k],
                            float(derivatives.yaw_acceleration[k]))
                        for k, a in enumerate(agents)}
        random_holds(agents, laws, fleet, rng)
        expected = reference.tick(t, states, measured)
        got = fleet.command(t, fleet_state(agents, states), derivatives)
        targets = attitude_targets(got.r, got.r_dot, got.yaw, got.yaw_rate, hover, mapping)
        # around a cycle the joint solve mixes every follower's r_j' into each one's, so a
        # component carries the rounding of the fleet's largest (seed 4294967294: 2.7e-12
        # on -0.32 m/s^3 beside 979): 1e-13 of that, at least the element-wise 1e-12
        jerk_tol = {"rtol": 1e-12, "atol": max(1e-12, 1e-13 * max(
            float(np.abs(expected[a].r_dot).max()) for a in agents))}
        for k, a in enumerate(agents):
            e = expected[a]
            np.testing.assert_allclose(got.r[k], e.r, **TOL)
            np.testing.assert_allclose(got.r_dot[k], e.r_dot, **jerk_tol)
            np.testing.assert_allclose(got.error[k], e.error, **TOL)
            np.testing.assert_allclose(got.error_rate[k], e.error_rate, **TOL)
            np.testing.assert_allclose(
                [got.yaw[k], got.yaw_rate[k], got.yaw_acceleration[k], got.yaw_jerk[k]],
                [e.yaw, e.yaw_rate, e.yaw_acceleration, e.yaw_jerk], **TOL)
            one = attitude_from_acceleration(e.r, e.r_dot, e.yaw, e.yaw_rate,
                                             float(hover[k]), mapping)
            assert_target_equal(targets.target(k), one)
        t += 0.02


def assert_target_equal(got, expected) -> None:
    """Every field of AttitudeTarget within 1e-12; q up to its sign where w is ~0 (q and -q
    are one attitude and rounding picks the sign)."""
    q, q_ref = np.asarray(got.q), np.asarray(expected.q)
    if float(q @ q_ref) < 0.0:
        assert abs(q_ref[0]) < 1e-12
        q = -q
    np.testing.assert_allclose(q, q_ref, **TOL)
    # the body rates are the Euler rates turned into the body: each component's rounding is
    # that of the largest (measured 4e-11 on -13 rad/s beside 239 rad/s, a 9-vehicle cycle)
    largest = float(np.abs(expected.body_rates).max())
    np.testing.assert_allclose(got.body_rates, expected.body_rates, rtol=1e-12,
                               atol=max(1e-11, 1e-12 * largest))
    np.testing.assert_allclose(
        [got.thrust, got.roll, got.pitch, got.yaw, got.specific_thrust],
        [expected.thrust, expected.roll, expected.pitch, expected.yaw,
         expected.specific_thrust], **TOL)


@settings(max_examples=200, deadline=None)
@given(mapping=st.sampled_from(("paper", "exact")), seed=st.integers(0, 2**32 - 1))
def test_fleet_mapping_equals_the_per_agent_mapping_and_clamps_thrust(mapping: str,
                                                                     seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 40
    r = rng.normal(0.0, 4.0, (n, 3))
    r[: n // 4, 2] = rng.uniform(15.0, 40.0, n // 4)  # beyond full thrust
    r[n // 4: n // 2, 2] = rng.uniform(-9.5, -8.5, n // 4)  # near free fall: thrust ~ 0
    r_dot = rng.normal(0.0, 3.0, (n, 3))
    yaw = rng.uniform(-10.0, 10.0, n)
    yaw_rate = rng.normal(0.0, 1.0, n)
    hover = rng.uniform(0.05, 0.95, n)
    targets = attitude_targets(r, r_dot, yaw, yaw_rate, hover, mapping)
    assert np.all((targets.thrust >= 0.0) & (targets.thrust <= 1.0))
    assert np.any(targets.thrust == 1.0)
    for k in range(n):
        one = attitude_from_acceleration(r[k], r_dot[k], float(yaw[k]), float(yaw_rate[k]),
                                         float(hover[k]), mapping)
        assert_target_equal(targets.target(k), one)


def test_fleet_mapping_refuses_what_the_per_agent_one_refuses() -> None:
    z = np.zeros((2, 3))
    with pytest.raises(ValueError, match="mapping"):
        attitude_targets(z, z, np.zeros(2), np.zeros(2), np.full(2, 0.5), "linear")
    with pytest.raises(ValueError, match="hover_thrust"):
        attitude_targets(z, z, np.zeros(2), np.zeros(2), np.array([0.5, 1.5]))
    fall = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -9.81]])
    with pytest.raises(ValueError, match=r"free fall\) for rows \[1\]"):
        attitude_targets(fall, z, np.zeros(2), np.zeros(2), np.full(2, 0.5), "exact")


def test_levels_are_the_graph_walk_from_the_leader() -> None:
    """Leader-centred: one level of followers; a chain 3 -> 2 -> 1: one level each; a
    follower with neighbours on two levels comes after both."""
    gains = Gains.of(1.0, 1.0)
    centred = FormationGraph.leader_centred(5, {i: [float(i), 0.0, 0.0] for i in range(1, 5)})
    chain = FormationGraph.tree(3, {2: (3, [-1.0, 0.0, 0.0]), 1: (2, [-1.0, 0.0, 0.0])})
    both = FormationGraph(
        [1, 2, 3], 3, {(3, 2): [-1.0, 0.0, 0.0], (3, 1): [-2.0, 0.0, 0.0],
                       (2, 1): [-1.0, 0.0, 0.0]})
    both.validate()
    for graph, levels in ((centred, [[1, 2, 3, 4]]), (chain, [[2], [1]]), (both, [[2], [1]])):
        rng = np.random.default_rng(0)
        laws = build_laws(graph, rng)
        laws[graph.leader] = LeaderTracking(Lemniscate(), gains)
        fleet = FormationFleet(graph.order(), laws)
        assert [fleet.agents[lv.rows] for lv in fleet.levels] == levels


def test_fleet_refuses_an_order_that_does_not_start_with_the_leader() -> None:
    graph = FormationGraph.leader_centred(2, {1: [1.0, 0.0, 0.0]})
    laws = build_laws(graph, np.random.default_rng(0))
    with pytest.raises(ValueError, match="agent 1 comes first"):
        FormationFleet([1, 2], laws)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tau=st.floats(0.0, 0.5))
def test_fleet_derivatives_equal_measured_derivatives(seed: int, tau: float) -> None:
    rng = np.random.default_rng(seed)
    n, dt = 5, 0.02
    per_agent = [MeasuredDerivatives(dt, tau) for _ in range(n)]
    fleet = FleetDerivatives(dt, tau)
    for _ in range(6):
        v, w = rng.normal(size=(n, 3)), rng.normal(size=n)
        got = fleet.update(v, w)
        for k, d in enumerate(per_agent):
            nb = d.update(AgentState(np.zeros(3), v[k], 0.0, float(w[k])))
            np.testing.assert_allclose(got.acceleration[k], nb.acceleration, **TOL)
            np.testing.assert_allclose(got.jerk[k], nb.jerk, **TOL)
            np.testing.assert_allclose(got.yaw_acceleration[k], nb.yaw_acceleration, **TOL)
            assert got.yaw_jerk[k] == nb.yaw_jerk == 0.0


@settings(max_examples=60, deadline=None)
@given(kind=st.sampled_from(GRAPH_KINDS), n=st.integers(2, 9),
       source=st.sampled_from(("commanded", "measured")), seed=st.integers(0, 2**32 - 1))
def test_fleet_pass_moves_neighbours_to_each_followers_sample_time(
        kind: str, n: int, source: str, seed: int) -> None:
    """Samples taken at different times (real time): each edge moves the neighbour's state
    to the follower's sample time, as `NeighbourState.at` does on the per-agent path."""
    rng = np.random.default_rng(seed)
    graph = random_graph(kind, n, rng)
    laws = build_laws(graph, rng)
    reference = ReferencePath(graph, laws)
    fleet = FormationFleet(graph.order(), laws)
    agents = fleet.agents
    t = float(rng.uniform(0.0, 100.0))
    shifted = 0.0
    for _ in range(3):
        states = random_states(agents, rng)
        sample_t = t + rng.uniform(-0.04, 0.0, len(agents))
        times = {a: float(sample_t[k]) for k, a in enumerate(agents)}
        derivatives, measured = None, None
        if source == "measured":
            derivatives = NeighbourDerivatives(rng.normal(size=(len(agents), 3)),
                                               rng.normal(size=(len(agents), 3)),
                                               rng.normal(size=len(agents)),
                                               rng.normal(size=len(agents)))
            measured = {a: (derivatives.acceleration[k], derivatives.jerk[k],
                            float(derivatives.yaw_acceleration[k]),
                            float(derivatives.yaw_jerk[k]))
                        for k, a in enumerate(agents)}
        expected = reference.tick(t, states, measured, times)
        got = fleet.command(t, fleet_state(agents, states), derivatives, sample_t)
        plain = FormationFleet(graph.order(), laws).command(
            t, fleet_state(agents, states), derivatives)
        shifted = max(shifted, float(np.abs(plain.error - got.error).max()))
        for k, a in enumerate(agents):
            np.testing.assert_allclose(got.r[k], expected[a].r, **TOL)
            np.testing.assert_allclose(got.r_dot[k], expected[a].r_dot, **TOL)
            np.testing.assert_allclose(got.error[k], expected[a].error, **TOL)
        t += 0.02
    assert shifted > 1e-6  # the shift really changed the followers' errors


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tau=st.floats(0.0, 0.5))
def test_fleet_derivatives_take_each_rows_spacing_and_skip_repeats(seed: int, tau: float
                                                                   ) -> None:
    """Rows sampled at their own spacing (0: no new sample, the row is left as it was)."""
    rng = np.random.default_rng(seed)
    n = 5
    per_agent = [MeasuredDerivatives(0.02, tau) for _ in range(n)]
    last = [None] * n
    fleet = FleetDerivatives(0.02, tau)
    for step in range(8):
        v, w = rng.normal(size=(n, 3)), rng.normal(size=n)
        dt = rng.choice([0.0, 0.01, 0.02, 0.033], size=n) if step else np.full(n, 0.02)
        got = fleet.update(v, w, dt)
        for k, d in enumerate(per_agent):
            if dt[k] > 0:
                last[k] = d.update(AgentState(np.zeros(3), v[k], 0.0, float(w[k])),
                                   float(dt[k]))
            nb = last[k]
            np.testing.assert_allclose(got.acceleration[k], nb.acceleration, **TOL)
            np.testing.assert_allclose(got.jerk[k], nb.jerk, **TOL)
            np.testing.assert_allclose(got.yaw_acceleration[k], nb.yaw_acceleration, **TOL)


@settings(max_examples=80, deadline=None)
@given(kind=st.sampled_from(GRAPH_KINDS), n=st.integers(1, 9),
       source=st.sampled_from(("commanded", "measured")), shifted=st.booleans(),
       seed=st.integers(0, 2**32 - 1))
def test_the_compiled_fleet_pass_is_its_numpy_form_bit_for_bit(kind: str, n: int, source: str,
                                                               shifted: bool, seed: int) -> None:
    """`gcs.control.compiled`'s kernels in the laws and the paper's mapping against their
    numpy forms over several ticks: every output equal, not just close (the lockstep record
    stays byte for byte)."""
    rng = np.random.default_rng(seed)
    graph = random_graph(kind, max(n, 2) if kind != "centred" else n, rng)
    laws = build_laws(graph, rng)
    fleets = [FormationFleet(graph.order(), laws, compiled=c) for c in (True, False)]
    agents = fleets[0].agents
    hover = rng.uniform(0.05, 0.95, len(agents))
    t = float(rng.uniform(0.0, 100.0))
    for _ in range(4):
        state = fleet_state(agents, random_states(agents, rng))
        state.velocity[0, 1] = -0.0  # signed zeros go through as they are
        derivatives = None if source == "commanded" else NeighbourDerivatives(
            rng.normal(size=(len(agents), 3)), rng.normal(size=(len(agents), 3)),
            rng.normal(size=len(agents)), rng.normal(size=len(agents)))
        times = t + rng.uniform(-0.05, 0.05, len(agents)) if shifted else None
        hold = rng.random(len(agents)) < 0.2
        got = []
        for fleet in fleets:
            fleet.integral.hold[:] = hold
            cmd = fleet.command(t, state, derivatives, times)
            got.append((cmd, attitude_targets(cmd.r, cmd.r_dot, cmd.yaw, cmd.yaw_rate, hover,
                                              compiled=fleet.compiled)))
        (a, ta), (b, tb) = got
        for name in ("r", "r_dot", "yaw", "yaw_rate", "yaw_acceleration", "yaw_jerk", "error",
                     "error_rate"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
        for name in ("q", "body_rates", "thrust", "roll", "pitch", "yaw", "specific_thrust"):
            assert np.array_equal(getattr(ta, name), getattr(tb, name), equal_nan=True), name
        t += 0.02


@settings(max_examples=80, deadline=None)
@given(kind=st.sampled_from(GRAPH_KINDS), n=st.integers(1, 9),
       source=st.sampled_from(("commanded", "measured")), lockstep=st.booleans(),
       seed=st.integers(0, 2**32 - 1))
def test_the_paper_law_runs_in_its_kernels_and_equals_its_numpy_form(
        kind: str, n: int, source: str, lockstep: bool, seed: int) -> None:
    """The PD law (no integral) with every sample at one time, as lockstep flies it: the
    leader's row and every level of followers without a cycle run in one kernel call each
    (`leader_row`, `follower_level`), a cycle's level in numpy, and every output equals the
    numpy form's bit for bit over several ticks."""
    import gcs.control.compiled as kernels

    calls = {"leader_row": 0, "follower_level": 0}
    with pytest.MonkeyPatch.context() as patch:
        for name in calls:
            def counted(*args: object, _name: str = name, _f: object = getattr(kernels, name)
                        ) -> None:
                calls[_name] += 1
                _f(*args)  # type: ignore[operator]
            patch.setattr(kernels, name, counted)
        fleets = _fly_both(kind, n, source, lockstep, seed)
    compiled = fleets[0]
    levels = 0 if compiled.cycles is not None else len(compiled.levels)
    assert calls == {"leader_row": TICKS, "follower_level": TICKS * levels}


TICKS = 4


def _fly_both(kind: str, n: int, source: str, lockstep: bool, seed: int
              ) -> list[FormationFleet]:
    """`TICKS` commands of the compiled and the numpy fleet on the same random states, each
    output and what the rows offer their followers equal bit for bit; the two fleets."""
    rng = np.random.default_rng(seed)
    graph = random_graph(kind, max(n, 2) if kind != "centred" else n, rng)
    laws = build_laws(graph, rng)
    for law in laws.values():  # the paper's PD gains: no integral anywhere
        law.gains = Gains(law.gains.kp, law.gains.kd)
    fleets = [FormationFleet(graph.order(), laws, compiled=c) for c in (True, False)]
    agents = fleets[0].agents
    t = float(rng.uniform(0.0, 100.0))
    for _ in range(TICKS):
        state = fleet_state(agents, random_states(agents, rng))
        derivatives = None if source == "commanded" else NeighbourDerivatives(
            rng.normal(size=(len(agents), 3)), rng.normal(size=(len(agents), 3)),
            rng.normal(size=len(agents)), rng.normal(size=len(agents)))
        times = np.full(len(agents), t) if lockstep else None
        a, b = (fleet.command(t, state, derivatives, times) for fleet in fleets)
        for name in ("r", "r_dot", "yaw", "yaw_rate", "yaw_acceleration", "yaw_jerk", "error",
                     "error_rate"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
        assert np.array_equal(fleets[0]._offered, fleets[1]._offered, equal_nan=True)
        t += 0.02
    return fleets


def test_the_compiled_mapping_keeps_nan_and_the_clamps_as_numpy_does() -> None:
    """Rows beyond full thrust, below zero, NaN and signed zeros: the kernel's outputs equal
    the numpy form's, NaN where it is NaN and zeros of the same sign."""
    r = np.array([[0.0, 0.0, 30.0], [0.3, -0.2, -12.0], [np.nan, 0.0, 0.0], [-0.0, 0.0, -0.0],
                  [1.0, 2.0, np.inf]])
    r_dot = np.array([[0.1, 0.2, 0.3], [0.0, -0.0, 0.0], [0.0, 0.0, 0.0], [-0.0, -0.0, 0.0],
                      [0.0, 0.0, 0.0]])
    yaw, yaw_rate, hover = np.array([0.0, -3.0, 1.0, -0.0, 2.0]), np.zeros(5), np.full(5, 0.5)
    a = attitude_targets(r, r_dot, yaw, yaw_rate, hover)
    b = attitude_targets(r, r_dot, yaw, yaw_rate, hover, compiled=False)
    assert a.thrust[0] == 1.0 and a.thrust[1] == 0.0 and np.isnan(a.q[2]).all()
    for name in ("q", "body_rates", "thrust", "roll", "pitch", "yaw", "specific_thrust"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
        numbers = ~np.isnan(getattr(b, name))  # a NaN's sign means nothing
        assert np.array_equal(np.signbit(getattr(a, name)[numbers]),
                              np.signbit(getattr(b, name)[numbers])), name
