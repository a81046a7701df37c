"""The station's plausibility checks (gcs.link.guard) on hand-made messages."""

from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as M

from gcs.link.guard import MAX_POSITION_M, StampWindow, TelemetryGuard


def position(ms: int, x: float = 1.0, vz: float = 0.0) -> M.MAVLink_local_position_ned_message:
    return M.MAVLink_local_position_ned_message(ms, x, 2.0, -3.0, 0.0, 0.0, vz)


def test_non_finite_and_huge_values_are_refused_and_named() -> None:
    guard = TelemetryGuard()
    assert guard.admit("LOCAL_POSITION_NED", position(100))
    for bad in (math.nan, math.inf, -math.inf, 1.01 * MAX_POSITION_M):
        assert not guard.admit("LOCAL_POSITION_NED", position(120, x=bad))
        assert guard.last_reason.startswith("LOCAL_POSITION_NED.x ")
    assert not guard.admit("LOCAL_POSITION_NED", position(140, vz=2e3))
    att = M.MAVLink_attitude_message(140, 0.1, 7.0, 0.0, 0.0, 0.0, 0.0)  # pitch > 2 pi
    assert not guard.admit("ATTITUDE", att)
    assert guard.admit("LOCAL_POSITION_NED", position(160, x=0.999 * MAX_POSITION_M))
    assert guard.admit("HEARTBEAT", M.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3))


def test_a_lone_leap_is_refused_a_confirmed_one_taken() -> None:
    w = StampWindow(1000.0)  # ms
    assert w.admit(5_000)  # the first stamp of a stream is taken
    assert w.admit(5_020) and w.admit(6_020)  # exactly the leap: taken
    assert w.admit(6_000)  # older: not this window's concern (the station drops it)
    assert not w.admit(10**9)  # a forged stamp, 11 days ahead
    assert w.admit(6_040) and w.last == 6_040  # genuine samples go on as before
    assert not w.admit(9_000)  # the vehicle's clock jumped 3 s (a stall) ...
    assert w.admit(9_020) and w.last == 9_020  # ... and the next sample confirms it
    assert not w.admit(2**32 - 1) and not w.admit(2**31)  # two forgeries do not agree


def test_stamps_are_per_stream_and_in_their_own_units() -> None:
    guard = TelemetryGuard(max_leap_s=1.0)
    imu = M.MAVLink_highres_imu_message(5_000_000, 0, 0, -9.8, 0, 0, 0, 0, 0, 0, 1013, 0, 0,
                                        20, 0, 0)
    assert guard.admit("HIGHRES_IMU", imu)
    imu.time_usec = 5_900_000  # 0.9 s on: taken
    assert guard.admit("HIGHRES_IMU", imu)
    imu.time_usec = 7_000_000  # 1.1 s on: a leap
    assert not guard.admit("HIGHRES_IMU", imu)
    assert guard.admit("LOCAL_POSITION_NED", position(100_000))  # another stream

