"""Formation graphs (Definition 1), their Laplacian (8)-(10) and the time-varying position
vectors (11)-(16).

Conventions (the paper's): an edge (R_j R_i) exists iff R_j is in N_i, i.e. agent i reads
agent j's state; its label c_ji = R_i - R_j is where i should be relative to j (m), expressed
in the leader's yaw frame (ENU axes rotated by psi_n about z), so that the world-frame offset
is C_ji(t) = R(psi_n) c_ji (11). Vertices are agent ids (the vehicles' MAVLink system ids).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

LABEL_TOLERANCE = 1e-9
"""Tolerance, m, for c_ji = -c_ij and for labels summing to zero around a cycle."""

PAPER_LEADER = 3
"""Agent 3 leads in the paper's simulation (section 5, Fig. 3)."""
PAPER_C31: np.ndarray = np.array([-1.4 * math.sin(math.pi / 4), 1.4 * math.cos(math.pi / 4), 0.0])
"""c_31 of section 5, m: agent 1 behind and to the left of the leader 3."""
PAPER_C32: np.ndarray = np.array([-1.4 * math.sin(math.pi / 4), -1.4 * math.cos(math.pi / 4), 0.0])
"""c_32 of section 5, m: agent 2 behind and to the right of the leader 3."""


class FormationError(ValueError):
    """A formation graph that is not well defined; the message names the vertices or edge."""


def _edge(e: tuple[int, int]) -> str:
    return f"edge ({e[0]} -> {e[1]})"


