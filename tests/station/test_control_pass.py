"""The station's control pass (gcs.station.control_pass) alone, on synthetic measurements of
the paper's formation (leader 3 on the lemniscate, followers 1 and 2 at c31, c32; k_p = k_d =
1), against the paper's laws computed independently, agent by agent: (17) by
`LeaderTracking`, (23) by `FollowerFormation` fed the leader's own command, then the mapping
(6) by `attitude_from_acceleration`; and against hand-derived values where every agent sits
exactly on its reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.control.fleet import FleetState, FormationFleet
from gcs.control.formation import PAPER_C31, PAPER_C32, paper_formation, yaw_rotation
from gcs.control.laws import (
    PAPER_GAINS,
    AgentState,
    Command,
    FollowerFormation,
    LeaderTracking,
    NeighbourState,
)
from gcs.control.mapping import G, HoverThrustEstimator, attitude_from_acceleration
from gcs.control.trajectory import Hover, Lemniscate, Trajectory
from gcs.estimation.fleet_placement import FleetMeasurement
from gcs.station.config import StationConfig
from gcs.station.control_pass import ControlPass
from gcs.station.vehicles import VehicleSetup

TOL = {"rtol": 0.0, "atol": 1e-9}
PAPER_TRAJECTORY = Lemniscate(amplitude_x=3.0, amplitude_y=1.5, altitude=1.5, period=50.0)
W = 2.0 * math.pi / 50.0  # the lemniscate's angular rate, rad/s
HOVER = {1: 0.42, 2: 0.5, 3: 0.58}  # normalised hover thrust per vehicle
LABELS = {1: PAPER_C31, 2: PAPER_C32}  # c_3i, m, leader-yaw frame


def paper_laws(trajectory: Trajectory) -> dict[int, LeaderTracking | FollowerFormation]:
    return {3: LeaderTracking(trajectory, PAPER_GAINS),
            1: FollowerFormation({3: PAPER_C31}, PAPER_GAINS),
            2: FollowerFormation({3: PAPER_C32}, PAPER_GAINS)}


def control_pass(trajectory: Trajectory = PAPER_TRAJECTORY,
                 config: StationConfig | None = None) -> ControlPass:
    order = paper_formation().order()
    assert order == [3, 1, 2]
    fleet = FormationFleet(order, paper_laws(trajectory))
    return ControlPass(config or StationConfig(), fleet, VehicleSetup(hover=dict(HOVER)),
                       order=fleet.agents)


def measurement(states: dict[int, AgentState], stamps: dict[int, float]) -> FleetMeasurement:
    """The fleet measurement of ``states`` (rows leader first), measured roll and pitch
    small and distinct (they only go to the record), no accelerometer."""
    agents = [3, 1, 2]
    nan3 = np.full(3, np.nan)
    state = FleetState(
        position=np.array([states[a].position for a in agents], dtype=float),
        velocity=np.array([states[a].velocity for a in agents], dtype=float),
        yaw=np.array([states[a].yaw for a in agents]),
        yaw_rate=np.array([states[a].yaw_rate for a in agents]),
        acceleration=np.array([nan3 if states[a].acceleration is None
                               else states[a].acceleration for a in agents], dtype=float))
    return FleetMeasurement(agents, np.array([stamps[a] for a in agents]), state,
                            np.array([0.01, -0.02, 0.03]), np.array([-0.04, 0.05, 0.0]),
                            np.full(3, np.nan))


def off_reference_states() -> dict[int, AgentState]:
    """Three agents near, not on, their references at t = 7.3 s; the leader with a measured
    acceleration (its r' uses it), the followers without."""
    return {
        3: AgentState(np.array([2.05, 1.62, 1.43]), np.array([-0.41, 0.33, 0.06]), 1.92,
                      -0.08, np.array([-0.55, -0.9, 0.12])),
        1: AgentState(np.array([2.71, 0.18, 1.55]), np.array([-0.3, 0.41, -0.02]), 2.11,
                      0.05),
        2: AgentState(np.array([3.12, 2.77, 1.38]), np.array([-0.52, 0.2, 0.09]), 1.77,
                      -0.11),
    }


def reference_commands(t: float, states: dict[int, AgentState],
                       times: dict[int, float]) -> dict[int, Command]:
    """The paper's laws agent by agent, with fresh law objects: the leader's command at its
    time, each follower's at its own with the leader moved to that time."""
    laws = paper_laws(PAPER_TRAJECTORY)
    leader = laws[3]
    assert isinstance(leader, LeaderTracking)
    out = {3: leader.command(t, states[3])}
    c = out[3]
    for i in (1, 2):
        law = laws[i]
        assert isinstance(law, FollowerFormation)
        nb = NeighbourState(states[3], c.r, c.r_dot, c.yaw_acceleration, c.yaw_jerk)
        out[i] = law.command(times[i], states[i], {3: nb.at(times[i] - times[3])})
    return out


@pytest.mark.parametrize("shift", [(0.0, 0.0), (0.004, -0.006)],
                         ids=["simultaneous", "own sample times"])
def test_the_pass_is_the_paper_laws_and_mapping_agent_by_agent(shift: tuple[float, float]
                                                               ) -> None:
    t = 7.3
    times = {3: t, 1: t + shift[0], 2: t + shift[1]}
    states = off_reference_states()
    fm = measurement(states, {a: 40.0 + times[a] for a in times})  # vehicle clocks: t0 = 40 s
    cp = control_pass()
    table = cp.compute(fm, np.array([times[3], times[1], times[2]]))

    expected = reference_commands(t, states, times)
    assert table.agents == [3, 1, 2]
    for k, a in enumerate(table.agents):
        e = expected[a]
        target = attitude_from_acceleration(e.r, e.r_dot, e.yaw, e.yaw_rate, HOVER[a], "paper")
        row = table[a]
        np.testing.assert_allclose(row.r, e.r, **TOL)
        np.testing.assert_allclose(row.error, e.error, **TOL)
        np.testing.assert_allclose(row.reference, states[a].position - e.error, **TOL)
        np.testing.assert_allclose(row.position, states[a].position, **TOL)
        np.testing.assert_allclose(row.velocity, states[a].velocity, **TOL)
        np.testing.assert_allclose(row.euler, [fm.roll[k], fm.pitch[k], states[a].yaw], **TOL)
        np.testing.assert_allclose(row.euler_d, [target.roll, target.pitch, target.yaw], **TOL)
        assert row.thrust == pytest.approx(target.thrust, abs=1e-12)
        sent = cp.targets[a]
        np.testing.assert_allclose(sent.q, target.q, **TOL)
        np.testing.assert_allclose(sent.body_rates, target.body_rates, **TOL)
        assert sent.thrust == pytest.approx(target.thrust, abs=1e-12)
        np.testing.assert_allclose(cp.commands[a].r_dot, e.r_dot, **TOL)
    # not a trivial case: every agent is off its reference and asks for a tilt
    assert min(float(np.linalg.norm(table[a].error)) for a in table) > 0.05
    assert min(abs(cp.targets[a].roll) + abs(cp.targets[a].pitch) for a in table) > 0.01


def test_on_the_lemniscate_at_a_quarter_period_r_is_the_feed_forward() -> None:
    """t = T/4: m = (0, 0, 1.5), m' = (-3w, -3w, 0), m'' = 0, m''' = (3w^3, 12w^3, 0); the
    heading psi = -3 pi/4, psi' = 0, psi'' = (m'_x m'''_y - m'_y m'''_x) / |m'|^2 = -1.5 w^2.
    Every agent on its reference: the leader's r is m'' = 0 (thrust = its hover thrust, level),
    its r' = m'''; a follower's r is C''_3i = dR/dpsi c_3i psi'' (eq. 16 with psi' = 0)."""
    t = 12.5
    psi, psi2 = -3.0 * math.pi / 4.0, -1.5 * W * W
    m = np.array([0.0, 0.0, 1.5])
    m1 = np.array([-3.0 * W, -3.0 * W, 0.0])
    states = {3: AgentState(m, m1, psi, 0.0)}
    for i, c in LABELS.items():
        states[i] = AgentState(m + yaw_rotation(psi) @ c, m1, psi, 0.0)  # C' = 0: psi' = 0
    cp = control_pass()
    table = cp.compute(measurement(states, {a: t for a in states}), np.full(3, t))

    np.testing.assert_allclose(table[3].r, [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(cp.commands[3].r_dot, [3.0 * W**3, 12.0 * W**3, 0.0],
                               atol=1e-12)
    assert table[3].thrust == pytest.approx(HOVER[3], abs=1e-12)
    np.testing.assert_allclose(table[3].euler_d, [0.0, 0.0, psi], atol=1e-12)
    s, co = math.sin(psi), math.cos(psi)
    for i, c in LABELS.items():
        feed_forward = psi2 * np.array([-s * c[0] - co * c[1], co * c[0] - s * c[1], 0.0])
        np.testing.assert_allclose(table[i].r, feed_forward, atol=1e-12)
        np.testing.assert_allclose(table[i].error, np.zeros(3), atol=1e-12)
        assert table[i].thrust == pytest.approx(HOVER[i], abs=1e-12)  # r_z = 0
        roll = (feed_forward[0] * s - feed_forward[1] * co) / G  # (6)
        pitch = (feed_forward[0] * co + feed_forward[1] * s) / G
        np.testing.assert_allclose(table[i].euler_d, [roll, pitch, psi], atol=1e-12)
        # 1.4 m at psi'' = -0.024 rad/s^2: a few cm/s^2, across the heading
        assert float(np.linalg.norm(feed_forward)) == pytest.approx(1.4 * abs(psi2), rel=1e-12)


def test_hovering_on_station_asks_for_the_hover_thrust_and_a_level_attitude() -> None:
    """m fixed at (1, -2, 1.5) with yaw 0.3 rad, every agent on its slot and at rest: r = 0,
    r' = 0, the thrust is each vehicle's hover thrust, no body rate, and the quaternion is
    the heading alone (NED heading pi/2 - 0.3)."""
    yaw = 0.3
    hover_at = np.array([1.0, -2.0, 1.5])
    states = {3: AgentState(hover_at, np.zeros(3), yaw, 0.0)}
    for i, c in LABELS.items():
        states[i] = AgentState(hover_at + yaw_rotation(yaw) @ c, np.zeros(3), yaw, 0.0)
    cp = control_pass(Hover(position=tuple(hover_at), yaw_mode="fixed", yaw=yaw))
    table = cp.compute(measurement(states, {a: 3.0 for a in states}), np.full(3, 3.0))
    h = math.pi / 2.0 - yaw
    for a in (3, 1, 2):
        np.testing.assert_allclose(table[a].r, np.zeros(3), atol=1e-12)
        np.testing.assert_allclose(cp.commands[a].r_dot, np.zeros(3), atol=1e-12)
        assert table[a].thrust == pytest.approx(HOVER[a], abs=1e-12)
        np.testing.assert_allclose(cp.targets[a].body_rates, np.zeros(3), atol=1e-12)
        np.testing.assert_allclose(cp.targets[a].q, [math.cos(h / 2), 0.0, 0.0, math.sin(h / 2)],
                                   atol=1e-12)


def test_a_repaired_graph_is_flown_from_the_next_tick_with_the_hover_estimates_kept() -> None:
    """After a refly without follower 2 the pass has two rows; the in-flight hover estimates
    go with their vehicles (by sysid, not by row)."""
    config = StationConfig(hover_thrust="estimate")
    cp = control_pass(config=config)
    cp.setup.estimators.update({a: HoverThrustEstimator(h) for a, h in HOVER.items()})
    np.testing.assert_allclose(cp.hover_thrust(), [HOVER[3], HOVER[1], HOVER[2]])
    laws = paper_laws(PAPER_TRAJECTORY)
    del laws[2]
    cp.refly(FormationFleet([3, 1], laws), [3, 1])
    np.testing.assert_allclose(cp.hover_thrust(), [HOVER[3], HOVER[1]])
    states = off_reference_states()
    del states[2]
    full = measurement({**states, 2: off_reference_states()[2]}, {3: 7.3, 1: 7.3, 2: 7.3})
    fm = cp.in_order(full, [{}, {}])  # a measurement of the old rows, gathered again
    assert fm.agents == [3, 1]
    table = cp.compute(fm, np.full(2, 7.3))
    expected = reference_commands(7.3, off_reference_states(), {3: 7.3, 1: 7.3, 2: 7.3})
    np.testing.assert_allclose(table[1].r, expected[1].r, **TOL)
    assert list(cp.targets) == [3, 1]
