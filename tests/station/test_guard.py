"""The loss guard (gcs.station.guard) built from what it is handed, without a station: a chain
leader 3 -> follower 1 -> follower 2 at 50 Hz (telemetry bound 0.06 s + grace 0.5 s, vehicle
timeout 3 s), the silence given per vehicle in vehicle s."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from gcs.control.formation import PAPER_C31, FormationGraph
from gcs.control.laws import PAPER_GAINS, FollowerFormation, LeaderTracking
from gcs.control.trajectory import Hover
from gcs.link.network import Network
from gcs.station.config import Law, StationConfig, StationStop
from gcs.station.guard import StationGuard
from gcs.timing.deadlines import DeadlineMonitor

C12 = np.array([0.0, -1.2, 0.0])  # c_12, m: follower 2 to the right of follower 1


def chain() -> tuple[FormationGraph, dict[int, Law]]:
    graph = FormationGraph.tree(3, {1: (3, PAPER_C31), 2: (1, C12)})
    laws: dict[int, Law] = {3: LeaderTracking(Hover(), PAPER_GAINS)}
    for i in graph.followers:
        laws[i] = FollowerFormation({j: graph.label(j, i) for j in graph.neighbours(i)},
                                    PAPER_GAINS)
    return graph, laws


class Handed:
    """What the guard is handed, with what it did to it."""

    def __init__(self, net: Network) -> None:
        self.cfg = StationConfig()
        self.net = net
        self.quiet: dict[int, float] = {1: 0.0, 2: 0.0, 3: 0.0}
        self.flown: list[FormationGraph] = []
        self.events: list[str] = []
        self.reported: list[str] = []
        graph, laws = chain()
        self.guard = StationGuard(
            self.cfg, graph, laws, net,
            DeadlineMonitor(self.cfg.rate_hz, self.cfg.speed, self.cfg.limits()), {},
            lambda now: {s: q for s, q in self.quiet.items() if s in net.links},
            lambda sysid: False, lambda g, _laws: self.flown.append(g), self.events.append,
            lambda: 12.0)
        self.guard.report = self.reported.append


@pytest.fixture
def handed() -> Iterator[Handed]:
    net = Network({s: "udpin:127.0.0.1:0" for s in (1, 2, 3)})
    try:
        yield Handed(net)
    finally:
        net.close()


def test_a_silent_follower_is_read_past_and_read_again_when_it_answers(handed: Handed) -> None:
    handed.quiet[1] = 0.5  # within bound + grace (0.56 s): nothing changes
    assert handed.guard.watch(0.0) is False
    assert handed.flown == []
    handed.quiet[1] = 1.0
    assert handed.guard.watch(0.0) is True
    graph = handed.flown[-1]
    assert graph.neighbours(2) == [3]  # 2 reads past 1, at the composed offset c31 + c12
    np.testing.assert_allclose(graph.label(3, 2), PAPER_C31 + C12, atol=1e-12)
    assert handed.events == ["vehicle 1 silent for 1.00 s: not read until it answers "
                             "(2 follows 3)"]
    handed.quiet[1] = 0.0
    assert handed.guard.watch(0.0) is True
    assert handed.flown[-1].neighbours(2) == [1]
    assert handed.events[-1] == "vehicle 1 answers again: read as before"
    assert set(handed.net.links) == {1, 2, 3}  # none lost


def test_a_follower_silent_past_the_timeout_is_lost_and_the_rest_fly_on(handed: Handed
                                                                        ) -> None:
    handed.guard.flying = True
    handed.quiet[2] = 3.5
    assert handed.guard.watch(0.0) is True
    assert set(handed.net.links) == {1, 3}
    assert handed.flown[0].vertices == [1, 3]
    line = "vehicle lost at t=12.00 s: lost vehicle 2 (3.5 s silent); the rest fly on"
    assert handed.reported == [line]
    assert handed.events == [line]
    assert handed.guard.summary()["lost"] == [
        {"vehicle": 2, "t_s": 12.0, "silent_s": 3.5, "role": "follower",
         "outcome": "the rest fly on"}]


def test_a_lost_leader_stops_the_formation_with_the_policy_s_action(handed: Handed) -> None:
    handed.guard.flying = True
    handed.quiet[3] = 3.5
    with pytest.raises(StationStop) as stop:
        handed.guard.watch(0.0)
    assert stop.value.status == "vehicle_lost"
    assert stop.value.action == "hold"  # leader_loss: hold, the default
    assert handed.flown == []
    assert handed.reported == []  # the run's own last line says it