@dataclass
class FormationGraph:
    """G = {V, E, C} of Definition 1, with a designated leader R_n.

    The constructor only normalises the labels to float arrays; `validate()` checks the
    conditions of a well-defined formation graph (the classmethod builders call it)."""

    vertices: list[int]
    """Agent ids (MAVLink system ids), in the row order of the Laplacian."""
    leader: int
    """The leader's id, R_n: it tracks m(t) and has no neighbours (N_n is empty)."""
    labels: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)
    """(j, i) -> c_ji = R_i - R_j, m, leader-yaw frame; edge (R_j R_i): R_j in N_i."""

    def __post_init__(self) -> None:
        self.vertices = [int(v) for v in self.vertices]
        normalised: dict[tuple[int, int], np.ndarray] = {}
        for (j, i), c in self.labels.items():
            c_arr = np.asarray(c, dtype=float)
            if c_arr.shape != (3,) or not np.all(np.isfinite(c_arr)):
                raise FormationError(f"label of {_edge((j, i))}: expected 3 finite numbers "
                                     f"(m), got {c!r}")
            normalised[(int(j), int(i))] = c_arr
        self.labels = normalised

    @property
    def followers(self) -> list[int]:
        """Every vertex but the leader, in vertex order."""
        return [v for v in self.vertices if v != self.leader]

    def neighbours(self, i: int) -> list[int]:
        """N_i: the agents whose state agent i uses, in vertex order."""
        rank = {v: k for k, v in enumerate(self.vertices)}
        return sorted((j for (j, k) in self.labels if k == i), key=lambda j: rank.get(j, j))

    def label(self, j: int, i: int) -> np.ndarray:
        """c_ji, m (leader-yaw frame)."""
        return self.labels[(j, i)]

    # ----------------------------------------------------------------------------------------
    def validate(self) -> None:
        """Raise FormationError unless G is a well-defined leader-rooted formation graph."""
        vset = set(self.vertices)
        if len(vset) != len(self.vertices):
            dup = sorted({v for v in self.vertices if self.vertices.count(v) > 1})
            raise FormationError(f"vertices: duplicate agent ids {dup}")
        if self.leader not in vset:
            raise FormationError(f"leader {self.leader} is not a vertex {self.vertices}")
        for j, i in self.labels:
            unknown = [v for v in (j, i) if v not in vset]
            if unknown:
                raise FormationError(f"{_edge((j, i))}: unknown vertex {unknown[0]} "
                                     f"(vertices {self.vertices})")
            if i == j:
                raise FormationError(f"{_edge((j, i))}: self loop (agent {i} cannot follow "
                                     "itself)")
        if self.neighbours(self.leader):
            raise FormationError(f"leader {self.leader} has neighbours "
                                 f"{self.neighbours(self.leader)}; N_n must be empty")
        lonely = [i for i in self.followers if not self.neighbours(i)]
        if lonely:
            raise FormationError(f"followers {lonely} have no neighbours")
        for (j, i), c in self.labels.items():
            back = self.labels.get((i, j))
            if back is not None and not np.allclose(c, -back, rtol=0.0, atol=LABEL_TOLERANCE):
                raise FormationError(f"edges ({j} -> {i}) and ({i} -> {j}): c_{j}{i} = "
                                     f"{c.tolist()} is not -c_{i}{j} = {(-back).tolist()}")
        unreached = [v for v in self.vertices if v not in self._undirected_distances()]
        if unreached:
            raise FormationError(f"graph is not connected: vertices {unreached} are not "
                                 f"linked to the leader {self.leader}")
        unreached = [v for v in self.vertices if v not in self._directed_distances()]
        if unreached:
            raise FormationError(f"followers {unreached} have no directed path from the "
                                 f"leader {self.leader}")
        potential = self._potential()
        for (j, i), c in self.labels.items():
            residual = potential[j] + c - potential[i]
            if np.max(np.abs(residual)) > LABEL_TOLERANCE:
                raise FormationError(f"labels around a cycle through {_edge((j, i))} do not "
                                     f"sum to zero (residual {residual.tolist()} m)")

    def _undirected_distances(self) -> dict[int, int]:
        adj: dict[int, set[int]] = {v: set() for v in self.vertices}
        for j, i in self.labels:
            adj[j].add(i)
            adj[i].add(j)
        return _bfs(self.leader, adj)

    def _directed_distances(self) -> dict[int, int]:
        """Hops from the leader along edges j -> i (information flow)."""
        out: dict[int, set[int]] = {v: set() for v in self.vertices}
        for j, i in self.labels:
            out[j].add(i)
        return _bfs(self.leader, out)

    def _potential(self) -> dict[int, np.ndarray]:
        """Desired position of every vertex relative to the leader along a spanning tree
        (BFS over the undirected graph): P_i = P_j + c_ji. Every label is consistent with
        every cycle iff P_i - P_j = c_ji holds on every edge."""
        potential = {self.leader: np.zeros(3)}
        queue = deque([self.leader])
        while queue:
            u = queue.popleft()
            for (j, i), c in self.labels.items():
                if j == u and i not in potential:
                    potential[i] = potential[u] + c
                    queue.append(i)
                elif i == u and j not in potential:
                    potential[j] = potential[u] - c
                    queue.append(j)
        return potential

    def offsets_from_leader(self) -> dict[int, np.ndarray]:
        """c_ni for every vertex i (m, leader-yaw frame): where i should be relative to the
        leader, the sum of the labels along any path (zero for the leader). For a validated
        graph; the formation error (36) of agent i is xi_i - xi_n - R(psi_n) c_ni."""
        return self._potential()

    # ----------------------------------------------------------------------------------------
    def laplacian(self) -> np.ndarray:
        """L(G) = Delta - A_d (8): Delta = diag(card N_i) (9), a_ij = 1 iff j in N_i (10).
        Rows and columns in `vertices` order; the leader's row is zero (N_n is empty)."""
        index = {v: k for k, v in enumerate(self.vertices)}
        lap = np.zeros((len(self.vertices), len(self.vertices)))
        for j, i in self.labels:
            lap[index[i], index[j]] -= 1.0
            lap[index[i], index[i]] += 1.0
        return lap

    def order(self) -> list[int]:
        """Evaluation order: the leader first, then the followers so that every agent comes
        after all its neighbours (Kahn's topological sort, ties broken by directed BFS depth
        then vertex order). Followers on a directed cycle among themselves (mutual edges)
        cannot all come last; they follow in BFS depth order."""
        depth = self._directed_distances()
        rank = {v: (depth.get(v, math.inf), k) for k, v in enumerate(self.vertices)}
        pending = {v: set(self.neighbours(v)) for v in self.vertices}
        done: list[int] = []
        while len(done) < len(self.vertices):
            ready = [v for v in self.vertices if v not in done and not pending[v] - set(done)]
            if not ready:  # a cycle: release its shallowest member
                ready = [v for v in self.vertices if v not in done]
            nxt = min(ready, key=lambda v: (v != self.leader, rank[v]))
            done.append(nxt)
        return done

    def back_edges(self) -> list[tuple[int, int]]:
        """Edges (j, i) whose follower i comes before its neighbour j in `order()`: the
        followers on a cycle, which the station solves together (`gcs.control.cycles`)."""
        rank = {v: k for k, v in enumerate(self.order())}
        return sorted((j, i) for (j, i) in self.labels if rank[j] > rank[i])

    # ----------------------------------------------------------------------------------------
    @classmethod
    def leader_centred(cls, leader: int,
                       offsets: Mapping[int, Sequence[float] | np.ndarray]) -> FormationGraph:
        """Directed leader-centred graph (Fig. 2, Fig. 3): N_i = {leader} for every follower
        i, with offsets[i] = c_ni (m, leader-yaw frame). Vertices in increasing id order."""
        vertices = sorted({leader, *offsets})
        graph = cls(vertices, leader, {(leader, i): np.asarray(c, float)
                                       for i, c in offsets.items()})
        graph.validate()
        return graph

    @classmethod
    def tree(cls, leader: int,
             parents: Mapping[int, tuple[int, Sequence[float] | np.ndarray]]) -> FormationGraph:
        """Leader-rooted tree: follower i follows parents[i] = (j, c_ji) (m, leader-yaw
        frame), e.g. a chain leader -> 1 -> 2. Vertices in increasing id order."""
        vertices = sorted({leader, *parents, *(j for j, _ in parents.values())})
        graph = cls(vertices, leader, {(j, i): np.asarray(c, float)
                                       for i, (j, c) in parents.items()})
        graph.validate()
        return graph


