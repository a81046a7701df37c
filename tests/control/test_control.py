"""Control laws (17) and (23) on a pure double integrator xi'' = r (eq. 7), RK4."""

from collections.abc import Callable

import numpy as np
import pytest

from gcs.control.formation import (
    PAPER_C31,
    PAPER_C32,
    FormationGraph,
    paper_formation,
    yaw_rotation,
)
from gcs.control.laws import (
    PAPER_GAINS,
    AgentState,
    Command,
    Differentiator,
    FollowerFormation,
    Gains,
    LeaderTracking,
    MeasuredDerivatives,
    NeighbourState,
)
from gcs.control.trajectory import Lemniscate

State = dict[int, tuple[np.ndarray, np.ndarray]]  # id -> (position, velocity), ENU


def _laws(graph: FormationGraph, gains: Gains) -> tuple[LeaderTracking, dict]:
    leader = LeaderTracking(Lemniscate(), gains)
    followers = {i: FollowerFormation({j: graph.label(j, i) for j in graph.neighbours(i)},
                                      gains) for i in graph.followers}
    return leader, followers


def _commands(graph: FormationGraph, leader: LeaderTracking, followers: dict, t: float,
              x: State) -> dict[int, Command]:
    """Every agent's command in graph order, neighbours in the "commanded" option."""
    cmds: dict[int, Command] = {}
    yaw_of = {}
    for i in graph.order():
        pos, vel = x[i]
        me = AgentState(pos, vel, yaw_of.get(i, 0.0), 0.0)
        if i == graph.leader:
            cmds[i] = leader.command(t, me)
        else:
            nbs = {j: NeighbourState.from_command(AgentState(*x[j]), cmds[j])
                   for j in graph.neighbours(i)}
            cmds[i] = followers[i].command(t, me, nbs)
        yaw_of[i] = cmds[i].yaw
    return cmds


def _simulate(graph: FormationGraph, x0: State, t_end: float, dt: float,
              gains: Gains = PAPER_GAINS,
              every_step: Callable[[float, State, dict[int, Command]], None] | None = None
              ) -> State:
    """RK4 of xi_i'' = r_i for every agent together (the laws couple the agents)."""
    leader, followers = _laws(graph, gains)

    def f(t: float, x: State) -> State:
        cmds = _commands(graph, leader, followers, t, x)
        return {i: (x[i][1], cmds[i].r) for i in x}

    def add(x: State, k: State, h: float) -> State:
        return {i: (x[i][0] + h * k[i][0], x[i][1] + h * k[i][1]) for i in x}

    x, t = x0, 0.0
    for _ in range(round(t_end / dt)):
        if every_step is not None:
            every_step(t, x, _commands(graph, leader, followers, t, x))
        k1 = f(t, x)
        k2 = f(t + dt / 2, add(x, k1, dt / 2))
        k3 = f(t + dt / 2, add(x, k2, dt / 2))
        k4 = f(t + dt, add(x, k3, dt))
        x = {i: (x[i][0] + dt / 6 * (k1[i][0] + 2 * k2[i][0] + 2 * k3[i][0] + k4[i][0]),
                 x[i][1] + dt / 6 * (k1[i][1] + 2 * k2[i][1] + 2 * k3[i][1] + k4[i][1]))
             for i in x}
        t += dt
    return x


def _errors(graph: FormationGraph, t: float, x: State) -> tuple[float, dict[int, float]]:
    """Leader error |xi_n - m| (35) and formation errors |xi_i - xi_n - R(psi_n) c_ni| (36),
    with psi_n the leader's desired (heading) yaw."""
    m = Lemniscate().sample(t)
    leader_error = float(np.linalg.norm(x[graph.leader][0] - m.position))
    c_n = graph.offsets_from_leader()
    formation = {i: float(np.linalg.norm(x[i][0] - x[graph.leader][0]
                                         - yaw_rotation(m.yaw) @ c_n[i]))
                 for i in graph.followers}
    return leader_error, formation


def _nearby_start(graph: FormationGraph) -> State:
    m0 = Lemniscate().sample(0.0)
    c_n = graph.offsets_from_leader()
    rng = np.random.default_rng(7)
    return {i: (m0.position + yaw_rotation(m0.yaw) @ c_n[i] + rng.uniform(-0.5, 0.5, 3),
                rng.uniform(-0.2, 0.2, 3)) for i in graph.vertices}


