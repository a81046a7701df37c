"""The integral term (gcs.control.integral), an extension of the paper's PD laws: its anti-windup,
and
the closed loop it makes, checked against the eigenvalues `gcs.control.stability` gives for it.

The laws are flown on the paper's model (7), xi'' = r + d, with a constant disturbance d
(m/s^2), at a 1 ms step: the PD law leaves e = d / k_p; with ki the error goes to 0 and the
whole error trajectory is the one the eigen-decomposition of the extended M predicts.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.fleet import FleetState, FormationFleet
from gcs.control.fleet_mapping import thrust_saturated
from gcs.control.formation import paper_formation
from gcs.control.integral import PositionIntegral
from gcs.control.laws import AgentState, FollowerFormation, Gains, LeaderTracking
from gcs.control.stability import axis_block, check_stability, closed_loop_matrix, xi_system
from gcs.control.trajectory import Circle, Hover
from tests.helpers.eigen import _same_multiset

D = np.array([0.6, -0.4, 0.3])  # a steady disturbance, m/s^2 (wind on drag, a thrust error)


def test_integral_clamps_at_limit_over_ki_and_stops_its_rate_there() -> None:
    z = PositionIntegral(ki=[0.5, 0.0, 2.0], limit=1.0, zone=10.0)
    e = np.array([1.0, 1.0, -1.0])
    assert np.array_equal(z.update(0.0, e), np.zeros(3))  # the first sample only primes
    z.update(0.25, e)
    np.testing.assert_allclose(z.z, [0.25, 0.0, -0.25])  # ki = 0: no state at all
    np.testing.assert_allclose(z.rate_term(), [-0.5, 0.0, 2.0])  # -ki e
    for k in range(2, 20):
        term = z.update(0.25 * k, e)
    np.testing.assert_allclose(z.z, [2.0, 0.0, -0.5])  # |ki z| = limit
    np.testing.assert_allclose(term, [-1.0, 0.0, 1.0])
    np.testing.assert_allclose(z.rate_term(), 0.0)  # at the clamp z no longer moves
    z.update(5.0, -e)  # the error turns: it leaves the clamp at once
    np.testing.assert_allclose(z.z, [2.0 - 0.25, 0.0, -0.5 + 0.25])


def test_integral_skips_repeats_the_start_up_transient_and_held_samples() -> None:
    z = PositionIntegral(ki=1.0, limit=100.0, zone=[0.5, 0.5, 0.5])
    z.update(1.0, np.array([0.0, 2.0, 2.0]))  # x starts within the zone, y and z outside
    z.update(1.0, np.array([0.1, 2.0, 2.0]))  # a repeated sample (dt 0)
    z.update(0.9, np.array([0.1, 2.0, 2.0]))  # an older one
    assert not z.z.any()
    z.update(1.1, np.array([0.4, 0.6, -0.5]))  # x engaged; y still outside; z on the edge
    np.testing.assert_allclose(z.z, [0.04, 0.0, -0.05])
    np.testing.assert_allclose(z.rate, [0.4, 0.0, -0.5])
    assert z.engaged.tolist() == [True, False, True]
    z.update(1.2, np.array([1.0, 0.6, -0.5]))  # an engaged axis integrates any error
    np.testing.assert_allclose(z.z, [0.14, 0.0, -0.10])
    z.hold = np.bool_(True)  # the last setpoint saturated: frozen
    z.update(1.3, np.full(3, 0.3))
    np.testing.assert_allclose(z.z, [0.14, 0.0, -0.10])
    assert not z.rate.any()


def test_integral_refuses_bad_settings() -> None:
    with pytest.raises(ValueError, match="ki"):
        PositionIntegral([-1.0, 0.0, 0.0], 1.0, 1.0)
    with pytest.raises(ValueError, match="limit"):
        PositionIntegral(1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="zone"):
        PositionIntegral(1.0, 1.0, -1.0)
    with pytest.raises(ValueError, match="gain ki on axis y: expected a finite number >= 0"):
        Gains.of(1.0, 1.0, [0.0, -0.1, 0.0])


def test_thrust_saturation_is_the_clamp_within_the_estimators_margin() -> None:
    got = thrust_saturated(np.array([0.0, 0.01, 0.03, 0.5, 0.97, 0.99, 1.0]))
    assert got.tolist() == [True, True, False, False, False, True, True]


def test_heading_frame_rate_is_the_terms_derivative() -> None:
    """With the yaw turning (psi = 0.3 + 0.4 t) and a smooth error, the heading-frame term's
    central difference equals rate_term() to the 1 ms step's order."""
    dt, ki = 1e-3, np.array([0.7, 0.4, 0.5])
    z = PositionIntegral(ki, limit=50.0, zone=50.0, heading=True)

    def error(t: float) -> np.ndarray:
        return np.array([0.3 * np.sin(0.7 * t), 0.2 * np.cos(0.5 * t) + 0.1, -0.05 * t])

    terms, rates = [], []
    for k in range(4001):
        t = k * dt
        terms.append(z.update(t, error(t), yaw=0.3 + 0.4 * t, yaw_rate=0.4))
        rates.append(z.rate_term())
    terms_a, rates_a = np.array(terms), np.array(rates)
    central = (terms_a[2:] - terms_a[:-2]) / (2 * dt)
    scale = np.abs(rates_a).max()
    assert np.abs(central[1000:] - rates_a[1001:-1]).max() < 2e-3 * scale
    # psi constant and ki equal on x and y: the same integral in either frame; unequal
    # x and y gains act along the heading's axes
    for gains, same in (([0.6, 0.6, 0.5], True), (ki, False)):
        world = PositionIntegral(gains, 50.0, 50.0)
        turned = PositionIntegral(gains, 50.0, 50.0, heading=True)
        for k in range(50):
            a = world.update(k * 0.02, error(k * 0.02))
            b = turned.update(k * 0.02, error(k * 0.02), yaw=0.9)
        assert np.allclose(b, a, rtol=1e-12, atol=1e-15) == same


