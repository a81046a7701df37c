"""Closed-loop analysis of Theorem 1: the xi-system (29)-(31) and the error system (39)-(45).

With xi_i'' = r_i (7), the laws (17) and (23) make every agent's error obey
e_i'' = -K_iD e_i' - K_iP e_i (39)-(41), whatever the graph: in the coordinates (42) the
closed loop is L' = M L with M block diagonal in 2x2 blocks N_ij = [[0, 1], [-k_ipj, -k_idj]]
(44)-(45), one per agent i and axis j. Each block has s^2 + k_d s + k_p = 0, stable iff
k_p, k_d > 0; with k_p = k_d = 1 (section 5) the roots are -1/2 +- j sqrt(3)/2.

The integral term (`gcs.control.integral`, an extension of the paper) adds, on every agent and axis
with k_i > 0, the state z = integral of e dt after that axis's (e, e') in (42), and the block
grows to 3x3 on (e, e', z): [[0, 1, 0], [-k_p, -k_d, -k_i], [1, 0, 0]], with
s^3 + k_d s^2 + k_p s + k_i = 0, stable iff k_p, k_d, k_i > 0 and k_i < k_p k_d
(Routh-Hurwitz). Axes with k_i = 0 keep the paper's 2x2 block; all k_i = 0 is M exactly.

For several neighbours the per-edge laws are averaged (gcs.control.laws.FollowerFormation), so
the error of agent i is the mean of its edge errors, e = P xi - C~ (37) with
P = (Delta^-1 L(G) + E_n) (x) I_3 (E_n: 1 at the leader). For a leader-centred graph or a
tree Delta = I on the followers and this is the paper's P (38).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from gcs.control.formation import FormationGraph
from gcs.control.laws import AXES, Gains

GainsLike = Gains | tuple[ArrayLike, ArrayLike] | tuple[ArrayLike, ArrayLike, ArrayLike]
"""Gains, or a raw (kp, kd) pair or (kp, kd, ki) triple (scalars or 3-sequences) that may be
non-positive, so that unstable choices can be analysed and reported instead of refused on
construction."""


def _raw(gains: GainsLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kp, kd, ki) as (3,) arrays, without the checks of Gains (ki 0 when not given)."""
    if isinstance(gains, Gains):
        values: tuple[ArrayLike, ...] = (gains.kp, gains.kd, gains.ki)
    else:
        values = (*gains, 0.0) if len(gains) == 2 else tuple(gains)
    kp, kd, ki = (np.broadcast_to(np.asarray(v, dtype=float), (3,)) for v in values)
    return kp, kd, ki


def axis_block(kp: float, kd: float, ki: float = 0.0) -> np.ndarray:
    """One agent's axis of M: N_ij (45) on (e, e') when ki = 0, else the 3x3 block on
    (e, e', z) with the integral state z' = e (module docstring)."""
    if ki == 0.0:
        return np.array([[0.0, 1.0], [-kp, -kd]])
    return np.array([[0.0, 1.0, 0.0], [-kp, -kd, -ki], [1.0, 0.0, 0.0]])


def _blocks(gains: Sequence[GainsLike]) -> list[np.ndarray]:
    """Every agent's x, y, z blocks, in the order of (42)."""
    out: list[np.ndarray] = []
    for g in gains:
        kp, kd, ki = _raw(g)
        out.extend(axis_block(kp[j], kd[j], ki[j]) for j in range(3))
    return out


def _ordered(graph: FormationGraph,
             gains: Sequence[GainsLike] | Mapping[int, GainsLike]) -> list[GainsLike]:
    """Per-agent gains in `graph.vertices` order, from a sequence in that order or a map."""
    if isinstance(gains, Mapping):
        missing = [v for v in graph.vertices if v not in gains]
        if missing:
            raise ValueError(f"gains missing for agents {missing}")
        return [gains[v] for v in graph.vertices]
    if len(gains) != len(graph.vertices):
        raise ValueError(f"gains: expected {len(graph.vertices)} entries (one per agent, in "
                         f"vertex order {graph.vertices}), got {len(gains)}")
    return list(gains)


def closed_loop_matrix(gains: Sequence[GainsLike]) -> np.ndarray:
    """M of (43)-(45) for the agents' gains in order i = 1..n; state ordering (42):
    [e_1x, e_1x', e_1y, e_1y', e_1z, e_1z', ..., e_nz, e_nz'], 6n x 6n. An axis with an
    integral term (ki > 0) has its z right after its e, e' (one more state each)."""
    blocks = _blocks(gains)
    size = sum(len(b) for b in blocks)
    m = np.zeros((size, size))
    k = 0
    for b in blocks:
        m[k : k + len(b), k : k + len(b)] = b  # N_ij (45), or its 3x3 extension
        k += len(b)
    return m


