"""Mission time (gcs.station.mission_time), with numbers: in real time a vehicle whose clock
stops for 0.3 s (a simulator held by a busy machine) keeps its samples on the station's
clock once its clock's window has passed, and the record is told; in lockstep t0 stays."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.control.laws import AgentState
from gcs.estimation.fleet_placement import FleetMeasurement
from gcs.estimation.placement import Measurement
from gcs.station.mission_time import MissionTime
from gcs.timing.deadlines import DRIFT_WINDOW_S, VehicleClock

ZERO = 100.0  # station s at which both vehicles' clocks read 0
DELAY = 0.004  # s down the link
START = 103.0  # station s of mission time 0


def _sample(stamp: float) -> Measurement:
    return Measurement(stamp, AgentState(np.zeros(3), np.zeros(3)), 0.0, 0.0)


def _fly(pause_at: float, pause: float, until: float) -> tuple[MissionTime, dict[int, float]]:
    """Vehicles 1 and 2 send a sample every 20 ms of their clocks from station time ZERO;
    vehicle 1's clock stops for ``pause`` s at station time ``pause_at``. Mission time starts
    at START; returns it after station time ``until`` with each vehicle's last stamp."""
    clocks = {1: VehicleClock(), 2: VehicleClock()}
    mt = MissionTime()
    stamps = {1: 0.0, 2: 0.0}
    started = False
    for k in range(1, round((until - ZERO) / 0.02) + 1):
        now = ZERO + 0.02 * k
        if not started and now >= START:
            mt.start_realtime([1, 2], clocks, START)
            started = True
        for sysid, clock in clocks.items():
            held = pause if sysid == 1 and now >= pause_at + pause else 0.0
            if sysid == 1 and pause_at <= now < pause_at + pause:
                continue  # its simulator is held: no sample, its clock stands still
            stamps[sysid] = round(now - ZERO - held, 6)
            clock.observe(stamps[sysid], now + DELAY)
    return mt, stamps


def test_a_clock_held_for_0_3_s_is_back_on_the_station_clock_after_its_window() -> None:
    mt, stamps = _fly(pause_at=105.0, pause=0.3, until=105.3 + DRIFT_WINDOW_S + 0.1)
    fm = FleetMeasurement.from_measurements([1, 2], {s: _sample(t) for s, t in stamps.items()})
    rows = mt.rows(fm)
    # both samples were taken at the same station instant: the same mission time (that of
    # their fastest arrival, DELAY later), where a t0 kept from the start puts vehicle 1 0.3 s
    # back
    assert rows[1] == pytest.approx(105.3 + DRIFT_WINDOW_S + 0.1 + DELAY - START, abs=1e-6)
    assert rows[0] == pytest.approx(rows[1], abs=1e-6)
    assert mt.clock_steps() == pytest.approx({1: 0.3, 2: 0.0}, abs=1e-6)
    assert mt.step_lines() == ["vehicle 1: its clock is 0.30 s behind the station's since the "
                               "start (a simulator held or slow): mission time follows it"]
    assert mt.step_lines() == []  # said once


def test_within_its_window_the_held_clock_is_still_where_it_was() -> None:
    """The clock's offset is the fastest arrival of the last 2 s: until the samples before
    the pause have left it, vehicle 1 reads 0.3 s behind (its telemetry as 0.3 s old)."""
    mt, stamps = _fly(pause_at=105.0, pause=0.3, until=106.0)
    fm = FleetMeasurement.from_measurements([1, 2], {s: _sample(t) for s, t in stamps.items()})
    rows = mt.rows(fm)
    assert rows[1] - rows[0] == pytest.approx(0.3, abs=1e-6)
    assert mt.step_lines() == []


def test_lockstep_keeps_the_first_samples_t0() -> None:
    mt = MissionTime()
    mt.start_lockstep({1: _sample(2.0), 2: _sample(5.0)})
    fm = FleetMeasurement.from_measurements([1, 2], {1: _sample(3.5), 2: _sample(6.5)})
    np.testing.assert_array_equal(mt.rows(fm), [1.5, 1.5])
    assert mt.clock_steps() == {} and mt.step_lines() == []


def test_the_ticks_mission_time_never_goes_back_when_a_faster_sample_moves_t0() -> None:
    """Samples 30 ms down the link, then one that took 5 ms: the clock's offset moves 25 ms
    and that sample's own mission time is 5 ms before the previous one's; the tick's time
    (`advance`) stays where it was instead."""
    clock = VehicleClock()
    mt = MissionTime()
    raw, ticks = [], []
    for k in range(1, 201):
        stamp = 0.02 * k
        clock.observe(stamp, ZERO + stamp + (0.005 if k == 150 else 0.03))
        if k == 50:
            mt.start_realtime([1], {1: clock}, ZERO + stamp + 0.03)
        if k > 50:
            raw.append(mt.of(1, _sample(stamp)))
            mt.advance(raw[-1])
            ticks.append(mt.now)
    steps = np.diff(raw)
    assert steps.min() == pytest.approx(0.02 - 0.025, abs=1e-9)  # back 5 ms at the fast one
    assert np.diff(ticks).min() >= 0.0
    assert ticks[-1] == pytest.approx(raw[-1], abs=1e-9)  # and it goes on from there