def fly_circle(frame: str, d_body: np.ndarray, t_end: float = 150.0, dt: float = 0.01
               ) -> np.ndarray:
    """The leader's law (k_p = k_d = 1, k_i = 0.5) on a 2 m circle of period 20 s, heading
    along it (psi' = 0.31 rad/s), on xi'' = r + R(psi) d_body: a disturbance fixed in the
    body, as a tilt error of the vehicle's estimator makes. Returns the errors (T, 3)."""
    law = LeaderTracking(Circle(radius=2.0, period=20.0),
                         Gains.of(1.0, 1.0, 0.5, limit=2.0, zone=5.0, frame=frame))
    m0 = law.trajectory.sample(0.0)
    x, v = m0.position.copy(), m0.velocity.copy()
    errors = []
    for k in range(round(t_end / dt)):
        psi = law.trajectory.sample(k * dt).yaw  # flown as commanded
        cmd = law.command(k * dt, AgentState(x, v, psi))
        c, s = np.cos(psi), np.sin(psi)
        d = np.array([c * d_body[0] - s * d_body[1], s * d_body[0] + c * d_body[1], d_body[2]])
        v = v + (cmd.r + d) * dt
        x = x + v * dt
        errors.append(cmd.error.copy())
    return np.array(errors)


def test_a_body_fixed_disturbance_is_removed_in_the_heading_frame_only() -> None:
    """0.017 m/s^2 ahead and -0.012 left in the body (g sin 0.1 / 0.07 deg): the PD law leaves
    |d| / k_p = 21 mm turning with the heading; the world-frame integral follows a disturbance
    that turns at 0.31 rad/s only in part (|j w / (k_i - k_d w^2 + j w (k_p - w^2))| = 0.64 of
    it); in the heading frame the error goes to nothing."""
    d_body = np.array([0.017, -0.012, 0.0])
    world = fly_circle("world", d_body)
    heading = fly_circle("heading", d_body)
    last = slice(-2000, None)  # the last 20 s (one turn)
    w = 2 * np.pi / 20.0
    ratio = abs(1j * w / (0.5 - w**2 + 1j * w * (1.0 - w**2)))
    world_max = np.linalg.norm(world[last, :2], axis=1).max()
    assert world_max == pytest.approx(ratio * np.linalg.norm(d_body), rel=0.05)
    assert np.linalg.norm(heading[last, :2], axis=1).max() < 1e-3 * world_max


