"""The velocity observer (gcs.estimation.velocity_observer): what it follows, what it filters,
its bias from a biased accelerometer, its restarts, and when a mission turns it on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.api import Mission
from gcs.estimation.velocity_observer import DAMPING, VelocityObserver

RATE_HZ = 50.0


def _lemniscate(t: np.ndarray, period: float = 60.0) -> tuple[np.ndarray, ...]:
    """Position, velocity and acceleration (N, 3) of the ArduPilot mission's lemniscate."""
    w = 2.0 * math.pi / period
    c1, s1, c2, s2 = np.cos(w * t), np.sin(w * t), np.cos(2 * w * t), np.sin(2 * w * t)
    zero = np.zeros_like(t)
    p = np.stack([4.0 * c1, 2.0 * s2, zero + 2.5], 1)
    v = np.stack([-4.0 * w * s1, 4.0 * w * c2, zero], 1)
    a = np.stack([-4.0 * w * w * c1, -8.0 * w * w * s2, zero], 1)
    return p, v, a


def _fly(observer: VelocityObserver, t: np.ndarray, p: np.ndarray, reported: np.ndarray,
         a: np.ndarray) -> np.ndarray:
    """The observer fed one sample at a time, one row; (N, 2) its velocity after each."""
    out = np.empty((len(t), 2))
    for k in range(len(t)):
        out[k] = observer.update(t[k:k + 1], p[k:k + 1], reported[k:k + 1], a[k:k + 1])[0]
    return out


def test_it_follows_the_true_velocity_whatever_the_reported_one_says() -> None:
    """Jittered sample times, an exact accelerometer and a reported velocity 3.6 % small and
    0.15 s ahead (ArduCopter's): the observed velocity is the true one to 0.1 mm/s."""
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.015, 0.025, 3000))
    p, v, a = _lemniscate(t)
    _, v_ahead, _ = _lemniscate(t + 0.15)
    got = _fly(VelocityObserver(1, 2.0), t, p, 0.964 * v_ahead, a)
    settled = t > t[0] + 2.0
    error = np.abs(got[settled] - v[settled, :2]).max()
    reported_error = np.abs(0.964 * v_ahead - v)[settled, :2].max()
    print(f"\nobserved - true max {1e3 * error:.4f} mm/s, "
          f"reported - true {1e3 * reported_error:.1f}")
    assert error < 1e-4
    assert reported_error > 0.01


def test_position_noise_is_filtered_and_a_biased_accelerometer_gives_its_steady_error() -> None:
    """White position noise (5 mm) leaves the velocity a fifth as noisy as the difference
    quotient's; a constant accelerometer bias b leaves a steady velocity error: 2 zeta b / w
    in continuous time (e_p = b / k2, e_v = k1 e_p), less b h / 2 sampled at spacing h (the
    predicted position error is b / k2, the corrected velocity k1 b / k2 - b h / 2)."""
    rng = np.random.default_rng(2)
    n, f_hz = 3000, 2.0
    t = np.arange(n) / RATE_HZ
    noise = rng.normal(0.0, 0.005, (n, 3))
    still = np.zeros((n, 3))
    got = _fly(VelocityObserver(1, f_hz), t, noise, still, still)
    quotient = np.diff(noise[:, 0]) * RATE_HZ
    ratio = got[100:, 0].std() / quotient.std()
    print(f"\nobserved velocity noise / difference quotient's: {ratio:.3f}")
    assert ratio < 0.2

    bias = 0.05  # m/s^2
    got = _fly(VelocityObserver(1, f_hz), t, still, still, still + bias)
    w = 2.0 * math.pi * f_hz
    continuous = 2.0 * DAMPING * bias / w
    expected = continuous - bias / RATE_HZ / 2.0
    print(f"steady velocity error {got[-1, 0]:.6f} m/s, sampled {expected:.6f}, "
          f"continuous {continuous:.6f}")
    assert got[-1, 0] == pytest.approx(expected, rel=1e-6)


def test_it_starts_at_the_report_after_a_gap_and_ignores_repeats() -> None:
    """A first sample and one after a gap longer than 0.25 s take the reported velocity; a
    sample no newer than the last changes nothing; without an accelerometer (NaN) a constant
    velocity is followed exactly."""
    obs = VelocityObserver(2, 2.0)
    nan = np.full((2, 3), np.nan)
    v = np.array([[1.0, -0.5, 0.0], [0.2, 0.3, 0.0]])
    for k in range(50):
        t = np.full(2, k / RATE_HZ)
        got = obs.update(t, v * t[:, None], v, nan).copy()
    np.testing.assert_allclose(got, v[:, :2], atol=1e-12)
    again = obs.update(t, v * t[:, None] + 1.0, v * 9.0, nan)
    np.testing.assert_array_equal(again, got)
    later = np.full(2, t[0] + 0.3)
    restarted = obs.update(later, v * 5.0, -v, nan)
    np.testing.assert_array_equal(restarted, -v[:, :2])


@pytest.mark.parametrize(("autopilot", "velocity", "expected"), [
    ("ardupilot", "auto", 2.0), ("px4", "auto", None), ("ardupilot", "reported", None),
    ("px4", "observer", 2.0)])
def test_a_mission_observes_the_velocity_on_ardupilot_unless_told(
        autopilot: str, velocity: str, expected: float | None) -> None:
    mission = Mission.example("paper_lemniscate").with_changes(
        {"autopilot": autopilot, "estimation.velocity": velocity, "clock.mode": "realtime"})
    assert mission.model.velocity_hz() == expected


def test_a_bad_velocity_setting_is_one_line() -> None:
    from gcs.mission.loading import MissionError
    with pytest.raises(MissionError, match=r"estimation\.velocity"):
        Mission.example("paper_lemniscate").with_changes({"estimation.velocity": "gps"})
