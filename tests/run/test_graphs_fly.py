"""Graphs `formation check` accepts fly as it says: simulated vehicles, lockstep over UDP,
random graphs (trees, several neighbours, 2-cycles between followers, rings) and the two
cycles that once flew apart, each followers' error down to the flight's floor.

What the sampled loop promises exactly is in `tests/control/test_graph_convergence.py`; on
vehicles the attitude loop lags r_i, so the errors settle at a floor of millimetres (the
shipped chain: 4.4 mm) instead of following e^(sigma t) to zero.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import Phase, example, given, settings
from hypothesis import strategies as st

from tests.helpers.flight import fly, formation
from tests.helpers.graphs import KINDS, edges_of, graph_of, mission, slots

DURATION = 20.0
"""s of flight: climb, settle, and the last 5 s at the floor."""
FLOOR_MM = 25.0
"""mm: the most any agent may be off in the last 5 s. Measured on 6 random graphs of 4-5
vehicles: 0.3-14.3 mm."""
NAMED = {
    # missions/chain.yaml with one more edge, R1 -> R2: R2 follows R3 and R1
    "chain with R1 -> R2": [(3, 2), (2, 1), (1, 2)],
    # two followers that follow the leader and each other
    "two followers on a 2-cycle": [(3, 1), (3, 2), (1, 2), (2, 1)],
}


@settings(max_examples=1, deadline=None, phases=[Phase.explicit, Phase.generate])
@given(kind=st.sampled_from(KINDS), n=st.integers(3, 5), seed=st.integers(0, 2**32 - 1))
@example(kind="chain with R1 -> R2", n=3, seed=0)
@example(kind="two followers on a 2-cycle", n=3, seed=0)
def test_accepted_graphs_fly_to_their_floor(tmp_path_factory: pytest.TempPathFactory,
                                            kind: str, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    slot = slots(n, rng)
    edges = NAMED.get(kind) or edges_of(kind, n, rng)
    graph = graph_of(n, edges, slot)
    folder: Path = tmp_path_factory.mktemp("graph")
    path = folder / "graph.yaml"
    path.write_text(yaml.safe_dump(mission(graph, slot, DURATION), sort_keys=False))
    check = formation("check", str(path))
    assert check.returncode == 0 and "stable: max real part" in check.stdout, check.stdout
    summary = fly(path, folder / "run")
    assert summary["status"] == "finished"
    log = np.genfromtxt(folder / "run" / "log.csv", delimiter=",", names=True)
    late = log["t"] >= DURATION - 5.0
    for agent in graph.vertices:
        e = np.sqrt(sum(log[f"a{agent}_e{axis}"] ** 2 for axis in "xyz"))
        worst = 1000.0 * float(e[late].max())
        assert worst <= FLOOR_MM, (f"{kind} {edges}: agent {agent} is {worst:.1f} mm off in "
                                   f"the last 5 s (at most {FLOOR_MM} mm)")
