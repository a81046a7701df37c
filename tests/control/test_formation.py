"""Formation graphs: Laplacian by hand, every validation failure, offsets against differences."""

import math

import numpy as np
import pytest

from gcs.control.formation import (
    PAPER_C31,
    PAPER_C32,
    FormationError,
    FormationGraph,
    offset,
    offset_jerk,
    paper_formation,
    yaw_rotation,
)


def test_paper_constants() -> None:
    r = 1.4 / math.sqrt(2.0)
    assert np.allclose(PAPER_C31, [-r, r, 0.0])
    assert np.allclose(PAPER_C32, [-r, -r, 0.0])


def test_laplacian_of_fig3_by_hand() -> None:
    g = paper_formation()
    assert g.vertices == [1, 2, 3] and g.leader == 3
    # N_1 = N_2 = {R_3}, N_3 empty: Delta = diag(1, 1, 0); a_13 = a_23 = 1.
    expected = np.array([[1.0, 0.0, -1.0], [0.0, 1.0, -1.0], [0.0, 0.0, 0.0]])
    assert np.array_equal(g.laplacian(), expected)
    assert g.neighbours(1) == [3] and g.neighbours(3) == []
    assert g.order()[0] == 3 and sorted(g.order()) == [1, 2, 3]


def test_chain_and_order() -> None:
    c = np.array([-1.0, 0.0, 0.0])
    g = FormationGraph.tree(1, {3: (2, c), 2: (1, c), 4: (1, [0.0, 1.0, 0.0])})
    assert g.order() == [1, 2, 4, 3]
    assert np.allclose(g.offsets_from_leader()[3], [-2.0, 0.0, 0.0])
    lap = g.laplacian()
    assert np.array_equal(lap, [[0, 0, 0, 0], [-1, 1, 0, 0], [0, -1, 1, 0], [-1, 0, 0, 1]])


def test_several_neighbours_with_consistent_cycle_is_valid() -> None:
    # 3 leads; 1 and 2 follow 3; 2 also follows 1: c_32 = c_31 + c_12 closes the cycle.
    c12 = PAPER_C32 - PAPER_C31
    g = FormationGraph([1, 2, 3], 3, {(3, 1): PAPER_C31, (3, 2): PAPER_C32, (1, 2): c12})
    g.validate()
    assert g.order() == [3, 1, 2]
    assert np.array_equal(g.laplacian(), [[1, 0, -1], [-1, 2, -1], [0, 0, 0]])
    # Mutual edges between followers with opposite labels are fine too.
    g2 = FormationGraph([1, 2, 3], 3, {(3, 1): PAPER_C31, (3, 2): PAPER_C32, (1, 2): c12,
                                       (2, 1): -c12})
    g2.validate()
    assert sorted(g2.order()) == [1, 2, 3] and g2.order()[0] == 3


C = [1.0, 0.0, 0.0]
FAILURES = [
    (FormationGraph([1, 2, 2], 1, {(1, 2): C}), r"duplicate agent ids \[2\]"),
    (FormationGraph([1, 2], 5, {(1, 2): C}), "leader 5 is not a vertex"),
    (FormationGraph([1, 2], 1, {(1, 7): C}), r"edge \(1 -> 7\): unknown vertex 7"),
    (FormationGraph([1, 2], 1, {(1, 2): C, (2, 2): C}), r"edge \(2 -> 2\): self loop"),
    (FormationGraph([1, 2], 1, {(1, 2): C, (2, 1): [-1.0, 0, 0]}),
     r"leader 1 has neighbours \[2\]; N_n must be empty"),
    (FormationGraph([1, 2, 3], 1, {(1, 2): C}), r"followers \[3\] have no neighbours"),
    (FormationGraph([1, 2, 3], 1, {(1, 2): C, (1, 3): C, (2, 3): C, (3, 2): C}),
     r"edges \(2 -> 3\) and \(3 -> 2\): c_23 = \[1.0, 0.0, 0.0\] is not -c_32"),
    (FormationGraph([1, 2, 3, 4], 1, {(1, 2): C, (4, 3): C, (3, 4): [-1.0, 0, 0]}),
     r"not connected: vertices \[3, 4\] are not linked to the leader 1"),
    (FormationGraph([1, 2, 3, 4], 1, {(1, 2): C, (3, 2): [0.0, 1, 0], (3, 4): C,
                                      (4, 3): [-1.0, 0, 0]}),
     r"followers \[3, 4\] have no directed path from the leader 1"),
    (FormationGraph([1, 2, 3], 1, {(1, 2): C, (1, 3): [2.0, 0, 0], (2, 3): [0.0, 1, 0]}),
     r"labels around a cycle through edge \(2 -> 3\) do not sum to zero"),
]


