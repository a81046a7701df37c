"""Station-side latency prediction (gcs.estimation.prediction), with numbers: a state on a known
trajectory carried by h matches the trajectory to second order; the horizon from known
stamps, link delays and round trips is the instant the setpoint arrives; the record's error
pass changes nothing the laws keep; the mission switch and vehicle_sim's SIM_SP_STAMP."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from gcs.control.fleet import FleetCommand, FleetState, FormationFleet
from gcs.control.laws import FollowerFormation, Gains, LeaderTracking
from gcs.control.trajectory import Lemniscate
from gcs.estimation.prediction import MAX_HORIZON_S, FleetPrediction, carry, horizon
from gcs.mission.loading import parse_mission
from gcs.sitl.vehicle_sim_params import sim_params as _sim_params
from gcs.timing.deadlines import VehicleClock
from gcs.timing.timesync import RoundTrip
from tests.helpers.flight import MISSIONS
from vehicle_sim.setpoints import setpoint_time


def _truth(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float,
                              float]:
    """A smooth path: position, velocity, acceleration, jerk (ENU, m...), yaw, its rate and
    acceleration at time t."""
    w = 1.3
    p = np.array([2.0 * math.sin(w * t), math.cos(2.0 * w * t), 1.5 + 0.2 * t**3])
    v = np.array([2.0 * w * math.cos(w * t), -2.0 * w * math.sin(2.0 * w * t), 0.6 * t**2])
    a = np.array([-2.0 * w**2 * math.sin(w * t), -4.0 * w**2 * math.cos(2.0 * w * t), 1.2 * t])
    j = np.array([-2.0 * w**3 * math.cos(w * t), 8.0 * w**3 * math.sin(2.0 * w * t), 1.2])
    yaw = 0.3 + 0.4 * t + 0.25 * t**2 + 0.1 * t**3
    return p, v, a, j, yaw, 0.4 + 0.5 * t + 0.3 * t**2, 0.5 + 0.6 * t


def _state(t: float) -> tuple[FleetState, np.ndarray, np.ndarray]:
    p, v, a, _, yaw, rate, yaw_acc = _truth(t)
    state = FleetState(p[None, :], v[None, :], np.array([yaw]), np.array([rate]), a[None, :])
    return state, a[None, :], np.array([yaw_acc])


def _snap(t: float) -> float:
    """|fourth derivative| of `_truth`'s position at t, m/s^4."""
    w = 1.3
    return float(np.hypot(2.0 * w**4 * math.sin(w * t), 16.0 * w**4 * math.cos(2.0 * w * t)))


@pytest.mark.parametrize("h", [0.02, 0.04, 0.08])
def test_a_carried_state_matches_its_trajectory_to_second_order(h: float) -> None:
    """The sample at t = 0.7 s carried h ahead with its own acceleration (no jerk) lands on
    the path within the third-order remainder |jerk| h^3 / 6 (velocity |jerk| h^2 / 2), and
    halving h divides the position error by 8 (velocity by 4): second order, nothing of first
    order left. At h = 40 ms the position is 0.18 mm off (2.7 mm without the acceleration),
    the velocity 14 mm/s, on a path at 3.0 m/s and 3.3 m/s^2."""
    t = 0.7
    state, a, yaw_acc = _state(t)
    errors = []
    for step in (h, h / 2.0):
        moved = carry(state, np.array([step]), a, yaw_acc)
        p, v, _, j, yaw, rate, _ = _truth(t + step)
        dp = float(np.linalg.norm(moved.position[0] - p))
        dv = float(np.linalg.norm(moved.velocity[0] - v))
        jerk = float(np.linalg.norm(j))
        assert dp <= 1.2 * jerk * step**3 / 6.0, (dp, jerk * step**3 / 6.0)
        assert dv <= 1.2 * jerk * step**2 / 2.0, (dv, jerk * step**2 / 2.0)
        np.testing.assert_array_equal(moved.acceleration, state.acceleration)  # no jerk given
        # the yaw's third derivative is 0.6 rad/s^3
        assert abs(moved.yaw[0] - yaw) <= 1.01 * 0.6 * step**3 / 6.0
        assert abs(moved.yaw_rate[0] - rate) <= 1.01 * 0.6 * step**2 / 2.0
        errors.append((dp, dv))
    (p1, v1), (p2, v2) = errors
    assert 6.0 < p1 / p2 < 10.0 and 3.0 < v1 / v2 < 5.0
    # without the acceleration the position is a h^2 / 2 off, 3 |a| / (|j| h) times more
    flat = carry(state, np.array([h]), np.zeros_like(a), np.zeros(1))
    assert np.linalg.norm(flat.position[0] - _truth(t + h)[0]) > 5.0 * errors[0][0]