def fly_leader(gains: Gains, x0: np.ndarray, v0: np.ndarray, d: np.ndarray, t_end: float,
               dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray, LeaderTracking]:
    """The leader's law on xi'' = r + d (semi-implicit Euler at dt), hovering at the origin
    (m = 0): times and errors e(t) = xi(t) - m."""
    law = LeaderTracking(Hover(position=(0.0, 0.0, 0.0)), gains)
    x, v = x0.astype(float), v0.astype(float)
    ts, es = [], []
    for k in range(round(t_end / dt) + 1):
        t = k * dt
        cmd = law.command(t, AgentState(x, v))
        ts.append(t)
        es.append(cmd.error.copy())
        v = v + (cmd.r + d) * dt
        x = x + v * dt
    return np.array(ts), np.array(es), law


def modal_prediction(block: np.ndarray, x0: np.ndarray, equilibrium: np.ndarray,
                     ts: np.ndarray) -> np.ndarray:
    """x(t) = x* + V exp(Lambda t) V^-1 (x0 - x*) from the block's eigen-decomposition."""
    lam, vec = np.linalg.eig(block)
    coeff = np.linalg.solve(vec, x0 - equilibrium)
    return np.real(equilibrium[:, None] + (vec * coeff) @ np.exp(np.outer(lam, ts))).T


def test_pd_law_leaves_d_over_kp_and_the_integral_removes_it() -> None:
    kp, kd = np.array([1.0, 2.0, 1.5]), np.array([1.0, 3.0, 2.0])
    _, pd, _ = fly_leader(Gains(kp, kd), np.zeros(3), np.zeros(3), D, 40.0, dt=0.01)
    np.testing.assert_allclose(pd[-1], D / kp, rtol=1e-6)  # the paper's law: d / k_p
    ki = 0.3 * kp * kd
    _, pi, law = fly_leader(Gains(kp, kd, ki, limit=5.0, zone=5.0), np.zeros(3), np.zeros(3),
                            D, 80.0, dt=0.01)
    assert np.abs(pi[-1]).max() < 1e-4 * np.abs(D / kp).min()
    np.testing.assert_allclose(-ki * law.integral.z, -D, rtol=1e-3)  # the integral is -d


@settings(max_examples=8, deadline=None)
@given(kp=st.floats(0.5, 4.0), kd=st.floats(0.5, 4.0), share=st.floats(0.05, 0.8),
       e0=st.floats(-0.8, 0.8), v0=st.floats(-0.5, 0.5))
def test_the_law_flies_the_closed_loop_its_eigenvalues_predict(kp: float, kd: float,
                                                               share: float, e0: float,
                                                               v0: float) -> None:
    """The x axis flown by the law (with ki = share kp kd, stable) equals the modal solution
    of M's 3x3 block for that axis to within the 1 ms step's discretisation error (under
    0.8 % of the largest initial error or offset over these ranges)."""
    ki = share * kp * kd
    gains = Gains.of([kp, 1.0, 1.0], [kd, 1.0, 1.0], [ki, 0.0, 0.0], limit=50.0, zone=50.0)
    ts, es, _ = fly_leader(gains, np.array([e0, 0.0, 0.0]), np.array([v0, 0.0, 0.0]), D, 10.0)
    block = closed_loop_matrix([gains])[:3, :3]  # agent 1, axis x: (e, e', z)
    np.testing.assert_array_equal(block, axis_block(kp, kd, ki))
    predicted = modal_prediction(block, np.array([e0, v0, 0.0]),
                                 np.array([0.0, 0.0, D[0] / ki]), ts)
    scale = max(abs(e0), abs(v0), abs(D[0]) / kp)
    assert np.abs(es[:, 0] - predicted[:, 0]).max() < 0.01 * scale


def test_ki_at_or_above_kp_kd_is_refused_and_does_diverge() -> None:
    graph = paper_formation()
    ok = Gains.of(2.0, 3.0, 5.9)
    check_stability(graph, [ok, ok, ok])
    bad = Gains.of(2.0, 3.0, [0.5, 8.0, 0.5])
    with pytest.raises(ValueError, match=r"agent 2, axis y: .* ki 8 must be below kp kd = 6"):
        check_stability(graph, [ok, bad, ok])
    # and the refusal is right: flown, that axis grows as its eigenvalues say (the others
    # settle): its envelope from 10-20 s to 30-40 s grows by exp(20 max Re lambda)
    ts, es, _ = fly_leader(Gains.of(2.0, 3.0, [5.5, 8.0, 0.5], limit=1e6, zone=1e6),
                           np.array([0.1, 0.1, 0.1]), np.zeros(3), np.zeros(3), 40.0, dt=2e-3)
    early, late = (ts >= 10.0) & (ts < 20.0), ts >= 30.0
    growth = np.abs(es[late, 1]).max() / np.abs(es[early, 1]).max()
    rate = np.max(np.linalg.eigvals(axis_block(2.0, 3.0, 8.0)).real)
    assert rate > 0.0 and growth == pytest.approx(np.exp(20.0 * rate), rel=0.1)
    assert np.abs(es[late][:, [0, 2]]).max() < 0.1


