"""The compiled physics path flies the same flight as the numpy reference implementation."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from vehicle_sim.batch import BatchPhysics
from vehicle_sim.body import VehicleParams
from vehicle_sim.dynamics import quaternion_from_euler


def _stream(t: float, i: int) -> tuple[np.ndarray, np.ndarray, float]:
    """A smooth attitude stream (q, body rates FRD, thrust) different for each vehicle."""
    w = 0.5 + 0.2 * i
    roll, pitch, yaw = 0.15 * math.sin(w * t), 0.1 * math.cos(1.3 * w * t), 0.3 * t + i
    rates = np.array([0.15 * w * math.cos(w * t), -0.13 * w * math.sin(1.3 * w * t), 0.3])
    q = quaternion_from_euler(np.array([roll, pitch, yaw]))
    return q, rates, 0.52 + 0.05 * math.sin(t + i)


def _make(n: int) -> BatchPhysics:
    b = BatchPhysics(VehicleParams(), n, 500)
    for i in range(n):
        b.fleet.reset(i, np.array([i, -i, 0.0]), 0.3 * i)
    b.flies_setpoints[:] = True
    if n > 1:
        b.flies_setpoints[n - 1] = False  # one vehicle stays unpowered on the ground
    b.kp[:] = [2.0, 2.5, 2.0]
    b.kd[:] = [3.0, 3.0, 3.5]
    b.rebuild_controllers()
    return b


def _fly_both(reference: BatchPhysics, fast: BatchPhysics, samples: int,
              at: Callable[[int, BatchPhysics], None] | None = None) -> None:
    """``samples`` samples of the 50 Hz stream (`_stream`), 10 physics steps each: the
    reference by `BatchPhysics.step`, ``fast`` by `BatchPhysics.step_many`; ``at(sample, b)``
    changes both the same way before a sample's steps."""
    n = reference.n
    for sample in range(samples):
        t = sample * 0.02
        for b in (reference, fast):
            for i in range(n):
                q, rates, thrust = _stream(t, i)
                b.setpoints.update(i, t, q, rates, thrust)
            if at is not None:
                at(sample, b)
        for step in range(10):
            reference.step(sample * 10 + step)
        fast.step_many(sample * 10, 10)


@pytest.mark.parametrize("n", [1, 4])
@pytest.mark.parametrize("on_estimate", [False, True])
def test_kernel_matches_the_numpy_step(n: int, on_estimate: bool) -> None:
    """Also with the attitude loops closed on an estimate off the truth (a different
    rotation for every vehicle, a few degrees, which moves the flight by metres)."""
    reference, fast = _make(n), _make(n)
    if on_estimate:
        error = np.radians([[3.0, -2.0, 5.0], [-1.0, 4.0, 0.0], [0.5, 0.5, -3.0],
                            [2.0, 2.0, 2.0]])[:n]
        for b in (reference, fast):
            b.estimate_error = error
    _fly_both(reference, fast, 150)  # 3 s of a 50 Hz stream
    ref, got = reference.fleet, fast.fleet
    flying = 1 if n == 1 else n - 1
    assert not ref.landed[:flying].any()
    assert n == 1 or ref.landed[n - 1]
    assert np.max(np.abs(got.position - ref.position)) < 1e-9
    assert np.max(np.abs(got.velocity - ref.velocity)) < 1e-9
    assert np.max(np.abs(got.quaternion - ref.quaternion)) < 1e-9
    assert np.max(np.abs(got.rates - ref.rates)) < 1e-9
    assert np.array_equal(got.landed, ref.landed)
    assert np.max(np.abs(got.specific_force - ref.specific_force)) < 1e-9
    assert np.max(np.abs(fast.command.eta - reference.command.eta)) < 1e-9
    # and it really flew: a climb of metres, tilts of a tenth of a radian
    assert -ref.position[0, 2] > 1.0
    if on_estimate:  # and the estimate's error moved it (compare with it on the truth)
        plain = _make(n)
        k = 0
        for sample in range(150):
            for i in range(n):
                plain.setpoints.update(i, sample * 0.02, *_stream(sample * 0.02, i))
            plain.step_many(k, 10)
            k += 10
        assert np.max(np.abs(plain.fleet.position - ref.position)) > 0.05


