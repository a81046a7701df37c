"""The keep-out checks with numbers: the closest pair against brute force, the closest approach
along straight lines against a dense sampling of the horizon, the geofence's walls; and the
loss policy's verdicts (who follows whom, who leads, when it stops)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.formation import FormationGraph, paper_formation
from gcs.control.laws import FollowerFormation, Gains, LeaderTracking
from gcs.control.trajectory import Lemniscate
from gcs.safety.graph_repair import ShiftedTrajectory
from gcs.safety.loss_policy import LossPolicy
from gcs.safety.separation import KeepOut, _distances, closest_pair

coords = st.floats(-20.0, 20.0, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(coords, coords, coords), min_size=2, max_size=12))
def test_closest_pair_is_the_brute_force_one(points: list[tuple[float, float, float]]) -> None:
    p = np.array(points)
    d, a, b = closest_pair(p)
    brute = min(math.dist(p[i], p[j]) for i, j in itertools.combinations(range(len(p)), 2))
    assert a < b and abs(d - brute) < 1e-9 and abs(math.dist(p[a], p[b]) - d) < 1e-9


def test_pair_distances_are_scipy_pdist_bit_for_bit() -> None:
    # the recorded closest distance was scipy's pdist: the written-out one keeps its bits
    from scipy.spatial.distance import pdist

    rng = np.random.default_rng(7)
    for n in (2, 3, 5, 12, 40):
        for scale in (1e-3, 1.0, 1e3):
            p = rng.normal(size=(n, 3)) * scale + rng.normal(size=3) * 50.0
            assert np.array_equal(_distances(p), pdist(p))


def test_closest_pair_leaves_out_vehicles_without_a_sample() -> None:
    p = np.array([[0.0, 0.0, 0.0], [np.nan] * 3, [0.0, 0.0, 0.1], [5.0, 0.0, 0.0]])
    assert closest_pair(p) == pytest.approx((0.1, 0, 2))
    assert closest_pair(p[:2])[0] == math.inf


@settings(max_examples=60, deadline=None)
@given(st.tuples(coords, coords, coords), st.tuples(coords, coords, coords),
       st.floats(0.1, 3.0))
def test_predicted_closest_approach_against_sampling(dp: tuple, dv: tuple, horizon: float
                                                     ) -> None:
    """The pair's distance min over [0, horizon] (sampled every 1e-4 of the horizon, then
    every 2e-8 about the sampled minimum) decides the stop: a limit just above it stops, one
    just below does not. (The coarse grid alone overshoots a near miss: 2.77 mm sampled of
    2.76 mm passing at 2.1 m/s, more than the 0.1 % margin.)"""
    p = np.array([[0.0, 0.0, 0.0], dp])
    v = np.array([[0.0, 0.0, 0.0], dv]) / 4.0
    tau = np.linspace(0.0, horizon, 10001)
    k = int(np.argmin(np.linalg.norm(p[1] + np.outer(tau, v[1]), axis=1)))
    fine = np.linspace(tau[max(k - 1, 0)], tau[min(k + 1, len(tau) - 1)], 10001)
    sampled = np.linalg.norm(p[1] + np.outer(fine, v[1]), axis=1).min()
    if sampled < 1e-3:
        return
    assert KeepOut(sampled * 1.001 + 1e-6, None, horizon).check([1, 2], p, v) is not None
    assert KeepOut(sampled * 0.999, None, horizon).check([1, 2], p, v) is None


def test_head_on_pair_stops_one_horizon_ahead() -> None:
    """4 m apart closing at 2 m/s: within 1 m in 1.5 s; a 1 s horizon waits, 2 s stops."""
    p = np.array([[0.0, 0.0, 1.0], [4.0, 0.0, 1.0]])
    v = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    assert KeepOut(1.0, None, 1.0).check([1, 2], p, v) is None
    reason = KeepOut(1.0, None, 2.0).check([1, 2], p, v)
    assert reason is not None and reason.startswith("vehicles 1 and 2 4.000 m apart")
    assert "within 0.000 m in 2.00 s" in reason  # they would meet at tau = 2 s


def test_geofence_now_and_ahead() -> None:
    fence = KeepOut(None, ((-1.0, -1.0, 0.0), (1.0, 1.0, 2.0)), 0.5)
    p = np.array([[0.0, 0.0, 1.0], [0.9, 0.0, 1.0]])
    still = np.zeros((2, 3))
    assert fence.check([7, 8], p, still) is None
    moving = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])  # x 0.9 + 0.15 > 1 in 0.5 s
    reason = fence.check([7, 8], p, moving)
    assert reason is not None and reason.startswith("vehicle 8 would be outside the geofence")
    assert "x +1.050" in reason
    out = fence.check([7, 8], p + np.array([0.0, 0.0, 1.5]), still)  # z 2.5 > 2 now
    assert out is not None and out.startswith("vehicle 7 is outside the geofence (z +2.500")


def test_a_lost_vehicle_s_last_position_is_kept_clear() -> None:
    """A vehicle flying at 1 m/s towards where vehicle 9 was lost, 1.4 m away: within 0.4 m
    in 1 s; the 1 s horizon stops it, with no other vehicle near."""
    keep = KeepOut(0.5, None, 1.0)
    p = np.array([[0.0, 0.0, 1.0], [10.0, 0.0, 1.0]])
    v = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert keep.check([1, 2], p, v) is None
    keep.obstacles[9] = np.array([1.4, 0.0, 1.0])
    reason = keep.check([1, 2], p, v)
    assert reason is not None and reason.startswith(
        "vehicle 1 1.400 m from where vehicle 9 was lost would come within 0.400 m in 1.00 s")
    assert keep.check([1, 2], p, -v) is None  # flying away


def _paper_laws() -> dict[int, LeaderTracking | FollowerFormation]:
    graph, gains = paper_formation(), Gains(kp=np.ones(3), kd=np.ones(3))
    laws: dict[int, LeaderTracking | FollowerFormation] = {3: LeaderTracking(Lemniscate(), gains)}
    for i in (1, 2):
        laws[i] = FollowerFormation({3: graph.label(3, i)}, gains)
    return laws


def test_loss_policy_verdicts() -> None:
    graph = paper_formation()
    hold = LossPolicy(graph, _paper_laws(), "land")
    v = hold.lose({3: 3.2}, 12.0)
    assert v.stop == "land" and v.graph is None
    assert v.line == "lost vehicle 3 (3.2 s silent): the leader; formation stopped, survivors land"
    assert hold.summary()["lost"] == [{"vehicle": 3, "t_s": 12.0, "silent_s": 3.2,
                                       "role": "leader", "outcome": v.outcome}]
    promote = LossPolicy(graph, _paper_laws(), "promote", [2, 1])
    v = promote.lose({1: 3.0}, 5.0)
    assert v.stop is None and v.line.endswith("the rest fly on")
    assert v.graph is not None and v.graph.vertices == [2, 3]
    v = promote.lose({3: 3.0}, 9.0)
    assert v.stop is None and v.graph is not None and v.graph.leader == 2
    assert "vehicle 2 leads" in v.line
    assert v.laws is not None and isinstance(v.laws[2], LeaderTracking)
    assert isinstance(v.laws[2].trajectory, ShiftedTrajectory)
    v = promote.lose({2: 3.0}, 11.0)
    assert v.stop == "hold" and "no vehicle left" in v.line
    assert [x["role"] for x in promote.summary()["lost"]] == ["follower", "leader", "leader"]


def test_loss_policy_with_an_exhausted_promotion_order() -> None:
    chain = FormationGraph.tree(3, {2: (3, [-1.0, 0.0, 0.0]), 1: (2, [-1.0, 0.0, 0.0])})
    gains = Gains(kp=np.ones(3), kd=np.ones(3))
    laws: dict[int, LeaderTracking | FollowerFormation] = {
        3: LeaderTracking(Lemniscate(), gains),
        2: FollowerFormation({3: [-1.0, 0.0, 0.0]}, gains),
        1: FollowerFormation({2: [-1.0, 0.0, 0.0]}, gains)}
    policy = LossPolicy(chain, laws, "promote", [2])
    v = policy.lose({2: 3.0, 3: 3.0}, 4.0)
    assert v.stop == "hold" and "no one left in the promotion order" in v.line


def test_an_unread_suspect_flies_on_while_its_followers_read_past_it() -> None:
    """Chain 3 -> 2 -> 1 -> 4, 2 silent: 2 still follows 3, 1 reads 3 with c32 + c21, and
    once 2 answers the graph is the original one."""
    c = np.array([-1.0, 0.5, 0.0])
    chain = FormationGraph.tree(3, {2: (3, c), 1: (2, c), 4: (1, c)})
    gains = Gains(kp=np.ones(3), kd=np.ones(3))
    laws: dict[int, LeaderTracking | FollowerFormation] = {
        3: LeaderTracking(Lemniscate(), gains)}
    for i, j in ((2, 3), (1, 2), (4, 1)):
        laws[i] = FollowerFormation({j: c}, gains)
    policy = LossPolicy(chain, laws, "hold")
    graph, new = policy.unread({2})
    assert graph.vertices == [1, 2, 3, 4]
    assert graph.neighbours(2) == [3] and graph.neighbours(1) == [3]
    assert graph.neighbours(4) == [1]
    assert np.allclose(graph.label(3, 1), 2 * c) and np.allclose(graph.label(3, 2), c)
    assert not [i for (j, i) in graph.labels if j == 2]  # nobody reads 2
    assert isinstance(new[2], FollowerFormation) and list(new[2].labels) == [3]
    assert policy.unread(set())[0] is chain
    graph, _ = policy.unread({2, 1})
    assert graph.neighbours(4) == [3] and np.allclose(graph.label(3, 4), 3 * c)
    assert graph.neighbours(1) == [3] and np.allclose(graph.label(3, 1), 2 * c)