@pytest.mark.parametrize(("graph", "message"), FAILURES)
def test_each_validation_failure_names_the_problem(graph: FormationGraph, message: str) -> None:
    with pytest.raises(FormationError, match=message):
        graph.validate()


def test_bad_label_shape_is_refused() -> None:
    with pytest.raises(FormationError, match=r"label of edge \(1 -> 2\): expected 3 finite"):
        FormationGraph([1, 2], 1, {(1, 2): [1.0, 2.0]})
    FormationGraph.leader_centred(1, {}).validate()  # a leader alone is a valid formation
    with pytest.raises(FormationError, match=r"followers \[4\] have no neighbours"):
        FormationGraph.tree(1, {2: (1, C), 3: (4, C)})


def test_offset_is_r_psi_c() -> None:
    psi = 0.7
    c_, _, _ = offset(PAPER_C31, psi, 0.0, 0.0)
    assert np.allclose(c_, yaw_rotation(psi) @ PAPER_C31)
    # Leader facing north (psi = pi/2): "behind" (-x in its frame) is south (-y in ENU).
    c_, _, _ = offset([-1.0, 0.0, 0.0], math.pi / 2, 0.0, 0.0)
    assert np.allclose(c_, [0.0, -1.0, 0.0])


def test_offset_derivatives_match_central_differences() -> None:
    """psi(t) a smooth test signal with known derivatives; C', C'', C''' against central
    differences (h = 1e-4 s: truncation ~ h^2 |C^(4)| ~ 1e-8, tolerance 1e-6)."""
    c = np.array([-1.2, 0.8, 0.3])

    def psi(t: float) -> tuple[float, float, float, float]:
        return (0.3 + 0.9 * math.sin(1.3 * t), 0.9 * 1.3 * math.cos(1.3 * t),
                -0.9 * 1.3**2 * math.sin(1.3 * t), -0.9 * 1.3**3 * math.cos(1.3 * t))

    def at(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        p = psi(t)
        return (*offset(c, p[0], p[1], p[2]), offset_jerk(c, *p))

    h = 1e-4
    for t in np.linspace(0.0, 6.0, 41):
        now, plus, minus = at(t), at(t + h), at(t - h)
        for k in range(3):
            fd = (plus[k] - minus[k]) / (2 * h)
            np.testing.assert_allclose(now[k + 1], fd, atol=1e-6, err_msg=f"order {k + 1}")
        assert np.allclose(now[0][2], c[2])  # the vertical part does not rotate


def test_back_edges_are_the_followers_on_a_cycle() -> None:
    """missions/chain.yaml plus R1 -> R2: R2 is evaluated first and reads R1, after it; a
    tree and a leader-centred graph have none."""
    chain = {(3, 2): [-1.2, 0.6, 0.0], (2, 1): [-1.2, 0.6, 0.0]}
    cycle = FormationGraph([1, 2, 3], 3, {**chain, (1, 2): [1.2, -0.6, 0.0]})
    cycle.validate()
    assert cycle.order() == [3, 2, 1]
    assert cycle.back_edges() == [(1, 2)]
    assert FormationGraph.tree(3, {2: (3, chain[(3, 2)]), 1: (2, chain[(2, 1)])}
                               ).back_edges() == []
    assert FormationGraph.leader_centred(3, {1: [-1.0, 1.0, 0.0], 2: [-1.0, -1.0, 0.0]}
                                         ).back_edges() == []