def test_with_the_jerk_the_carry_is_third_order_and_moves_the_acceleration() -> None:
    """Given the path's jerk as well (the station gives the law's r'), 40 ms ahead: position
    within |snap| h^4 / 24 (1.4e-6 m here, 0.18 mm without the jerk), velocity within
    |snap| h^3 / 6, acceleration within |snap| h^2 / 2 of the path's at t + h, and halving h
    divides the position error by about 16."""
    t, h = 0.7, 0.04
    state, a, yaw_acc = _state(t)
    jerk = _truth(t)[3][None, :]
    errors = []
    for step in (h, h / 2.0):
        moved = carry(state, np.array([step]), a, yaw_acc, jerk)
        p, v, acc, *_ = _truth(t + step)
        bound = max(_snap(t), _snap(t + step))
        dp = float(np.linalg.norm(moved.position[0] - p))
        assert dp <= 1.2 * bound * step**4 / 24.0
        assert np.linalg.norm(moved.velocity[0] - v) <= bound * step**3 / 6.0
        assert np.linalg.norm(moved.acceleration[0] - acc) <= bound * step**2 / 2.0
        errors.append(dp)
    assert 12.0 < errors[0] / errors[1] < 20.0
    without = carry(state, np.array([h]), a, yaw_acc).position[0] - _truth(t + h)[0]
    assert errors[0] < 0.05 * float(np.linalg.norm(without))


def _clock_and_round_trips(d_down: float, d_up: float, zero: float, speed: float,
                           jitter: float = 0.0, seed: int = 0
                           ) -> tuple[VehicleClock, RoundTrip, float, float]:
    """A vehicle whose clock read 0 at station time ``zero`` sends positions every 20 ms of
    its time over a downlink of d_down (+ uniform jitter), and answers TIMESYNC once a second
    over d_up / d_down; returns (clock, round trips, the station time of the last arrival,
    the last sample's stamp in vehicle s)."""
    rng = np.random.default_rng(seed)
    clock, rt = VehicleClock(speed), RoundTrip()
    stamp = arrival = 0.0
    for k in range(1, 501):  # 10 vehicle s of samples
        stamp = 0.02 * k
        arrival = zero + stamp / speed + d_down + jitter * rng.uniform(-1.0, 1.0)
        clock.observe(stamp, arrival)
    for k in range(10):
        sent = zero + 0.5 + k
        ts1 = rt.request(sent)
        assert ts1 is not None
        back = (d_up + jitter * rng.uniform(-1.0, 1.0) + d_down
                + jitter * rng.uniform(-1.0, 1.0))
        rt.answer(ts1, ts1 * 1e-9 + back)
    return clock, rt, arrival, stamp


@pytest.mark.parametrize(("d_down", "d_up", "speed"), [(0.02, 0.02, 1.0), (0.005, 0.005, 1.0),
                                                      (0.02, 0.02, 2.0)])
def test_the_horizon_reaches_the_instant_the_setpoint_arrives(d_down: float, d_up: float,
                                                              speed: float) -> None:
    """Stamps of a known clock over a link of known delays: 3 ms after the sample arrived
    (the station's wait) the horizon is the sample's true age plus the uplink delay, so
    t_s + h is the vehicle's clock when the setpoint lands (to 1e-9 s): 20 ms each way is
    43 ms; half the round trip on top of the clock's age, which the offset estimate has
    already shortened by the fixed downlink delay, would be 20 ms short."""
    zero = 100.0
    clock, rt, arrival, stamp = _clock_and_round_trips(d_down, d_up, zero, speed)
    now = arrival + 0.003
    age = clock.age(stamp, now)
    assert age == pytest.approx(speed * 0.003, abs=1e-9)  # the fixed downlink is in the offset
    h = horizon(np.array([age]), np.array([rt.minimum]), np.array([rt.median]), speed)[0]
    lands = speed * (now + d_up - zero)  # the vehicle's clock when the setpoint arrives
    assert stamp + h == pytest.approx(lands, abs=1e-9)
    half = age + speed * rt.median / 2.0
    assert lands - (stamp + half) == pytest.approx(speed * d_down, abs=1e-9)


