"""Rigid-body dynamics: eq. (1)-(2) in NED/FRD, RK4 accuracy, ground contact, vectorisation."""

import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vehicle_sim.body import VehicleParams, rotor_limited_torque
from vehicle_sim.dynamics import (
    PHYSICS_RATE_HZ,
    Fleet,
    body_accel_from_euler,
    body_rates_from_euler_rates,
    euler_rate_matrix,
    euler_rates_from_body_rates,
    quaternion_from_euler,
    thrust_axis_ned,
)

DT = 1.0 / PHYSICS_RATE_HZ
G = 9.81
T_NE = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # ENU <-> NED
F_FL = np.diag([1.0, -1.0, -1.0])  # FLU <-> FRD


def airborne(params: VehicleParams, n: int = 1, altitude: float = 100.0) -> Fleet:
    fleet = Fleet(params, n)
    fleet.reset(slice(None), np.array([0.0, 0.0, -altitude]), 0.0)
    return fleet


def test_params_defaults() -> None:
    p = VehicleParams()
    assert p.mass == 0.42
    assert p.hover_thrust == pytest.approx(0.5, abs=1e-15)
    # Hummingbird (0.5 kg) inertia scaled by 0.42 / 0.5.
    np.testing.assert_allclose(p.inertia, np.array([3.65e-3, 3.68e-3, 7.03e-3]) * 0.84)
    f_rotor = p.max_thrust / 4.0
    # Roll: four rotors +-f_rotor/2 at arm/sqrt(2): 0.495 N m; yaw through 0.0244 m drag ratio.
    assert p.max_torque[0] == pytest.approx(2.0 * f_rotor * 0.17 / np.sqrt(2.0))
    assert p.max_torque[0] == pytest.approx(0.4953, abs=1e-4)
    assert p.max_torque[2] == pytest.approx(2.0 * f_rotor * 1.36e-7 / 5.57e-6)
    assert rotor_limited_torque(8.0, 0.2, 0.01) == pytest.approx((0.5657, 0.5657, 0.04), abs=1e-4)
    assert p.replace(mass=1.0).mass == 1.0
    with pytest.raises(ValueError, match="mass"):
        VehicleParams(mass=-1.0)


def test_free_fall_matches_closed_form() -> None:
    fleet = airborne(VehicleParams())
    for _ in range(500):  # 1 s
        fleet.step(DT, np.zeros(1), np.zeros((1, 3)))
    # RK4 is exact for the quadratic z(t) = z0 + g t^2 / 2.
    assert fleet.position[0, 2] == pytest.approx(-100.0 + 0.5 * G, abs=1e-9)
    assert fleet.velocity[0, 2] == pytest.approx(G, abs=1e-9)
    np.testing.assert_allclose(fleet.specific_force[0], 0.0, atol=1e-12)  # weightless
    assert not fleet.landed[0]


def test_hover_thrust_holds_altitude() -> None:
    p = VehicleParams()
    fleet = airborne(p, altitude=1.5)
    thrust = np.full(1, p.hover_thrust * p.max_thrust)
    for _ in range(int(10.0 / DT)):
        fleet.step(DT, thrust, np.zeros((1, 3)))
    drift = np.linalg.norm(fleet.position[0] - np.array([0.0, 0.0, -1.5]))
    assert drift < 1e-3
    assert drift < 1e-9  # in fact exact to rounding
    np.testing.assert_allclose(fleet.specific_force[0], [0.0, 0.0, -G], atol=1e-12)


@pytest.mark.parametrize(
    ("euler", "direction"),
    [
        ((0.2, 0.0, 0.0), np.array([0.0, 1.0, 0.0])),  # right wing down -> east
        ((-0.2, 0.0, 0.0), np.array([0.0, -1.0, 0.0])),  # left wing down -> west
        ((0.0, -0.2, 0.0), np.array([1.0, 0.0, 0.0])),  # nose down -> north
        ((0.0, -0.2, np.pi / 2), np.array([0.0, 1.0, 0.0])),  # nose down facing east -> east
    ],
)
def test_tilted_thrust_accelerates_along_eq1(euler: tuple, direction: np.ndarray) -> None:
    p = VehicleParams()
    fleet = airborne(p)
    fleet.quaternion = quaternion_from_euler(np.array([euler]))
    thrust = p.weight / np.cos(0.2)  # vertical share balances gravity exactly
    fleet.step(DT, np.full(1, thrust), np.zeros((1, 3)))
    accel = fleet.velocity[0] / DT
    np.testing.assert_allclose(accel, G * np.tan(0.2) * direction, atol=1e-9)


