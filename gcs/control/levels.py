"""The levels of the fleet pass's walk of the graph (`gcs.control.fleet.FormationFleet`): which
rows each level holds, its edges (R_j R_i) grouped by follower, their labels and gains, and the
means over each follower's edges.

Level 0 is the leader; row k >= 1 is one level deeper than its deepest earlier neighbour, and
never shallower than row k - 1, so that each level is a run of the order whose rows read only
rows of earlier levels (a follower that reads a later row: the caller builds one level of all
followers, solved together).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gcs.control.laws import FollowerFormation

__all__ = ["Level", "level_of", "walk_levels"]


@dataclass(frozen=True)
class Level:
    """One level of the walk: rows start..stop of the order and their edges (R_j R_i),
    grouped by follower in the law's neighbour order."""

    rows: slice
    owner: np.ndarray
    """(E,) row of the follower i of each edge, relative to rows.start."""
    neighbour: np.ndarray
    """(E,) row of the neighbour j of each edge."""
    label: np.ndarray
    """(E, 3) c_ji, m, leader-yaw frame."""
    kp_edge: np.ndarray
    kd_edge: np.ndarray
    """(E, 3) the follower's gains on its edges."""
    kp: np.ndarray
    kd: np.ndarray
    """(n, 3) the followers' gains."""
    first: np.ndarray
    """(n,) the first edge of each follower."""
    count: np.ndarray
    """(n, 1) card N_i; `count_edge` (E, 1) the same on each edge."""
    count_edge: np.ndarray
    single: bool
    """Every follower of the level has one neighbour (the means are the values)."""
    later: tuple[tuple[np.ndarray, np.ndarray], ...]
    """For each follower's s-th edge, s = 1, 2, ...: the followers that have one and its
    edge rows (`_sum`'s order)."""

    def share(self, per_edge: np.ndarray) -> np.ndarray:
        """(E, 3) -> (n, 3): the sum over each follower's edges of the values divided by
        card N_i (with one edge each, the values: x / 1 is x)."""
        return per_edge if self.single else self._sum(per_edge / self.count_edge)

    def average(self, per_edge: np.ndarray) -> np.ndarray:
        """(E,) -> (n,): the sum over each follower's edges over card N_i."""
        return per_edge if self.single else self._sum(per_edge) / self.count[:, 0]

    def _sum(self, per_edge: np.ndarray) -> np.ndarray:
        """The sum over each follower's edges, from its first edge on, one edge at a time
        (((x_1 + x_2) + x_3) ...: the order the kernel takes; np.add.reduceat's own order
        is numpy's to choose, and it takes x_1 + (x_2 + x_3))."""
        out = per_edge[self.first]
        for followers, edges in self.later:
            out[followers] += per_edge[edges]
        return out


def _later_edges(first: list[int], count: list[int]) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """`Level.later` of followers whose edges start at ``first`` and number ``count``."""
    out = []
    for s in range(1, max(count, default=1)):
        followers = np.array([f for f, c in enumerate(count) if c > s], dtype=int)
        out.append((followers, np.asarray(first)[followers] + s))
    return tuple(out)



def walk_levels(row: Mapping[int, int], laws: list[FollowerFormation]) -> list[Level]:
    """The levels of rows 1.. (``laws``: row k's at k - 1; ``row``: agent -> row), in order
    (module docstring)."""
    depth = [0]
    for k, law in enumerate(laws, start=1):
        earlier = [depth[row[j]] for j in law.labels if row[j] < k]
        depth.append(max(depth[-1], 1 + max(earlier, default=0)))
    levels, start, n = [], 1, len(laws) + 1
    for k in range(2, n + 1):
        if k == n or depth[k] != depth[start]:
            levels.append(level_of(row, start, k, laws[start - 1:k - 1]))
            start = k
    return levels


def level_of(row: Mapping[int, int], start: int, stop: int,
             laws: list[FollowerFormation]) -> Level:
    """Rows start..stop as one level, ``laws`` theirs in order."""
    owner: list[int] = []  # per edge: the follower's index in the level
    neighbour: list[int] = []  # per edge: j's row
    label: list[np.ndarray] = []  # per edge: c_ji, m
    first: list[int] = []  # per follower: its first edge
    count: list[int] = []  # per follower: card N_i
    kp_e: list[np.ndarray] = []
    kd_e: list[np.ndarray] = []
    for i, law in enumerate(laws):
        first.append(len(owner))
        count.append(len(law.labels))
        for j, c in law.labels.items():
            owner.append(i)
            neighbour.append(row[j])
            label.append(c)
            kp_e.append(law.gains.kp)
            kd_e.append(law.gains.kd)
    counts = np.asarray(count, dtype=float)[:, None]
    return Level(rows=slice(start, stop), owner=np.asarray(owner),
                 neighbour=np.asarray(neighbour), label=np.asarray(label, dtype=float),
                 kp_edge=np.asarray(kp_e), kd_edge=np.asarray(kd_e),
                 kp=np.asarray([law.gains.kp for law in laws]),
                 kd=np.asarray([law.gains.kd for law in laws]),
                 first=np.asarray(first), count=counts, count_edge=counts[owner],
                 single=bool(np.all(counts == 1.0)), later=_later_edges(first, count))