def test_the_horizon_over_a_jittery_link_is_right_within_the_jitter() -> None:
    """20 +/- 10 ms each way (uniform): the predicted instant is within 10 ms of the expected
    arrival of the setpoint (20 ms after it is sent), where no prediction is 43 ms off."""
    zero = 50.0
    clock, rt, arrival, stamp = _clock_and_round_trips(0.02, 0.02, zero, 1.0, jitter=0.01,
                                                       seed=4)
    now = arrival + 0.003
    h = horizon(np.array([clock.age(stamp, now)]), np.array([rt.minimum]),
                np.array([rt.median]))[0]
    expected = now + 0.02 - zero
    assert abs(stamp + h - expected) < 0.01
    assert expected - stamp > 0.04 - 0.011  # what is left uncompensated without it


def test_horizon_edges() -> None:
    """No round trip yet: the age alone; an unknown age (no clock): the cap; never below 0."""
    nan = math.nan
    h = horizon(np.array([0.012, math.inf, -0.001, 0.01]), np.array([nan, nan, 0.04, 0.4]),
                np.array([nan, nan, 0.04, 0.4]))
    np.testing.assert_allclose(h, [0.012, MAX_HORIZON_S, 0.039, MAX_HORIZON_S])


def test_fleet_prediction_uses_the_measured_acceleration_else_the_command() -> None:
    """Rows with a measured acceleration are carried with it, a row without (NaN) with the
    law's last r; both with the law's last r' as the jerk; the horizons (43 ms: 3 ms of wait
    and 20 ms each way) go to the summary's histogram."""
    zero = 10.0
    clock, rt, arrival, stamp = _clock_and_round_trips(0.02, 0.02, zero, 1.0)
    nan = math.nan
    state = FleetState(np.zeros((2, 3)), np.ones((2, 3)), np.zeros(2), np.zeros(2),
                       np.array([[1.0, 0.0, 0.0], [nan, nan, nan]]))
    r = np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    r_dot = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, 0.0]])
    z = np.zeros(2)
    last = FleetCommand(r, r_dot, z, z, z, z, np.zeros((2, 3)), np.zeros((2, 3)))
    pred = FleetPrediction()
    moved, h = pred.predict([1, 2], np.array([stamp, stamp]), state, arrival + 0.003,
                            {1: clock, 2: clock}, {1: rt, 2: rt}, last, np.zeros(2))
    np.testing.assert_allclose(h, [0.043, 0.043], atol=1e-9)
    hh = 0.043
    np.testing.assert_allclose(moved.position[0], [hh + hh**2 / 2, hh, hh + 3.0 * hh**3 / 6])
    np.testing.assert_allclose(moved.velocity[0], [1.0 + hh, 1.0, 1.0 + 3.0 * hh**2 / 2])
    np.testing.assert_allclose(moved.acceleration[0], [1.0, 0.0, 3.0 * hh])
    np.testing.assert_allclose(moved.position[1], [hh, hh + hh**2, hh])
    assert np.isnan(moved.acceleration[1]).all()
    assert pred.summary()["horizon_ms"]["count"] == 2  # type: ignore[index]


