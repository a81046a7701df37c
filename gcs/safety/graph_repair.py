"""The formation graph flown after vehicles are lost: followers re-attached along the graph,
and a promoted leader's reference.

Every label of a well-defined graph is a difference of the vertices' places relative to the
leader, c_ji = P_i - P_j (`FormationGraph.offsets_from_leader`, the leader-yaw frame of
(11)). A follower i of a lost agent k (label c_ki) is re-attached to k's own neighbours j
(label c_jk), and so on up the graph while those are lost too; its new label is the
composition along the path, c_ji = c_jk + c_ki = P_i - P_j. Both labels are rotated by the
same yaw, R(psi_n) c_jk + R(psi_n) c_ki = R(psi_n) (c_jk + c_ki), so the composed offset puts
i where the whole graph put it (`tests/safety/test_graph_repair.py` checks it numerically).

When the leader n is lost and L is promoted, L tracks the shifted reference
m_L(t) = m(t) + R(psi_m(t)) P_L (`ShiftedTrajectory`, with P_L = c_nL and the reference's
yaw psi_m), so every vehicle's place xi_i = m + R(psi_m) P_i is the one it had: the formation
keeps its shape. L's own edges are dropped (a leader has no neighbours) and followers of n
re-attach to L.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Mapping

import numpy as np

from gcs.control.formation import FormationGraph, offset, offset_jerk
from gcs.control.laws import FollowerFormation, LeaderTracking
from gcs.control.trajectory import FlatOutput, Trajectory

__all__ = ["ShiftedTrajectory", "repaired_graph", "repaired_laws"]


@dataclasses.dataclass(frozen=True)
class ShiftedTrajectory:
    """m(t) + R(psi_m(t)) c: a reference carried by a label c (m, leader-yaw frame) with its
    derivatives ((13)-(16) and their time derivative; snap not shifted: no law uses it)."""

    base: Trajectory
    c: np.ndarray

    def sample(self, t: float) -> FlatOutput:
        m = self.base.sample(t)
        big_c, big_c1, big_c2 = offset(self.c, m.yaw, m.yaw_rate, m.yaw_acceleration)
        big_c3 = offset_jerk(self.c, m.yaw, m.yaw_rate, m.yaw_acceleration, m.yaw_jerk)
        return dataclasses.replace(m, position=m.position + big_c,
                                   velocity=m.velocity + big_c1,
                                   acceleration=m.acceleration + big_c2, jerk=m.jerk + big_c3)


def repaired_graph(graph: FormationGraph, lost: Collection[int], leader: int | None = None
                   ) -> FormationGraph:
    """The graph of the vehicles not in ``lost``, led by ``leader`` (default: the graph's own,
    which must then not be lost); labels composed along the graph (module docstring).

    Raises ValueError when no vehicle is left or the leader is lost."""
    gone = set(lost)
    lead = graph.leader if leader is None else leader
    if lead in gone or lead not in graph.vertices:
        raise ValueError(f"leader {lead} is lost or not a vertex")
    place = graph.offsets_from_leader()

    def survivors_behind(j: int, seen: set[int]) -> set[int]:
        """j if it flies on, else the nearest survivors up the graph from j (the new leader
        for the old leader, which has no neighbours)."""
        if j not in gone:
            return {j}
        if j in seen:
            return set()
        seen.add(j)
        if j == graph.leader:
            return {lead}
        out: set[int] = set()
        for k in graph.neighbours(j):
            out |= survivors_behind(k, seen)
        return out

    labels: dict[tuple[int, int], np.ndarray] = {}
    for i in graph.vertices:
        if i in gone or i == lead:
            continue
        reads: set[int] = set()
        for j in graph.neighbours(i):
            reads |= survivors_behind(j, set())
        reads.discard(i)
        if not reads:  # every path up from i went through lost agents only
            reads = {lead}
        for j in reads:
            labels[(j, i)] = place[i] - place[j]
    repaired = FormationGraph([v for v in graph.vertices if v not in gone], lead, labels)
    repaired.validate()
    return repaired


def repaired_laws(graph: FormationGraph, original: FormationGraph,
                  laws: Mapping[int, LeaderTracking | FollowerFormation]
                  ) -> dict[int, LeaderTracking | FollowerFormation]:
    """Laws (17)/(23) for the repaired ``graph``, each agent with its own gains: the
    followers on their new labels, and a promoted leader on m(t) shifted by its place in the
    ``original`` graph (its label from the original leader)."""
    old_leader = laws[original.leader]
    assert isinstance(old_leader, LeaderTracking)
    trajectory: Trajectory = old_leader.trajectory
    while isinstance(trajectory, ShiftedTrajectory):
        trajectory = trajectory.base
    out: dict[int, LeaderTracking | FollowerFormation] = {}
    for i in graph.vertices:
        if i == graph.leader:
            if i == original.leader:
                out[i] = old_leader
            else:
                c = original.offsets_from_leader()[i]
                out[i] = LeaderTracking(ShiftedTrajectory(trajectory, c), laws[i].gains)
        else:
            labels = {j: graph.labels[(j, i)] for j in graph.neighbours(i)}
            out[i] = FollowerFormation(labels, laws[i].gains)
    return out
