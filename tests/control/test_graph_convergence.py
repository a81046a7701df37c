"""Every graph `check` accepts converges, in the station's own sampled loop, at the rate its
eigenvalues promise; the graphs it refuses would not converge.

The loop here is the station's control pass (`FormationFleet`, as flown: level by level, or
all followers solved together when some are on a cycle; the yaw relayed) closed at 50 Hz
around ideal vehicles: xi_i'' = r_i + r_i' tau over each tick (tau from the tick's start),
the yaw its setpoint of the tick before moved on by its derivatives. Theorem 1 gives
e_i'' = -K_D e_i' - K_P e_i on every agent and axis whatever the graph, so each axis's
(e, e') is bounded by kappa e^(sigma t) |(e, e')(0)|, sigma the largest real part of its
block's eigenvalues (`check_stability`) and kappa the condition number of the block's
eigenvectors. The flights on simulated vehicles are in `tests/run/test_graphs_fly.py`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gcs.control.fleet import FleetState, FormationFleet
from gcs.control.formation import FormationError, FormationGraph
from gcs.control.laws import FollowerFormation, Gains, LeaderTracking
from gcs.control.stability import axis_block, check_stability, xi_system
from gcs.control.trajectory import Lemniscate
from tests.helpers.graphs import KINDS, edges_of, graph_of, slots

DT = 0.02
"""s: the station's tick at 50 Hz."""
FLOOR = 2e-4
"""m and m/s: what 50 Hz sampling leaves. Measured on 394 random graphs: up to 0.104 mm;
neighbours read a tick late instead (as before the cycles were solved together) leave 1-9
mm."""


def random_gains(rng: np.random.Generator) -> Gains:
    return Gains(rng.uniform(0.5, 3.0, 3), rng.uniform(0.5, 3.0, 3))


def fly_ideal(graph: FormationGraph, gains: dict[int, Gains], displaced: np.ndarray,
              t_end: float
              ) -> tuple[np.ndarray, list[int], np.ndarray, np.ndarray, np.ndarray]:
    """The station's pass at 50 Hz around ideal vehicles starting on their slots of t = 0,
    displaced by `displaced` (N, 3) m (vertex order), at rest. Returns the times (s), the
    fleet's row order, every tick's e (K, N, 3) m and e' (K, N, 3) m/s by rows, and the
    last positions (N, 3) m by rows."""
    trajectory = Lemniscate(period=40.0)
    laws: dict[int, LeaderTracking | FollowerFormation] = {
        graph.leader: LeaderTracking(trajectory, gains[graph.leader])}
    for i in graph.followers:
        laws[i] = FollowerFormation({j: graph.label(j, i) for j in graph.neighbours(i)},
                                    gains[i])
    fleet = FormationFleet(graph.order(), laws)
    rows = fleet.agents
    m0 = trajectory.sample(0.0)
    c, s = math.cos(m0.yaw), math.sin(m0.yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    offsets = graph.offsets_from_leader()
    index = {v: k for k, v in enumerate(graph.vertices)}
    position = np.array([m0.position + rot @ offsets[a] + displaced[index[a]] for a in rows])
    velocity = np.zeros_like(position)
    yaw, yaw_rate = np.full(len(rows), m0.yaw), np.full(len(rows), m0.yaw_rate)
    steps = round(t_end / DT)
    errors, rates = np.empty((steps, len(rows), 3)), np.empty((steps, len(rows), 3))
    unknown = np.full_like(position, np.nan)
    for k in range(steps):
        out = fleet.command(k * DT, FleetState(position, velocity, yaw, yaw_rate, unknown))
        errors[k], rates[k] = out.error, out.error_rate
        # xi'' = r + r' tau over the tick (the rate feed-forward the vehicles are sent)
        position = position + velocity * DT + out.r * DT**2 / 2.0 + out.r_dot * DT**3 / 6.0
        velocity = velocity + out.r * DT + out.r_dot * DT**2 / 2.0
        yaw = (out.yaw + out.yaw_rate * DT + out.yaw_acceleration * DT**2 / 2.0
               + out.yaw_jerk * DT**3 / 6.0)
        yaw_rate = out.yaw_rate + out.yaw_acceleration * DT + out.yaw_jerk * DT**2 / 2.0
    return np.arange(steps) * DT, rows, errors, rates, position


def promise(kp: float, kd: float) -> tuple[float, float]:
    """(sigma, kappa) of one axis's block N_ij (45): its slowest real part, 1/s, and the
    condition number of its eigenvectors."""
    values, vectors = np.linalg.eig(axis_block(kp, kd))
    return float(np.max(values.real)), float(np.linalg.cond(vectors))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(KINDS), n=st.integers(3, 7), seed=st.integers(0, 2**32 - 1))