def test_the_record_pass_changes_nothing_the_laws_keep() -> None:
    """`FormationFleet.errors` on one state between two commands on another: the second
    command is what it would have been without it (integral, yaw memory, offered values),
    and the errors are those `command` gives for that state."""
    gains = Gains(kp=np.full(3, 1.0), kd=np.full(3, 1.0), ki=np.full(3, 0.3),
                  limit=np.full(3, 2.0), zone=np.full(3, 1.0))
    laws = {3: LeaderTracking(Lemniscate(3.0, 1.5, 1.5, 50.0), gains),
            1: FollowerFormation({3: np.array([-1.0, 1.0, 0.0])}, gains),
            2: FollowerFormation({1: np.array([0.0, -2.0, 0.0])}, gains)}
    rng = np.random.default_rng(2)

    def state() -> FleetState:
        return FleetState(3.0 + rng.normal(size=(3, 3)), rng.normal(size=(3, 3)),
                          rng.normal(size=3), rng.normal(size=3), rng.normal(size=(3, 3)))

    flown, seen = [state() for _ in range(3)], state()
    plain, checked = FormationFleet([3, 1, 2], laws), FormationFleet([3, 1, 2], laws)
    for k, s in enumerate(flown):
        times = np.full(3, 1.0 + 0.02 * k) + np.array([0.0, 0.004, -0.006])
        a = plain.command(float(times[0]), s, None, times)
        b = checked.command(float(times[0]), s, None, times)
        reference = copy.deepcopy(checked)
        error = checked.errors(float(times[0]) - 0.03, seen, None, times - 0.03)
        np.testing.assert_array_equal(
            error, reference.command(float(times[0]) - 0.03, seen, None, times - 0.03).error)
        for name in ("r", "r_dot", "yaw", "error"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(plain.integral.z, checked.integral.z)
    assert np.abs(plain.integral.z).max() > 0.0  # the integral did integrate


# -- the mission switch and vehicle_sim ----------------------------------------------------------

def _paper(**changes: object) -> dict:
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    data.update(changes)
    return data


def test_auto_predicts_unless_every_vehicle_honours_the_stamp() -> None:
    assert not parse_mission(_paper(), "paper").predicts()  # vehicle_sim compensates itself
    ignore = _paper(vehicle={"mass": 0.42, "setpoint_stamp": "ignore"})
    assert parse_mission(ignore, "ignore").predicts()
    assert _sim_params(parse_mission(ignore, "ignore"))["SIM_SP_STAMP"] == 0
    assert "SIM_SP_STAMP" not in _sim_params(parse_mission(_paper(), "paper"))
    by_param = _paper(vehicle={"params": {"SIM_SP_STAMP": 0}})
    assert parse_mission(by_param, "param").predicts()
    standin = _paper(vehicle={"attitude_loop": "px4"})
    assert parse_mission(standin, "standin").predicts()  # it holds each setpoint as sent
    assert parse_mission(_paper(vehicle={"simulator": "px4"}, clock={"mode": "realtime"}),
                         "px4").predicts()
    external = _paper(clock={"mode": "realtime"})
    external["vehicles"][0]["connection"] = "udpin:127.0.0.1:14541"
    assert parse_mission(external, "external").predicts()
    # YAML's bare on/off are booleans: taken as the words
    forced = _paper(estimation=yaml.safe_load("{predict: on}"))
    assert parse_mission(forced, "on").predicts()
    off = _paper(vehicle={"setpoint_stamp": "ignore"}, estimation=yaml.safe_load("{predict: off}"))
    assert not parse_mission(off, "off").predicts()


def test_sim_sp_stamp_zero_makes_every_setpoint_of_its_arrival() -> None:
    """SIM_SP_STAMP 0: a stamp of the vehicle's own clock 40 ms back is ignored (the arrival
    step is the setpoint's time, unstamped), as PX4 does; the parameter reaches the intake."""
    from vehicle_sim.batch import BatchPhysics
    from vehicle_sim.body import VehicleParams
    from vehicle_sim.param_effects import ParamEffects
    from vehicle_sim.param_table import ParamTable, default_specs

    assert setpoint_time(9_960, 4000, 400) == (9.96, True)
    assert setpoint_time(9_960, 4000, 400, use_stamp=False) == (10.0, False)
    base = VehicleParams()
    effects = ParamEffects(base, {"SIM_SP_STAMP": 0})
    physics = BatchPhysics(effects.vehicle, 2, 500)
    tables = [ParamTable(default_specs(base, i + 1)) for i in range(2)]
    for i, table in enumerate(tables):
        effects.attach(i, table, physics)
    assert physics.setpoints.use_stamp.tolist() == [False, False]
    assert tables[1].set("SIM_SP_STAMP", 1)
    assert physics.setpoints.use_stamp.tolist() == [False, True]
    assert not tables[0].set("SIM_SP_STAMP", 2)


# -- the carried jerk's loop -------------------------------------------------------------------

def _jerk_loop(monkeypatch: pytest.MonkeyPatch, blend: float, ticks: int) -> np.ndarray:
    """A leader at k_p = 10, k_d = 7 whose telemetry is past the horizon's cap (h = 0.25 s),
    one measured state and one reference instant held: the station's own loop, r' of one tick
    carried as the jerk of the next, alone. Every tick's r', (ticks, 3) m/s^3."""
    monkeypatch.setattr("gcs.estimation.prediction.JERK_BLEND", blend)
    gains = Gains(kp=np.full(3, 10.0), kd=np.full(3, 7.0))
    fleet = FormationFleet([1], {1: LeaderTracking(Lemniscate(3.0, 1.5, 1.5, 50.0), gains)})
    clock, rt, arrival, stamp = _clock_and_round_trips(0.02, 0.02, 10.0, 1.0)
    state = FleetState(np.array([[3.1, 0.05, 1.45]]), np.array([[0.2, 0.4, -0.1]]),
                       np.zeros(1), np.zeros(1), np.array([[0.3, -0.2, 0.1]]))
    pred, last, out = FleetPrediction(), None, []
    for _ in range(ticks):
        moved, h = pred.predict([1], np.array([stamp]), state, arrival + 1.0, {1: clock},
                                {1: rt}, last, np.zeros(1))
        assert h[0] == MAX_HORIZON_S
        last = fleet.command(2.0, moved, None, np.array([2.0]))
        out.append(last.r_dot[0].copy())
    return np.array(out)


def test_the_carried_jerk_settles_where_the_laws_own_r_dot_runs_away(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """With r' itself as the jerk (blend 1) the loop gain is g = k_d h + k_p h^2 / 2 = 2.06
    at the cap: r' alternates and doubles every tick (2^30 in 30 ticks). Blended by 0.5 the
    pole is 1 - 0.5 (1 + g) = -0.53: r' settles on the fixed point r'(j) = j to 1e-6."""
    g = 7.0 * MAX_HORIZON_S + 10.0 * MAX_HORIZON_S**2 / 2.0
    raw = _jerk_loop(monkeypatch, 1.0, 30)
    steps = np.diff(raw, axis=0)
    ratio = steps[1:, 0] / steps[:-1, 0]
    np.testing.assert_allclose(ratio[5:], -g, rtol=1e-6)
    assert np.abs(raw[-1]).max() > 1e6
    blended = _jerk_loop(monkeypatch, 0.5, 30)
    steps = np.diff(blended, axis=0)
    np.testing.assert_allclose(steps[6:, 0] / steps[5:-1, 0], 1.0 - 0.5 * (1.0 + g),
                               rtol=1e-6)
    assert np.abs(steps[-1]).max() < 1e-6
    assert np.abs(blended).max() < 10.0 * np.abs(blended[0]).max()


def test_rows_in_another_order_carry_neither_the_last_command_nor_its_jerk() -> None:
    """The graph flown again in another order (a vehicle not read until it answers): the
    first tick after carries no jerk and no commanded acceleration of another vehicle's row;
    the next blends from its own rows again."""
    clock, rt, arrival, stamp = _clock_and_round_trips(0.02, 0.02, 10.0, 1.0)
    nan = math.nan
    state = FleetState(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), np.zeros(2),
                       np.full((2, 3), nan))
    z = np.zeros(2)

    def command(r_dot_z: tuple[float, float]) -> FleetCommand:
        r = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
        r_dot = np.array([[0.0, 0.0, r_dot_z[0]], [0.0, 0.0, r_dot_z[1]]])
        return FleetCommand(r, r_dot, z, z, z, z, np.zeros((2, 3)), np.zeros((2, 3)))

    clocks, rts = {1: clock, 2: clock}, {1: rt, 2: rt}
    pred = FleetPrediction()
    pred.predict([1, 2], np.array([stamp, stamp]), state, arrival, clocks, rts, None, z)
    pred.predict([1, 2], np.array([stamp, stamp]), state, arrival, clocks, rts,
                 command((4.0, 8.0)), z)
    np.testing.assert_array_equal(pred.jerk, [[0.0, 0.0, 4.0], [0.0, 0.0, 8.0]])
    moved, _ = pred.predict([2, 1], np.array([stamp, stamp]), state, arrival, clocks, rts,
                            command((4.0, 8.0)), z)
    assert pred.jerk is None
    np.testing.assert_array_equal(moved.velocity, np.zeros((2, 3)))  # nothing carried
    pred.predict([2, 1], np.array([stamp, stamp]), state, arrival, clocks, rts,
                 command((6.0, 2.0)), z)
    np.testing.assert_array_equal(pred.jerk, [[0.0, 0.0, 6.0], [0.0, 0.0, 2.0]])
    pred.predict([2, 1], np.array([stamp, stamp]), state, arrival, clocks, rts,
                 command((8.0, 4.0)), z)
    np.testing.assert_array_equal(pred.jerk, [[0.0, 0.0, 7.0], [0.0, 0.0, 3.0]])