@settings(max_examples=200, deadline=None)
@given(kp=st.floats(0.1, 10.0), kd=st.floats(0.1, 10.0), share=st.floats(0.01, 3.0))
def test_routh_hurwitz_bound_is_where_the_eigenvalues_cross(kp: float, kd: float,
                                                             share: float) -> None:
    ki = share * kp * kd
    stable = bool(np.max(np.linalg.eigvals(axis_block(kp, kd, ki)).real) < 0.0)
    if abs(share - 1.0) > 1e-6:
        assert stable == (share < 1.0)


def test_xi_system_with_integrals_has_the_eigenvalues_of_the_extended_m() -> None:
    graph = paper_formation()
    gains = {1: Gains.of([1.0, 2.0, 0.5], [0.7, 1.0, 3.0], [0.3, 0.0, 0.2]),
             2: Gains.of([1.3, 2.2, 0.6], [0.9, 1.4, 2.6], [0.0, 0.9, 0.1]),
             3: Gains.of([1.6, 2.4, 0.9], [1.1, 1.8, 2.2], [0.5, 1.1, 0.0])}
    ordered = [gains[v] for v in graph.vertices]
    m = closed_loop_matrix(ordered)
    assert m.shape == (18 + 6, 18 + 6)
    xi = xi_system(graph, gains)
    assert xi.shape == m.shape
    assert _same_multiset(np.linalg.eigvals(xi), np.linalg.eigvals(m), tol=1e-6)
    assert _same_multiset(check_stability(graph, gains), np.linalg.eigvals(m), tol=1e-9)


def test_a_formation_under_a_steady_disturbance_settles_with_the_integral() -> None:
    """The paper's formation on xi'' = r + d_i, d_i different per agent, flown with the fleet
    pass (the station's): PD leaves the leader d_n / k_p and each follower (d_i - d_n) / k_p;
    with ki every error goes to zero at the rate M's slowest eigenvalue predicts."""
    graph = paper_formation()
    d = {1: D, 2: -D, 3: 0.5 * D}

    def fly(gains: Gains, t_end: float) -> tuple[np.ndarray, np.ndarray]:
        laws: dict = {3: LeaderTracking(Hover(position=(0.0, 0.0, 1.5)), gains)}
        laws |= {i: FollowerFormation({3: graph.label(3, i)}, gains) for i in (1, 2)}
        fleet = FormationFleet(graph.order(), laws)
        rows = fleet.agents
        hover = np.array([0.0, 0.0, 1.5])
        x = np.array([hover + (graph.label(3, i) if i != 3 else 0.0) for i in rows])
        v = np.zeros_like(x)
        dist = np.array([d[i] for i in rows])
        dt, errs = 5e-3, []
        for k in range(round(t_end / dt)):
            state = FleetState(x, v, np.full(3, 0.0), np.zeros(3), np.full((3, 3), np.nan))
            cmd = fleet.command(k * dt, state)
            errs.append(np.abs(cmd.error).max(axis=1))
            v = v + (cmd.r + dist) * dt
            x = x + v * dt
        return np.array(errs), np.array([cmd.error[rows.index(i)] for i in (1, 2, 3)])

    _, pd_final = fly(Gains.of(1.0, 1.0), 30.0)
    np.testing.assert_allclose(pd_final, [(D - 0.5 * D), (-D - 0.5 * D), 0.5 * D], rtol=1e-3)
    gains = Gains.of(1.0, 1.0, 0.3)
    errs, pi_final = fly(gains, 60.0)
    assert np.abs(pi_final).max() < 1e-3 * np.abs(pd_final).max()
    slowest = np.max(np.linalg.eigvals(axis_block(1.0, 1.0, 0.3)).real)
    # the error envelope decays as exp(slowest t) between 20 and 50 s
    measured = np.log(errs[10_000].max() / errs[4_000].max()) / 30.0
    assert measured == pytest.approx(slowest, rel=0.05)