def paper_formation() -> FormationGraph:
    """The graph of the paper's simulation (Fig. 3): leader 3, followers 1 and 2."""
    return FormationGraph.leader_centred(PAPER_LEADER, {1: PAPER_C31, 2: PAPER_C32})


def _bfs(start: int, adjacency: dict[int, set[int]]) -> dict[int, int]:
    dist = {start: 0}
    queue = deque([start])
    while queue:
        u = queue.popleft()
        for w in adjacency.get(u, ()):
            if w not in dist:
                dist[w] = dist[u] + 1
                queue.append(w)
    return dist


# --------------------------------------------------------------------------------------------
# Time-varying position vector (11)-(16)
# --------------------------------------------------------------------------------------------
def yaw_rotation(psi: float) -> np.ndarray:
    """R(psi) of (12): rotation by psi (rad) about the ENU z axis."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _yaw_rotation_derivatives(psi: float) -> tuple[np.ndarray, np.ndarray]:
    """dR/dpsi (the matrix of (15)) and d^2R/dpsi^2 (the second matrix of (16))."""
    c, s = math.cos(psi), math.sin(psi)
    d1 = np.array([[-s, -c, 0.0], [c, -s, 0.0], [0.0, 0.0, 0.0]])
    d2 = np.array([[-c, s, 0.0], [-s, -c, 0.0], [0.0, 0.0, 0.0]])
    return d1, d2


def offset(c: Sequence[float] | np.ndarray, psi: float, psi_dot: float,
           psi_ddot: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """C(t), C'(t), C''(t) of (11), (13)-(16) for a label c (m, leader-yaw frame) and the yaw
    psi (rad, ENU) with its rates (rad/s, rad/s^2); results in ENU, m, m/s, m/s^2:
        C = R(psi) c,  C' = R_psi c psi',  C'' = R_psi c psi'' + R_psipsi c psi'^2."""
    c = np.asarray(c, dtype=float)
    d1, d2 = _yaw_rotation_derivatives(psi)
    return (yaw_rotation(psi) @ c, d1 @ c * psi_dot,
            d1 @ c * psi_ddot + d2 @ c * psi_dot**2)


def offset_jerk(c: Sequence[float] | np.ndarray, psi: float, psi_dot: float,
                psi_ddot: float, psi_dddot: float = 0.0) -> np.ndarray:
    """C'''(t), ENU, m/s^3: the time derivative of (16), for the rate feed-forward,
        C''' = R_psi c psi''' + 3 R_psipsi c psi' psi'' - R_psi c psi'^3
    (d^3 R/dpsi^3 = -dR/dpsi in the horizontal block)."""
    c = np.asarray(c, dtype=float)
    d1, d2 = _yaw_rotation_derivatives(psi)
    return d1 @ c * (psi_dddot - psi_dot**3) + 3.0 * d2 @ c * psi_dot * psi_ddot
