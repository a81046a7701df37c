"""VehicleClock: telemetry age from arrivals, with a vehicle clock that runs off the station's."""

from gcs.timing import DRIFT_WINDOW_S, VehicleClock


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