def test_ned_thrust_axis_equals_paper_eq1_in_enu() -> None:
    rng = np.random.default_rng(1)
    p = VehicleParams()
    for _ in range(20):
        euler = rng.uniform([-0.8, -0.8, -np.pi], [0.8, 0.8, np.pi])
        fleet = airborne(p)
        fleet.quaternion = quaternion_from_euler(euler[None])
        thrust = 3.0
        # The velocity change over one very short step is the acceleration eq. (1) gives.
        dt = 1e-6
        fleet.step(dt, np.full(1, thrust), np.zeros((1, 3)))
        accel_enu = T_NE @ (fleet.velocity[0] / dt)
        r_enu_flu = T_NE @ Rotation.from_quat(fleet.quaternion, scalar_first=True).as_matrix()[0]
        r_enu_flu = r_enu_flu @ F_FL
        psi, th, ph = Rotation.from_matrix(r_enu_flu).as_euler("ZYX")
        eq1 = thrust / p.mass * np.array(
            [
                np.cos(ph) * np.sin(th) * np.cos(psi) + np.sin(ph) * np.sin(psi),
                np.cos(ph) * np.sin(th) * np.sin(psi) - np.sin(ph) * np.cos(psi),
                np.cos(ph) * np.cos(th),
            ]
        ) - np.array([0.0, 0.0, G])
        np.testing.assert_allclose(accel_enu, eq1, atol=1e-5)


def test_thrust_axis_matches_scipy_for_non_unit_quaternions() -> None:
    q = np.random.default_rng(2).normal(size=(100, 4)) * 1.3
    expected = Rotation.from_quat(q, scalar_first=True).apply([0.0, 0.0, -1.0])
    np.testing.assert_allclose(thrust_axis_ned(q), expected, atol=1e-14)


def test_torque_free_asymmetric_spin_conserves_momentum_and_energy() -> None:
    p = VehicleParams().replace(inertia=(1.0e-3, 2.0e-3, 3.0e-3))
    j = np.asarray(p.inertia)
    fleet = airborne(p, altitude=1000.0)  # falls 490 m in 10 s: stay clear of the ground
    fleet.rates = np.array([[0.3, 4.0, 0.2]])  # near the unstable intermediate axis: tumbles

    def momentum_world() -> np.ndarray:
        rot = Rotation.from_quat(fleet.quaternion, scalar_first=True)
        return rot.apply(j * fleet.rates)[0]

    l0 = momentum_world()
    e0 = 0.5 * np.sum(j * fleet.rates[0] ** 2)
    rates_seen = []
    for _ in range(int(10.0 / DT)):
        fleet.step(DT, np.zeros(1), np.zeros((1, 3)))
        rates_seen.append(fleet.rates[0, 1])
    assert min(rates_seen) < -3.0  # it really tumbled (q flipped sign)
    assert np.linalg.norm(momentum_world() - l0) / np.linalg.norm(l0) < 1e-7
    assert abs(0.5 * np.sum(j * fleet.rates[0] ** 2) - e0) / e0 < 1e-7


def test_constant_torque_spins_up_linearly() -> None:
    p = VehicleParams()
    fleet = airborne(p)
    tau = np.array([[0.001, 0.0, 0.0]])
    for _ in range(100):
        fleet.step(DT, np.zeros(1), tau)
    assert fleet.rates[0, 0] == pytest.approx(0.001 / p.inertia[0] * 0.2, rel=1e-12)
    # Saturation: a huge torque is clipped to the rotor limit.
    fleet.step(DT, np.zeros(1), np.array([[0.0, 0.0, 100.0]]))
    assert fleet.torque[0, 2] == pytest.approx(p.max_torque[2])
    assert fleet.thrust[0] == 0.0