@example(kind="chain with R1 -> R2", n=3, seed=0)
@example(kind="two followers on a 2-cycle", n=3, seed=0)
def test_every_accepted_graph_converges_at_its_eigenvalues_rate(kind: str, n: int,
                                                                seed: int) -> None:
    rng = np.random.default_rng(seed)
    slot = slots(n, rng)
    if kind == "chain with R1 -> R2":  # missions/chain.yaml with one more edge
        edges = [(3, 2), (2, 1), (1, 2)]
    elif kind == "two followers on a 2-cycle":  # both follow the leader and each other
        edges = [(3, 1), (3, 2), (1, 2), (2, 1)]
    else:
        edges = edges_of(kind, n, rng)
    graph = graph_of(n, edges, slot)
    gains = {a: random_gains(rng) for a in graph.vertices}
    values = check_stability(graph, gains)  # `formation check`'s analysis: accepted
    assert np.max(values.real) < 0.0
    displaced = rng.uniform(-0.5, 0.5, (n, 3))
    t, rows, e, e_dot, _ = fly_ideal(graph, gains, displaced, t_end=20.0)
    for k, agent in enumerate(rows):
        for axis in range(3):
            sigma, kappa = promise(gains[agent].kp[axis], gains[agent].kd[axis])
            size = np.hypot(e[:, k, axis], e_dot[:, k, axis])
            # kappa e^(sigma t) |x(0)|, 2 % for the sampling, and FLOOR
            bound = 1.02 * kappa * np.exp(sigma * t) * size[0] + FLOOR
            worst = int(np.argmax(size - bound))
            assert size[worst] <= bound[worst], (
                f"{kind} {edges}: agent {agent} axis {'xyz'[axis]} at t = {t[worst]:.2f} s: "
                f"|(e, e')| {size[worst]:.3g} above the promised {bound[worst]:.3g}")


def test_a_pair_not_reached_from_the_leader_is_refused_and_would_drift() -> None:
    """Followers 1 and 2 read only each other (4 reads the leader and 1): `check` refuses
    the graph, and the loop does not pin the pair (the xi-system has a zero eigenvalue):
    e -> 0 says nothing about where the pair is."""
    labels = {(1, 2): np.array([0.0, 1.2, 0.0]), (2, 1): np.array([0.0, -1.2, 0.0]),
              (3, 4): np.array([-1.2, 0.0, 0.0]), (1, 4): np.array([0.0, 1.2, 0.0])}
    graph = FormationGraph([1, 2, 3, 4], 3, labels)
    gains = {a: Gains.of(1.0, 1.0) for a in graph.vertices}
    with pytest.raises(FormationError, match="no directed path from the leader"):
        check_stability(graph, gains)
    values = np.linalg.eigvals(xi_system(graph, gains, normalised=True))
    assert np.max(values.real) > -1e-9  # not asymptotically stable


def test_labels_that_do_not_close_around_a_cycle_are_refused_and_would_not_converge() -> None:
    """The 2-cycle with c_12 = -c_21 but R2's label from the leader 0.3 m off the sum
    around the cycle: no positions satisfy every edge. `check` refuses it; in the loop each
    follower's mean edge error goes to zero, but its edges settle at a compromise, 0.1 m
    and more off their labels."""
    slot = {1: np.array([-1.2, 0.6, 0.0]), 2: np.array([-1.2, -0.6, 0.0]), 3: np.zeros(3)}
    labels = {(3, 1): slot[1], (3, 2): slot[2] + np.array([0.3, 0.0, 0.0]),
              (1, 2): slot[2] - slot[1], (2, 1): slot[1] - slot[2]}
    graph = FormationGraph([1, 2, 3], 3, labels)
    gains = {a: Gains.of(1.0, 1.0) for a in graph.vertices}
    with pytest.raises(FormationError, match="do not sum to zero"):
        check_stability(graph, gains)
    t, rows, _, _, position = fly_ideal(graph, gains, np.zeros((3, 3)), t_end=30.0)
    psi = Lemniscate(period=40.0).sample(t[-1] + DT).yaw  # the leader's yaw then
    c, s = math.cos(psi), math.sin(psi)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    at = {a: position[k] for k, a in enumerate(rows)}
    off = [float(np.linalg.norm(at[i] - at[j] - rot @ label))
           for (j, i), label in graph.labels.items()]
    assert max(off) > 0.1
