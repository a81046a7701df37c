"""The station's clock and deadline measurements (gcs.timing.deadlines), the neighbour
extrapolation of
law (23) and the derivative estimators on real sample spacing, with numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.laws import AgentState, Differentiator, MeasuredDerivatives, NeighbourState
from gcs.timing.deadlines import (
    DRIFT_WINDOW_S,
    DeadlineMonitor,
    Histogram,
    SafetyLimits,
    TickSchedule,
    VehicleClock,
    aligned_start,
)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(1e-4, 10.0), min_size=50, max_size=2000))
def test_histogram_quantiles_within_its_resolution(values: list[float]) -> None:
    h = Histogram()
    for v in values:
        h.add(v)
    assert h.count == len(values)
    assert h.max == max(values)
    for q in (0.5, 0.99):
        # the value of rank q (n - 1), as the histogram defines it
        exact = sorted(values)[int(q * (len(values) - 1))]
        assert abs(h.quantile(q) - exact) <= 0.02 * exact + 1e-12


def test_histogram_memory_is_fixed_and_small_values_are_zero() -> None:
    h = Histogram()
    bins = len(h.bins)
    for k in range(100_000):
        h.add(1e-3 * (k % 97))
    assert len(h.bins) == bins < 1100
    h0 = Histogram()
    for _ in range(10):
        h0.add(0.0)
    assert h0.quantile(0.5) == 0.0
    assert Histogram().summary_ms() == {"p50": None, "p99": None, "max": None, "count": 0}


def test_tick_schedule_keeps_absolute_deadlines_and_skips_missed_ones() -> None:
    s = TickSchedule(0.02, start=100.0)
    s.end()  # tick 0 done
    assert s.deadline() == pytest.approx(100.02)
    late, missed = s.begin(100.021)  # 1 ms late: no deadline overrun
    assert (late, missed) == (pytest.approx(0.001), 0)
    s.end()
    late, missed = s.begin(100.105)  # tick 2 due at 100.04: 65 ms late overran 3 deadlines
    assert missed == 3 and s.k == 5
    assert late == pytest.approx(0.005)  # tick 5, due at 100.10, is 5 ms late
    s.end()
    assert s.deadline() == pytest.approx(100.12)  # no drift from the late tick


def test_vehicle_clock_age_from_the_fastest_arrival() -> None:
    """Vehicle time 0 is at station time 50 s; samples arrive 1..5 ms after they are taken,
    at speed-up 2 (vehicle time runs twice as fast)."""
    clock = VehicleClock(speed=2.0)
    assert clock.age(0.0, 0.0) == math.inf
    for k, delay in enumerate([0.005, 0.001, 0.003]):
        vt = 0.04 * k
        clock.observe(vt, 50.0 + vt / 2.0 + delay)
    assert clock.zero == pytest.approx(50.001)
    # the sample taken at vehicle 0.08 s, looked at 10 station ms after its best arrival
    assert clock.age(0.08, 50.0 + 0.04 + 0.001 + 0.010) == pytest.approx(0.020)
    assert clock.station_time(0.08) == pytest.approx(50.041)
    assert clock.vehicle_time(50.041) == pytest.approx(0.08)


def test_aligned_start_puts_ticks_just_after_the_arrivals() -> None:
    start = aligned_start(sample_arrival=10.0003, period=0.02, now=11.0101)
    tick1 = start + 0.02
    assert tick1 >= 11.0101
    assert tick1 - 11.0101 < 0.02
    assert ((tick1 - 10.0003) / 0.02) % 1 == pytest.approx(0.1, abs=1e-6)  # 2 ms of 20


def test_monitor_stops_on_stale_telemetry_only_after_the_grace_period() -> None:
    mon = DeadlineMonitor(50.0, 1.0, SafetyLimits(0.06, 0.5, 0.2))
    t = 0.0
    for _ in range(20):  # fresh telemetry
        t += 0.02
        mon.tick(0.0, 0)
        ages = {1: 0.002, 2: 0.003}
        mon.telemetry(ages, t)
        assert mon.verdict(t, ages) is None
    stale_from = t
    reason = None
    while reason is None and t < 5.0:
        t += 0.02
        mon.tick(0.0, 0)
        ages = {1: 0.002, 2: 0.003 + t - stale_from}  # vehicle 2 stopped sending
        mon.telemetry(ages, t)
        reason = mon.verdict(t, ages)
    assert reason is not None and "vehicle 2" in reason and "vehicle 1" not in reason
    # the age crossed 60 ms 57 ms after the stop; then 0.5 s of grace
    assert t - stale_from == pytest.approx(0.057 + 0.5, abs=0.021)
    summary = mon.summary()
    assert summary["ticks"] == mon.ticks
    assert summary["max_telemetry_age_ms_per_vehicle"]["2"] > 500


def test_monitor_stops_when_ticks_are_missed_for_a_while() -> None:
    mon = DeadlineMonitor(50.0, 1.0, SafetyLimits(0.06, 0.5, 0.2))
    ages = {1: 0.0}
    # a single 100 ms stall (5 deadlines of 100 in the 2 s window) is not "falling behind"
    for k in range(200):
        mon.tick(0.1 if k == 150 else 0.0, 5 if k == 150 else 0)
        assert mon.verdict(0.02 * k, ages) is None
    # every 3rd deadline missed (33 ticks/s of 50) is
    reason = None
    for k in range(200):
        mon.tick(0.021, 1 if k % 2 else 0)
        reason = reason or mon.verdict(0.0, ages)
    assert reason is not None and "falls behind" in reason
    assert mon.missed_ticks == 5 + 100


def cubic_neighbour(t: float) -> NeighbourState:
    """A neighbour on a cubic in time (position and yaw), so Taylor to third order is exact."""
    c = np.array([[0.3, -1.0, 2.0], [0.5, 0.2, -0.1], [0.4, -0.3, 0.05], [0.6, 0.1, -0.2]])
    p = c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3
    v = c[1] + 2 * c[2] * t + 3 * c[3] * t**2
    a = 2 * c[2] + 6 * c[3] * t
    j = 6 * c[3]
    y = (0.1, 0.7, -0.2, 0.05)
    yaw = y[0] + y[1] * t + y[2] * t**2 + y[3] * t**3
    yaw1 = y[1] + 2 * y[2] * t + 3 * y[3] * t**2
    yaw2 = 2 * y[2] + 6 * y[3] * t
    return NeighbourState(AgentState(p, v, yaw, yaw1, a), a, j, yaw2, 6 * y[3])


@pytest.mark.parametrize("dt", [-0.033, -0.01, 0.004, 0.02, 0.05])
def test_neighbour_at_another_time_is_exact_on_a_cubic(dt: float) -> None:
    t0 = 1.3
    moved = cubic_neighbour(t0).at(dt)
    truth = cubic_neighbour(t0 + dt)
    for got, want in [(moved.state.position, truth.state.position),
                      (moved.state.velocity, truth.state.velocity),
                      (moved.acceleration, truth.acceleration),
                      (moved.state.acceleration, truth.state.acceleration)]:
        np.testing.assert_allclose(got, want, atol=1e-12)
    assert moved.state.yaw == pytest.approx(truth.state.yaw, abs=1e-12)
    assert moved.state.yaw_rate == pytest.approx(truth.state.yaw_rate, abs=1e-12)
    assert moved.yaw_acceleration == pytest.approx(truth.yaw_acceleration, abs=1e-12)


def test_neighbour_at_zero_is_itself() -> None:
    nb = cubic_neighbour(0.5)
    assert nb.at(0.0) is nb


def test_neighbour_at_on_the_lemniscate_leaves_micrometres() -> None:
    """The paper's m(t) over 33 ms (a 30 Hz sample period): third-order extrapolation errs by
    well under a micrometre, where using the old sample as is errs by up to 2.5 cm."""
    from gcs.control.trajectory import make_trajectory

    m = make_trajectory("lemniscate", amplitude_x=3.0, amplitude_y=1.5, altitude=1.5,
                        period=50.0)
    worst_moved, worst_held = 0.0, 0.0
    for t in np.linspace(0.0, 50.0, 101):
        s = m.sample(t)
        nb = NeighbourState(AgentState(s.position, s.velocity, s.yaw, s.yaw_rate),
                            s.acceleration, s.jerk, s.yaw_acceleration, s.yaw_jerk)
        later = m.sample(t + 0.033)
        worst_moved = max(worst_moved, float(np.linalg.norm(nb.at(0.033).state.position
                                                            - later.position)))
        worst_held = max(worst_held, float(np.linalg.norm(s.position - later.position)))
    print("lemniscate, 33 ms: extrapolated", worst_moved, "m; held", worst_held, "m")
    assert worst_moved < 1e-6
    assert worst_held > 0.01


def test_differentiator_uses_the_real_spacing_and_skips_repeats() -> None:
    """A ramp of slope 2 sampled at irregular spacing (30 Hz with jitter, one repeat): the
    derivative converges to 2 and a repeated sample changes nothing."""
    d = Differentiator(dt=0.02, tau=0.05)
    rng = np.random.default_rng(1)
    t = 0.0
    d.update(0.0)
    for _ in range(200):
        step = 1.0 / 30.0 + rng.uniform(-0.005, 0.005)
        t += step
        value = float(d.update(2.0 * t, step))
        assert float(d.update(2.0 * t, 0.0)) == value  # the same sample again
    assert value == pytest.approx(2.0, rel=1e-6)
    # fed as if 20 ms apart (the fixed step), the same samples say 2 * 33/20
    d_fixed = Differentiator(dt=0.02, tau=0.05)
    t = 0.0
    for _ in range(200):
        t += 1.0 / 30.0
        fixed = float(d_fixed.update(2.0 * t))
    assert fixed == pytest.approx(2.0 * (1.0 / 30.0) / 0.02, rel=1e-6)


def test_measured_derivatives_take_the_spacing() -> None:
    md = MeasuredDerivatives(dt=0.02, tau=0.05)
    t = 0.0
    for _ in range(300):
        t += 1.0 / 30.0
        nb = md.update(AgentState(np.zeros(3), np.array([3.0 * t, 0.0, -t]), 0.0, 0.5 * t),
                       1.0 / 30.0)
    np.testing.assert_allclose(nb.acceleration, [3.0, 0.0, -1.0], rtol=1e-6)
    assert nb.yaw_acceleration == pytest.approx(0.5, rel=1e-6)


def test_progress_line_says_when_the_station_falls_behind() -> None:
    import io

    from gcs.station.config import Progress
    from gcs.view.progress import ProgressLine

    out = io.StringIO()
    line = ProgressLine(100.0, out)
    line(Progress(0.0, 0.0, 0.01, "fly", 0, 0, 0.003, 0.06))
    line(Progress(1.0, 1.0, 0.01, "fly", 0, 0, 0.003, 0.06))  # on time: no line until 10 s
    line(Progress(2.0, 2.0, 0.01, "fly", 12, 3, 0.084, 0.06))  # behind: a line at once
    line(Progress(2.5, 2.5, 0.01, "fly", 14, 3, 0.090, 0.06))  # at most one a second
    line(Progress(10.0, 10.0, 0.01, "fly", 14, 3, 0.003, 0.06))  # caught up
    lines = out.getvalue().splitlines()
    assert len(lines) == 3, lines
    assert "behind" not in lines[0]
    assert lines[1].endswith("behind: 12 late ticks, 3 missed, telemetry 84 ms old")
    assert lines[2].endswith("behind: 2 late ticks, telemetry 3 ms old")


def test_age_is_the_delay_beyond_the_fastest_sample() -> None:
    clock = VehicleClock()
    for k in range(100):  # 50 Hz, 2 ms latency
        clock.observe(0.02 * k, 10.0 + 0.02 * k + 0.002)
    # a sample taken at vehicle 2.0 s, used at station 12.047 s: 45 ms older than the fastest
    assert abs(clock.age(2.0, 12.047) - 0.045) < 1e-9


def test_a_drifting_vehicle_clock_does_not_age_its_telemetry() -> None:
    """PX4 SITL under load: its clock at 0.988 of the station's. 100 s of samples at 50 Hz,
    each 3 ms in flight: the age of a fresh sample stays within 1.2 % of the window (24 ms)
    instead of growing to 1.2 s."""
    clock = VehicleClock()
    rate = 0.988
    for k in range(5000):
        arrival = 0.02 * k + 0.003
        clock.observe(rate * 0.02 * k, arrival)
    age = clock.age(rate * 0.02 * 4999, 0.02 * 4999 + 0.003)
    print(f"age of a fresh sample after 100 s: {age * 1000:.1f} ms")
    assert 0.0 <= age <= (1 - rate) * DRIFT_WINDOW_S + 1e-9