def test_ground_sits_still_and_lifts_off_above_weight() -> None:
    p = VehicleParams()
    fleet = Fleet(p, 3)
    fleet.reset(slice(None), np.zeros(3), np.array([0.0, 1.0, -2.0]))
    assert fleet.landed.all()
    thrust = np.array([0.0, 0.99 * p.weight, 1.05 * p.weight])
    for _ in range(250):
        # The sitting ones are pushed by a roll torque too: the ground holds them level.
        fleet.step(DT, thrust, np.array([[0.01, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    # The first two sit exactly still, level, yaw kept, and read (0, 0, -g).
    np.testing.assert_array_equal(fleet.position[:2], 0.0)
    np.testing.assert_array_equal(fleet.velocity[:2], 0.0)
    np.testing.assert_array_equal(fleet.rates[:2], 0.0)
    np.testing.assert_allclose(fleet.euler()[:2], [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]], atol=1e-12)
    np.testing.assert_array_equal(fleet.landed, [True, True, False])
    np.testing.assert_allclose(fleet.specific_force[:2], [[0, 0, -G]] * 2, atol=1e-12)
    # The third lifts off at once and climbs with (F - mg)/m = 0.05 g: z = -0.05 g t^2 / 2.
    assert fleet.position[2, 2] == pytest.approx(-0.5 * 0.05 * G * 0.5**2, abs=1e-9)
    assert fleet.specific_force[2, 2] == pytest.approx(-1.05 * G)


def test_falling_vehicle_lands_and_is_levelled() -> None:
    p = VehicleParams()
    fleet = Fleet(p, 1)
    fleet.reset(0, np.array([3.0, 4.0, -1.0]), 0.5)
    fleet.quaternion = quaternion_from_euler(np.array([[0.1, -0.1, 0.5]]))
    for _ in range(500):
        fleet.step(DT, np.full(1, 0.3 * p.weight), np.zeros((1, 3)))
    assert fleet.landed[0]
    assert fleet.position[0, 2] == 0.0
    np.testing.assert_array_equal(fleet.velocity[0], 0.0)
    np.testing.assert_allclose(fleet.euler()[0], [0.0, 0.0, 0.5], atol=1e-12)


def test_euler_kinematics_helpers_are_inverse() -> None:
    rng = np.random.default_rng(3)
    euler = rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi], size=(500, 3))
    euler_dot = rng.normal(size=(500, 3))
    rates = body_rates_from_euler_rates(euler, euler_dot)
    np.testing.assert_allclose(euler_rates_from_body_rates(euler, rates), euler_dot, atol=1e-9)
    w = euler_rate_matrix(euler)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", w, euler_dot), rates, atol=1e-12)


def test_euler_rates_match_numerical_derivative_along_trajectory() -> None:
    p = VehicleParams()
    fleet = airborne(p)
    fleet.rates = np.array([[1.0, -0.7, 0.5]])
    torque = np.array([[2e-3, 1e-3, -5e-4]])
    eulers, rates = [], []
    for _ in range(400):
        eulers.append(fleet.euler()[0])
        rates.append(fleet.euler_rates()[0])
        fleet.step(DT, np.full(1, p.weight), torque)
    eulers = np.unwrap(np.array(eulers), axis=0)
    rates = np.array(rates)
    numeric = (eulers[2:] - eulers[:-2]) / (2 * DT)
    assert np.abs(rates[1:-1]).max() > 0.5
    np.testing.assert_allclose(rates[1:-1], numeric, atol=2e-5)


def test_body_accel_from_euler_matches_numerical_derivative() -> None:
    t = np.linspace(0.0, 3.0, 3001)
    h = t[1] - t[0]
    eta = np.stack([0.4 * np.sin(1.3 * t), 0.3 * np.cos(0.9 * t), 0.5 * t + 0.2 * t**2], axis=1)
    eta_dot = np.stack([0.52 * np.cos(1.3 * t), -0.27 * np.sin(0.9 * t), 0.5 + 0.4 * t], axis=1)
    eta_ddot = np.stack(
        [-0.676 * np.sin(1.3 * t), -0.243 * np.cos(0.9 * t), np.full_like(t, 0.4)], axis=1
    )
    omega = body_rates_from_euler_rates(eta, eta_dot)
    numeric = (omega[2:] - omega[:-2]) / (2 * h)
    np.testing.assert_allclose(
        body_accel_from_euler(eta, eta_dot, eta_ddot)[1:-1], numeric, atol=1e-5
    )


def test_fleet_of_1000_equals_each_vehicle_alone() -> None:
    p = VehicleParams()
    n = 1000
    rng = np.random.default_rng(4)
    fleet = Fleet(p, n)
    pos = rng.uniform([-50, -50, -3], [50, 50, 0.2], size=(n, 3))  # some on the ground
    fleet.reset(slice(None), pos, rng.uniform(-np.pi, np.pi, n))
    airborne_now = pos[:, 2] < 0
    fleet.velocity[airborne_now] = rng.normal(size=(airborne_now.sum(), 3))
    fleet.quaternion = quaternion_from_euler(rng.uniform(-0.5, 0.5, size=(n, 3)))
    fleet.rates = rng.normal(size=(n, 3))
    fleet.external_force = rng.normal(scale=0.2, size=(n, 3))
    thrust = rng.uniform(0.0, 1.1, n) * p.max_thrust
    torque = rng.normal(scale=0.05, size=(n, 3))
    start = fleet._state.copy()
    steps = 10
    for _ in range(steps):
        fleet.step(DT, thrust, torque)
    for i in range(n):
        alone = Fleet(p, 1)
        alone._state[:] = start[i]
        alone.external_force[:] = fleet.external_force[i]
        for _ in range(steps):
            alone.step(DT, thrust[i : i + 1], torque[i : i + 1])
        np.testing.assert_allclose(alone._state[0], fleet._state[i], rtol=0, atol=1e-12)
        assert alone.landed[0] == fleet.landed[i]
        np.testing.assert_allclose(alone.specific_force[0], fleet.specific_force[i], atol=1e-12)
    assert 0 < fleet.landed.sum() < n  # the sample really mixed ground and air


def test_stepping_1000_costs_far_less_than_1000_steps_of_one() -> None:
    p = VehicleParams()

    def seconds_per_step(n: int) -> float:
        fleet = Fleet(p, n)
        fleet.reset(slice(None), np.array([0.0, 0.0, -10.0]), 0.0)
        thrust, torque = np.full(n, p.weight), np.zeros((n, 3))
        fleet.step(DT, thrust, torque)
        t0 = time.perf_counter()
        for _ in range(50):
            fleet.step(DT, thrust, torque)
        return (time.perf_counter() - t0) / 50

    one, thousand = seconds_per_step(1), seconds_per_step(1000)
    # A per-vehicle loop would cost about 1000x; the array step costs a few x.
    assert thousand < 100 * one