def eigenvalues(gains: Sequence[GainsLike]) -> np.ndarray:
    """Eigenvalues of M (43), 6n of them (one more per axis with an integral), 1/s."""
    return np.linalg.eigvals(closed_loop_matrix(gains))


def formation_matrix(graph: FormationGraph, normalised: bool = False) -> np.ndarray:
    """L(G) + E_n (n x n, vertex order), the matrix of (30), (31) and (38) before (x) I_3.
    normalised: rows of followers divided by card N_i, matching the averaged law."""
    lap = graph.laplacian()
    if normalised:
        degree = np.diag(lap).copy()
        degree[degree == 0.0] = 1.0  # the leader's row is zero anyway
        lap = lap / degree[:, None]
    lap[graph.vertices.index(graph.leader), graph.vertices.index(graph.leader)] += 1.0
    return lap


def xi_system(graph: FormationGraph, gains: Sequence[GainsLike] | Mapping[int, GainsLike],
              normalised: bool = False) -> np.ndarray:
    """The homogeneous part of (29), xi'' = A xi' + B xi, as a first-order system on
    [xi; xi'] (xi = [xi_1; ...; xi_n], 3 per agent, vertex order): [[0, I], [B, A]] with
    A = -K_D ((L + E_n) (x) I_3) (30), B = -K_P ((L + E_n) (x) I_3) (31), K = diag over
    agents (32)-(33). The neighbours' accelerations in C (34) are taken as known inputs,
    as the paper does. normalised: use Delta^-1 L (the averaged law for several
    neighbours) instead of L; the two agree for leader-centred graphs and trees.

    With integral terms, the states z of the axes with ki > 0 follow: z' = S e, homogeneous
    part S P xi (S selects those axes), and xi'' gains -S^T K_I z: the system is on
    [xi; xi'; z]."""
    per_agent = [_raw(g) for g in _ordered(graph, gains)]
    k_p = np.diag(np.concatenate([kp for kp, _, _ in per_agent]))
    k_d = np.diag(np.concatenate([kd for _, kd, _ in per_agent]))
    k_i = np.concatenate([ki for _, _, ki in per_agent])
    p = np.kron(formation_matrix(graph, normalised), np.eye(3))  # (38)
    size = 3 * len(graph.vertices)
    sel = np.eye(size)[k_i != 0.0]  # S: one row per integrated axis
    nz = len(sel)
    return np.block([
        [np.zeros((size, size)), np.eye(size), np.zeros((size, nz))],
        [-k_p @ p, -k_d @ p, -sel.T * k_i[k_i != 0.0]],
        [sel @ p, np.zeros((nz, size)), np.zeros((nz, nz))],
    ])


def check_stability(graph: FormationGraph,
                    gains: Sequence[GainsLike] | Mapping[int, GainsLike]) -> np.ndarray:
    """Check Theorem 1's conditions for this graph and these gains; return the eigenvalues
    of M (43) (1/s; 6n, one more per axis with an integral term). Raises ValueError naming
    the agent and axis of a gain <= 0 (ki < 0) or of an unstable block (for an integral
    term: ki at or above kp kd), and FormationError (a ValueError) for an ill-defined
    graph."""
    graph.validate()
    ordered = _ordered(graph, gains)
    for agent, g in zip(graph.vertices, ordered, strict=True):
        kp, kd, ki = _raw(g)
        for name, k in (("kp", kp), ("kd", kd)):
            for axis, value in zip(AXES, k, strict=True):
                if not value > 0.0:
                    raise ValueError(f"agent {agent}: gain {name} on axis {axis} is {value}; "
                                     "Theorem 1 needs every kp, kd > 0")
        for axis, value in zip(AXES, ki, strict=True):
            if not value >= 0.0:
                raise ValueError(f"agent {agent}: gain ki on axis {axis} is {value}; an "
                                 "integral gain must be >= 0")
    blocks = iter(_blocks(ordered))
    for agent, g in zip(graph.vertices, ordered, strict=True):
        kp, kd, ki = _raw(g)
        for j, axis in enumerate(AXES):
            block = np.linalg.eigvals(next(blocks))
            if np.max(block.real) >= 0.0:
                why = ""
                if ki[j] > 0.0:
                    why = (f" (with the integral term ki {ki[j]:g} must be below kp kd = "
                           f"{kp[j] * kd[j]:g})")
                roots = ", ".join(f"{z.real:+.3f}{z.imag:+.3f}j" for z in block)
                raise ValueError(f"agent {agent}, axis {axis}: closed-loop eigenvalues "
                                 f"{roots} are not in the open left half-plane{why}")
    m = closed_loop_matrix(ordered)
    # e -> 0 pins xi only if P (37) is invertible (every follower reached from the leader).
    p = formation_matrix(graph, normalised=True)
    if abs(np.linalg.det(p)) < 1e-12:
        raise ValueError("formation matrix L(G) + E_n is singular: the formation errors do "
                         "not determine the positions")
    return np.linalg.eigvals(m)
