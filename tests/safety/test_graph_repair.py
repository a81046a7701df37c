"""The graph flown after a loss: composed labels put every follower where the whole graph put
it (positions built with scipy's Rotation, not gcs.control.formation), and a promoted leader's
shifted
reference has the derivatives its law needs (against central differences)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gcs.control.formation import PAPER_C31, PAPER_C32, FormationGraph, paper_formation
from gcs.control.laws import FollowerFormation, Gains, LeaderTracking
from gcs.control.trajectory import Lemniscate
from gcs.safety.graph_repair import ShiftedTrajectory, repaired_graph, repaired_laws


def places(graph: FormationGraph, leader_at: np.ndarray, psi: float) -> dict[int, np.ndarray]:
    """Where every agent of ``graph`` is when each follows its first neighbour exactly with
    every yaw psi: xi_i = xi_j + R_z(psi) c_ji, walked from the leader (scipy's rotation)."""
    rot = Rotation.from_euler("z", psi)
    out = {graph.leader: leader_at}
    for i in graph.order()[1:]:
        j = graph.neighbours(i)[0]
        out[i] = out[j] + rot.apply(graph.label(j, i))
    return out


CHAIN = FormationGraph.tree(3, {2: (3, [-1.2, 0.6, 0.0]), 1: (2, [-1.2, 0.6, 0.3]),
                                4: (1, [0.0, -0.9, 0.0])})


@pytest.mark.parametrize("psi", [0.0, 0.7, -2.9])
def test_a_lost_middle_agent_composes_its_follower_onto_its_own_neighbour(psi: float) -> None:
    leader_at = np.array([3.0, -1.0, 1.5])
    before = places(CHAIN, leader_at, psi)
    g = repaired_graph(CHAIN, {2})
    assert g.vertices == [1, 3, 4] and g.neighbours(1) == [3]
    assert np.allclose(g.label(3, 1), [-2.4, 1.2, 0.3], atol=1e-12)  # c_32 + c_21
    after = places(g, leader_at, psi)
    for i in (1, 4):
        assert np.linalg.norm(after[i] - before[i]) < 1e-12


def test_two_lost_agents_in_a_row_compose_three_labels() -> None:
    g = repaired_graph(CHAIN, {1, 2})
    assert g.vertices == [3, 4] and g.neighbours(4) == [3]
    assert np.allclose(g.label(3, 4), [-2.4, 0.3, 0.3], atol=1e-12)
    before, after = places(CHAIN, np.zeros(3), 1.1), places(g, np.zeros(3), 1.1)
    assert np.linalg.norm(after[4] - before[4]) < 1e-12


def test_promoted_leader_reroots_the_graph_and_keeps_the_shape() -> None:
    g = repaired_graph(CHAIN, {3}, leader=2)
    assert g.leader == 2 and g.neighbours(2) == [] and g.neighbours(1) == [2]
    leaderless = paper_formation()
    g = repaired_graph(leaderless, {3}, leader=1)
    assert g.vertices == [1, 2] and g.leader == 1
    assert np.allclose(g.label(1, 2), PAPER_C32 - PAPER_C31, atol=1e-12)
    # leader 1 at the shifted reference m + R c_31: agent 2 lands on m + R c_32
    m, psi = np.array([1.0, 2.0, 1.5]), 0.4
    rot = Rotation.from_euler("z", psi)
    after = places(g, m + rot.apply(PAPER_C31), psi)
    assert np.linalg.norm(after[2] - (m + rot.apply(PAPER_C32))) < 1e-12


def test_mutual_edges_and_a_cycle_of_lost_agents() -> None:
    c = np.array([-1.0, 0.0, 0.0])
    g = FormationGraph(
        [1, 2, 3, 4], 1,
        {(1, 2): c, (2, 3): c, (3, 2): -c, (3, 4): c})
    g.validate()
    r = repaired_graph(g, {2, 3})
    assert r.neighbours(4) == [1] and np.allclose(r.label(1, 4), 3 * c)


def test_the_leader_cannot_be_lost_without_a_successor() -> None:
    with pytest.raises(ValueError, match="leader 3"):
        repaired_graph(paper_formation(), {3})


def test_shifted_reference_derivatives_by_central_differences() -> None:
    base = Lemniscate(amplitude_x=3.0, amplitude_y=1.5, altitude=1.5, period=20.0)
    c = np.array([-0.99, 0.99, 0.2])
    shifted = ShiftedTrajectory(base, c)
    h = 1e-4
    for t in (1.0, 4.3, 11.7):
        s, m = shifted.sample(t), base.sample(t)
        expected = m.position + Rotation.from_euler("z", m.yaw).apply(c)
        assert np.linalg.norm(s.position - expected) < 1e-12
        for name, lower in (("velocity", "position"), ("acceleration", "velocity"),
                            ("jerk", "acceleration")):
            diff = (getattr(shifted.sample(t + h), lower) -
                    getattr(shifted.sample(t - h), lower)) / (2 * h)
            assert np.linalg.norm(getattr(s, name) - diff) < 1e-6, (name, t)
        assert s.yaw == m.yaw


def test_repaired_laws_keep_gains_and_shift_the_promoted_leader() -> None:
    graph = paper_formation()
    base = Lemniscate()
    gains = {i: Gains(kp=np.full(3, float(i)), kd=np.full(3, 2.0 * i)) for i in (1, 2, 3)}
    laws = {3: LeaderTracking(base, gains[3]),
            1: FollowerFormation({3: PAPER_C31}, gains[1]),
            2: FollowerFormation({3: PAPER_C32}, gains[2])}
    g = repaired_graph(graph, {3}, leader=2)
    new = repaired_laws(g, graph, laws)
    lead, follower = new[2], new[1]
    assert isinstance(lead, LeaderTracking) and isinstance(follower, FollowerFormation)
    assert lead.gains is gains[2] and follower.gains is gains[1]
    assert np.allclose(follower.labels[2], PAPER_C31 - PAPER_C32, atol=1e-12)
    m = base.sample(3.0)
    want = m.position + Rotation.from_euler("z", m.yaw).apply(PAPER_C32)
    assert np.linalg.norm(lead.trajectory.sample(3.0).position - want) < 1e-12
    assert math.isfinite(lead.trajectory.sample(3.0).jerk[0])