def test_kernel_falls_back_for_modes_it_does_not_cover() -> None:
    """A vehicle in hold (or with the rate PID) makes step_many take the numpy path."""
    reference, fast = _make(2), _make(2)
    for b in (reference, fast):
        b.use_pid[0] = True
        b.flies_setpoints[1] = True
    _fly_both(reference, fast, 50)
    assert np.array_equal(fast.fleet.position, reference.fleet.position)


def test_telemetry_conversions_equal_scipy() -> None:
    """ATTITUDE's angles, HIGHRES_IMU's field and ATTITUDE_TARGET's quaternion and rates from
    the compiled conversions equal scipy's and dynamics' (unwrapped yaws, any quaternion
    norm, +0.0 for a level attitude as scipy gives)."""
    from scipy.spatial.transform import Rotation

    from vehicle_sim.dynamics import body_rates_from_euler_rates
    from vehicle_sim.telemetry_kernel import attitude_telemetry, target_telemetry

    rng = np.random.default_rng(11)
    q = np.vstack([rng.normal(size=(2000, 4)), [[0.8, 0.0, 0.0, 0.6], [1.0, 0.0, 0.0, 0.0]]])
    field = np.array([0.216, 0.011, 0.425])
    got = attitude_telemetry(q, field)
    rot = Rotation.from_quat(q, scalar_first=True)
    assert np.max(np.abs(got[:, :3] - rot.as_euler("ZYX")[:, ::-1])) < 1e-12
    assert np.max(np.abs(got[:, 3:] - rot.apply(field, inverse=True))) < 1e-14
    assert not np.signbit(got[-2:, :2]).any()  # level: roll and pitch +0.0, not -0.0
    eta = np.column_stack([rng.uniform(-1, 1, 2000), rng.uniform(-1.5, 1.5, 2000),
                           rng.uniform(-12, 12, 2000)])
    eta_dot = rng.normal(size=(2000, 3))
    target = target_telemetry(eta, eta_dot)
    expected_q = Rotation.from_euler("ZYX", eta[:, ::-1]).as_quat(scalar_first=True)
    assert np.max(np.abs(target[:, :4] - expected_q)) < 1e-15
    assert np.max(np.abs(target[:, 4:] - body_rates_from_euler_rates(eta, eta_dot))) < 1e-14


def test_telemetry_geodesy_equals_the_origins_conversion() -> None:
    """GLOBAL_POSITION_INT's latitude, longitude (degE7) and altitude (mm) from the compiled
    pass are the integers the numpy conversion of the origins gives, kilometres around."""
    from vehicle_sim.clock import StepTime
    from vehicle_sim.origins import DEFAULT_HOME, VehicleOrigins
    from vehicle_sim.snapshot import CommandState, Snapshot

    rng = np.random.default_rng(2)
    n = 5000
    world = np.column_stack([rng.uniform(-3000, 3000, n), rng.uniform(-3000, 3000, n),
                             rng.uniform(-800, 0, n)])
    for home in (DEFAULT_HOME, (-33.9, 151.2, 20.0)):
        origins = VehicleOrigins(home, world, distinct=False)
        zeros = np.zeros((n, 3))
        snap = Snapshot(0, StepTime(500), world, zeros, np.tile([1.0, 0, 0, 0], (n, 1)), zeros,
                        zeros, np.zeros(n, bool), origins,
                        CommandState(zeros, zeros, np.zeros(n)))
        lat, lon, alt = origins.geodetic(world)
        expected = [(round(a * 1e7), round(b * 1e7), round(c * 1e3))
                    for a, b, c in zip(lat.tolist(), lon.tolist(), alt.tolist(), strict=True)]
        assert snap.geodetic == expected


def test_the_plain_form_flies_the_full_forms_flight_to_the_bit() -> None:
    """A fleet without the world's effects or a PX4 loop flies the kernel's plain form
    (None for them: compiled without their code); forced into the full form instead, with its
    flags off, the same 3 s give the same state, bit for bit. The world's effects, or one
    vehicle on PX4's loop, take the full form."""
    from vehicle_sim.kernel import advance
    from vehicle_sim.world import WorldConfig

    plain, full = _make(4), _make(4)
    assert not plain.full_step()
    full.full_step = lambda: True  # type: ignore[method-assign]
    for sample in range(150):
        t = sample * 0.02
        for b in (plain, full):
            for i in range(4):
                q, rates, thrust = _stream(t, i)
                b.setpoints.update(i, t, q, rates, thrust)
            b.step_many(sample * 10, 10)
    assert not plain.fleet.landed[:3].any()  # they flew
    for a, b in ((plain.fleet._state, full.fleet._state),
                 (plain.fleet.specific_force, full.fleet.specific_force),
                 (plain.fleet.thrust, full.fleet.thrust), (plain.fleet.torque, full.fleet.torque),
                 (plain.command.eta, full.command.eta)):
        assert np.array_equal(a, b)
    world_types = {str(sig[31]) for sig in advance.signatures}  # the world argument's types
    assert "none" in world_types and any("array" in w for w in world_types), world_types
    windy, px4 = _make(2), _make(2)
    windy.apply_world(WorldConfig(wind=(1.0, 0.0, 0.0), aerodynamics=True))
    px4.use_px4[1] = True
    assert windy.full_step() and px4.full_step()


