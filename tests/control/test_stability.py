"""Closed-loop matrices of Theorem 1: M (43)-(45) and the xi-system (29)-(31)."""

import numpy as np
import pytest

from gcs.control.formation import PAPER_C31, PAPER_C32, FormationGraph, paper_formation
from gcs.control.laws import PAPER_GAINS, Gains
from gcs.control.stability import (
    check_stability,
    closed_loop_matrix,
    eigenvalues,
    formation_matrix,
    xi_system,
)
from tests.helpers.eigen import _same_multiset

PAPER_ROOT = complex(-0.5, np.sqrt(3.0) / 2.0)  # s^2 + s + 1 = 0


def test_paper_gains_give_the_quoted_roots_3n_times_each() -> None:
    n = 3
    ev = eigenvalues([PAPER_GAINS] * n)
    assert len(ev) == 6 * n
    assert np.sum(np.abs(ev - PAPER_ROOT) < 1e-12) == 3 * n
    assert np.sum(np.abs(ev - PAPER_ROOT.conjugate()) < 1e-12) == 3 * n
    assert PAPER_ROOT.real == pytest.approx(-0.5) and PAPER_ROOT.imag == pytest.approx(0.866,
                                                                                        abs=1e-3)


def test_m_is_block_diagonal_in_the_order_of_42() -> None:
    gains = [Gains.of([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]), Gains.of(7.0, 8.0)]
    m = closed_loop_matrix(gains)
    assert m.shape == (12, 12)
    assert np.array_equal(m[2:4, 2:4], [[0, 1], [-2, -5]])  # N_1y
    assert np.array_equal(m[10:12, 10:12], [[0, 1], [-7, -8]])  # N_2z
    off = m.copy()
    for k in range(0, 12, 2):
        off[k : k + 2, k : k + 2] = 0.0
    assert not off.any()


@pytest.mark.parametrize("graph", [
    paper_formation(),
    FormationGraph.tree(3, {1: (3, PAPER_C31), 2: (1, PAPER_C32 - PAPER_C31),
                            4: (2, [0.0, -1.0, 0.0])}),
], ids=["leader-centred", "chain"])
def test_xi_system_eigenvalues_equal_those_of_m(graph: FormationGraph) -> None:
    # Distinct per agent on every axis: equal gains along a chain make the xi-system
    # defective (Jordan blocks), whose eigenvalues numpy finds only to ~eps^(1/depth).
    gains = {v: Gains.of([1.0 + v, 2.0 + 0.3 * v, 0.5 + 0.2 * v],
                         [0.7 + 0.1 * v, 1.0 + 0.5 * v, 3.0 - 0.4 * v])
             for v in graph.vertices}
    ordered = [gains[v] for v in graph.vertices]
    xi_ev = np.linalg.eigvals(xi_system(graph, gains))
    m_ev = eigenvalues(ordered)
    assert _same_multiset(xi_ev, m_ev, tol=1e-6)
    assert np.allclose(np.sort_complex(check_stability(graph, gains)), np.sort_complex(m_ev))
    # The paper's leader-centred matrix (38) for Fig. 3: L + E_n.
    if graph.vertices == [1, 2, 3] and graph.neighbours(2) == [3]:
        assert np.array_equal(formation_matrix(graph), [[1, 0, -1], [0, 1, -1], [0, 0, 1]])


def test_several_neighbours_sum_versus_mean() -> None:
    """Follower 2 with N_2 = {1, 3}: the paper's unnormalised L (sum of the edge laws) gives
    s^2 + 2 k_d s + 2 k_p for agent 2, the averaged law (Delta^-1 L) gives M's roots."""
    g = FormationGraph([1, 2, 3], 3, {(3, 1): PAPER_C31, (3, 2): PAPER_C32,
                                      (1, 2): PAPER_C32 - PAPER_C31})
    gains = [Gains.of(1.0, 1.0), Gains.of(2.0, 1.5), Gains.of(0.5, 2.5)]  # distinct roots
    ev_sum = np.linalg.eigvals(xi_system(g, gains))
    ev_mean = np.linalg.eigvals(xi_system(g, gains, normalised=True))
    assert _same_multiset(ev_mean, eigenvalues(gains), tol=1e-6)
    summed = [gains[0], Gains.of(4.0, 3.0), gains[2]]
    assert _same_multiset(ev_sum, eigenvalues(summed), tol=1e-6)


def test_non_positive_gains_are_refused_with_agent_and_axis() -> None:
    graph = paper_formation()
    bad = [PAPER_GAINS, (1.0, [1.0, 1.0, -0.5]), PAPER_GAINS]
    with pytest.raises(ValueError, match=r"agent 2: gain kd on axis z is -0.5; Theorem 1"):
        check_stability(graph, bad)
    with pytest.raises(ValueError, match=r"agent 3: gain kp on axis x is 0.0"):
        check_stability(graph, {1: PAPER_GAINS, 2: PAPER_GAINS, 3: (0.0, 1.0)})
    # The matrices themselves can be built for analysis: a negative kd is unstable.
    assert np.max(eigenvalues(bad).real) > 0
    with pytest.raises(ValueError, match="expected 3 entries"):
        check_stability(graph, [PAPER_GAINS])
    with pytest.raises(ValueError, match=r"gains missing for agents \[3\]"):
        check_stability(graph, {1: PAPER_GAINS, 2: PAPER_GAINS})
