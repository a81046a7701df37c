"""Random formation graphs for flights and models: slots on a grid behind the leader, and
edges of a given kind (a tree, several neighbours, 2-cycles between followers, a ring)."""

from __future__ import annotations

import math

import numpy as np

from gcs.control.formation import FormationGraph

SPACING = 1.2
"""m: the slots' grid, behind the leader in its yaw frame."""
KINDS = ("tree", "several", "mutual", "ring")


def slots(n: int, rng: np.random.Generator) -> dict[int, np.ndarray]:
    """Agent n leads at the origin of its frame; agents 1..n-1 on distinct grid points
    behind it (m, leader-yaw frame)."""
    grid = [(-SPACING * k, SPACING * lat) for k in range(1, 4) for lat in range(-2, 3)]
    picks = rng.choice(len(grid), size=n - 1, replace=False)
    out = {n: np.zeros(3)}
    for agent, p in zip(range(1, n), picks, strict=True):
        out[agent] = np.array([grid[p][0], grid[p][1], 0.0])
    return out


def edges_of(kind: str, n: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """Edges (j, i), i follows j, of a graph on agents 1..n led by n: a tree, several
    neighbours each, several with mutual edges between followers (2-cycles), or a directed
    ring through every follower that one of them closes from the leader."""
    order = [n, *(int(v) for v in rng.permutation(np.arange(1, n)))]
    edges: set[tuple[int, int]] = set()
    for k, i in enumerate(order[1:], start=1):
        if kind == "tree":
            parents = [order[int(rng.integers(0, k))]]
        elif kind == "ring":
            parents = [order[k - 1]]
        else:
            size = int(rng.integers(1, min(k, 3) + 1))
            parents = [order[int(p)] for p in rng.choice(k, size=size, replace=False)]
        edges |= {(j, i) for j in parents}
    if kind == "mutual":
        between = sorted((j, i) for (j, i) in edges if j != n)
        edges |= {(i, j) for (j, i) in between[: max(1, len(between) // 2)]}
    if kind == "ring" and n >= 3:
        edges.add((order[-1], order[1]))
    return sorted(edges)


def graph_of(n: int, edges: list[tuple[int, int]], slot: dict[int, np.ndarray]
             ) -> FormationGraph:
    return FormationGraph(list(range(1, n + 1)), n,
                          {(j, i): slot[i] - slot[j] for j, i in edges})




def mission(graph: FormationGraph, slot: dict[int, np.ndarray], duration: float) -> dict:
    """A lockstep mission of this graph on the paper's lemniscate (period 60 s, starting at
    (3, 0) heading north), every vehicle on the ground below its slot."""
    psi0 = math.pi / 2.0
    c, s = math.cos(psi0), math.sin(psi0)
    vehicles = []
    for v in graph.vertices:
        x, y = slot[v][0], slot[v][1]
        vehicles.append({"id": v, "start": {"x": round(float(3.0 + c * x - s * y), 9),
                                            "y": round(float(s * x + c * y), 9), "yaw_deg": 90.0}})
    return {
        "name": "graph", "vehicles": vehicles, "leader": graph.leader,
        "formation": {"edges": [{"from": j, "to": i, "offset": [float(v) for v in c_ji]}
                                for (j, i), c_ji in sorted(graph.labels.items())]},
        "trajectory": {"kind": "lemniscate", "amplitude_x": 3.0, "amplitude_y": 1.5,
                       "altitude": 1.5, "period": 60.0},
        "rate_hz": 50, "duration": duration, "clock": {"mode": "lockstep"},
    }