def test_kernel_matches_the_numpy_step_in_wind_with_drag_and_motors() -> None:
    """The world model (turbulent wind, rotor and frame drag, rotor lag and saturation) flies
    the same in both paths."""
    from vehicle_sim.turbulence import Dryden
    from vehicle_sim.world import WorldConfig

    world = WorldConfig(wind=(2.0, -1.0, 0.0), turbulence=Dryden((1.0, 1.0, 0.5), (20, 20, 3)),
                        aerodynamics=True, motors=True, motor_time_constant=0.03, seed=3)
    reference, fast = _make(3), _make(3)
    for b in (reference, fast):
        b.apply_world(world)
    _fly_both(reference, fast, 100)
    ref, got = reference.fleet, fast.fleet
    assert not ref.landed[:2].any() and ref.landed[2]
    for a, b in ((got._state, ref._state), (got.rotors, ref.rotors),
                 (got.specific_force, ref.specific_force), (got.thrust, ref.thrust)):
        assert np.max(np.abs(a - b)) < 1e-9
    # the world acted: drag is felt in the accelerometer's body x/y, the rotors lag
    assert np.max(np.abs(ref.aero_force[:2])) > 0.05
    assert np.max(np.abs(ref.specific_force[:2, :2])) > 0.05


@pytest.mark.parametrize("on_estimate", [False, True])
def test_kernel_flies_px4s_attitude_loop_and_sih_drag_as_the_numpy_step(
    on_estimate: bool,
) -> None:
    """PX4's attitude and rate loops (SIM_ATT_MODE 2) on SIH's airframe with its linear drag
    (1 N s/m on 1 kg), two vehicles on them and one on the paper's loop, then a hold: the
    compiled step flies what the numpy step flies, integrators included, with the loops on
    the truth or on an estimate off it."""
    from vehicle_sim.body import rotor_limited_torque

    # missions/px4_standin.yaml's vehicle: SIH's quad-rotor
    params = VehicleParams(mass=1.0, inertia=(0.025, 0.025, 0.03), max_thrust=20.0,
                           max_torque=rotor_limited_torque(20.0, VehicleParams().arm_length),
                           drag=1.0)

    def make() -> BatchPhysics:
        b = BatchPhysics(params, 3, 500)
        for i in range(3):
            b.fleet.reset(i, np.array([i, -i, 0.0]), 0.3 * i)
        b.flies_setpoints[:] = True
        b.use_px4[:2] = True
        if on_estimate:
            b.estimate_error = np.radians([[2.0, -1.0, 3.0], [-1.0, 2.0, 0.0], [0.5, 0.5, -2.0]])
        return b

    reference, fast = make(), make()
    assert reference.params.drag > 0.0
    def hold_at_120(sample: int, b: BatchPhysics) -> None:
        if sample == 120:
            b.flies_setpoints[0] = False
            b.capture_hold(0, False)

    _fly_both(reference, fast, 150, hold_at_120)
    ref, got = reference.fleet, fast.fleet
    assert not ref.landed.any()
    for a, b in ((got._state, ref._state), (got.specific_force, ref.specific_force),
                 (got.thrust, ref.thrust), (got.torque, ref.torque),
                 (fast.px4_attitude._integral, reference.px4_attitude._integral)):
        assert np.max(np.abs(a - b)) < 1e-9
    # it flew PX4's loop, and the drag was felt: climbed metres, the accelerometer's body x/y
    assert -ref.position[:2, 2].min() > 1.0
    assert np.max(np.abs(ref.specific_force[:, :2])) > 0.05
    assert np.max(np.abs(reference.px4_attitude._integral)) > 1e-3