def test_gains_refuse_non_positive_and_broadcast() -> None:
    g = Gains.of([1.0, 2.0, 3.0], 0.5)
    assert np.array_equal(g.kp, [1, 2, 3]) and np.array_equal(g.kd, [0.5, 0.5, 0.5])
    with pytest.raises(ValueError, match="gain kd on axis y: expected a finite number > 0"):
        Gains.of(1.0, [1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="gain kp on axis x"):
        Gains.of(0.0, 1.0)


def test_paper_setup_converges_on_a_double_integrator() -> None:
    """Section 5 (3 agents, leader 3, c31, c32, lemniscate T = 50 s, kp = kd = 1), RK4 with
    dt = 0.02 s for 60 s: the error dynamics (39) decay like exp(-t/2), so an initial
    metre-scale error is ~1e-13 m after 60 s; the bound 1e-6 m leaves room for integration
    error but fails for any wrong feed-forward (which leaves a standing error)."""
    graph = paper_formation()
    x0 = _nearby_start(graph)
    e0, f0 = _errors(graph, 0.0, x0)
    assert e0 > 0.1 and min(f0.values()) > 0.1
    x = _simulate(graph, x0, 60.0, 0.02)
    leader_error, formation = _errors(graph, 60.0, x)
    assert leader_error < 1e-6
    assert max(formation.values()) < 1e-6, formation


def test_chain_and_two_neighbour_graphs_converge() -> None:
    """A follower following a follower (3 -> 1 -> 2), and a follower with two neighbours
    (2 follows 3 and 1, consistent labels): each converges (30 s, error < 1e-4 m: e^(-15))."""
    chain = FormationGraph.tree(3, {1: (3, PAPER_C31), 2: (1, PAPER_C32 - PAPER_C31)})
    both = FormationGraph([1, 2, 3], 3, {(3, 1): PAPER_C31, (3, 2): PAPER_C32,
                                         (1, 2): PAPER_C32 - PAPER_C31})
    both.validate()
    for graph in (chain, both):
        x = _simulate(graph, _nearby_start(graph), 30.0, 0.02)
        leader_error, formation = _errors(graph, 30.0, x)
        assert leader_error < 1e-4 and max(formation.values()) < 1e-4, formation


@pytest.mark.parametrize("graph", [
    paper_formation(),
    FormationGraph.tree(3, {1: (3, PAPER_C31), 2: (1, PAPER_C32 - PAPER_C31)}),
], ids=["leader-centred", "chain"])
def test_r_dot_matches_the_finite_difference_of_r(graph: FormationGraph) -> None:
    """Along the simulated flight, r_i' of every agent against the central difference of
    r_i over the recorded steps (dt = 0.01 s: error dt^2/6 |r'''| < 1e-5 m/s^3 here),
    while the transients are large (|r'| up to ~1 m/s^3), over the first 10 s."""
    dt = 0.01
    log: list[dict[int, Command]] = []
    _simulate(graph, _nearby_start(graph), 10.0, dt,
              every_step=lambda t, x, cmds: log.append(cmds))
    biggest = 0.0
    for k in range(1, len(log) - 1):
        for i in graph.vertices:
            fd = (log[k + 1][i].r - log[k - 1][i].r) / (2 * dt)
            np.testing.assert_allclose(log[k][i].r_dot, fd, atol=1e-4, err_msg=f"agent {i}")
            biggest = max(biggest, float(np.max(np.abs(fd))))
    assert biggest > 0.1  # the check was not vacuous
    # The yaw chain: follower 2's yaw rate is the leader's heading rate.
    assert log[500][2].yaw_rate == pytest.approx(log[500][3].yaw_rate)


def test_follower_refuses_missing_neighbour() -> None:
    law = FollowerFormation({3: PAPER_C31}, PAPER_GAINS)
    with pytest.raises(ValueError, match=r"missing for agents \[3\]"):
        law.command(0.0, AgentState(np.zeros(3), np.zeros(3)), {})


def test_leader_yaw_is_unwrapped() -> None:
    law = LeaderTracking(Lemniscate(), PAPER_GAINS)
    me = AgentState(np.zeros(3), np.zeros(3), 0.0, 0.0)
    yaws = [law.command(t, me).yaw for t in np.arange(0.0, 100.0, 0.1)]
    assert np.max(np.abs(np.diff(yaws))) < 0.2  # continuous where atan2 wraps


def test_differentiator_tracks_a_ramp_and_filters_a_step() -> None:
    d = Differentiator(dt=0.01, tau=0.05)
    out = [d.update(2.0 * k * 0.01) for k in range(200)]
    assert float(out[-1]) == pytest.approx(2.0, rel=1e-9)
    d = Differentiator(dt=0.01, tau=0.05)
    d.update(0.0)
    first = float(d.update(1.0))
    assert first == pytest.approx(1.0 / 0.06)
    later = [float(d.update(1.0)) for _ in range(5)]  # time constant tau: 0.05 / 0.06 per step
    assert later[0] == pytest.approx(first * 0.05 / 0.06)


def test_measured_derivatives_follow_a_sine() -> None:
    """Velocity sin(t): acceleration cos(t), jerk -sin(t); a tau = 0.02 s filter lags by
    about tau, so the error is ~tau (one-off phase) after the start-up transient."""
    dt, est = 0.001, MeasuredDerivatives(dt=0.001, tau=0.02)
    for k in range(3000):
        t = k * dt
        nb = est.update(AgentState(np.zeros(3), np.array([np.sin(t), 0.0, 0.0]), 0.0,
                                   np.sin(t)))
    t = 2999 * dt
    assert nb.acceleration[0] == pytest.approx(np.cos(t), abs=0.05)
    assert nb.jerk[0] == pytest.approx(-np.sin(t), abs=0.1)
    assert nb.yaw_acceleration == pytest.approx(np.cos(t), abs=0.05)
