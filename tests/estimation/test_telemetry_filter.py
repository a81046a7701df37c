"""The telemetry low-pass (gcs/estimation/telemetry_filter.py), measured against its transfer
function.

Sines at a fixed period give the attenuation and phase of H(z) = a / (1 - (1 - a) z^-1) and,
well below the sample rate, of the continuous 1 / (1 + j f / f_c); white noise leaves with
its variance times a / (2 - a); an irregularly sampled step reaches 1 - exp(-t / tau) whatever
the spacing; noisy specific force no longer biases the hover-thrust estimate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.fleet_mapping import FleetHoverThrust
from gcs.estimation.fleet_placement import FleetPlacement
from gcs.estimation.placement import GeodeticPoint, Placement
from gcs.estimation.telemetry_filter import LowPass, TelemetryFilter

T = 0.02  # the station's period at 50 Hz, s


def sine_response(lp: LowPass, f: float, periods: int = 40) -> complex:
    """Steady-state complex gain of the filter for a sine of f Hz sampled at T (fit of the
    last 20 periods after the transient)."""
    n = round(periods / (f * T))
    t = np.arange(n) * T
    x = np.sin(2.0 * math.pi * f * t)
    y = np.array([float(lp.update(np.array([v]), T)[0]) for v in x])
    keep = t >= t[-1] - 20.0 / f
    basis = np.column_stack([np.sin(2 * math.pi * f * t[keep]), np.cos(2 * math.pi * f * t[keep])])
    (s, c), *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    return complex(s, c)  # y = Im(H e^{jwt}): sin coefficient Re H, cos coefficient Im H


@pytest.mark.parametrize(("cutoff", "ratio"), [
    (c, r) for c in (2.0, 5.0, 10.0) for r in (0.2, 1.0, 2.0, 4.0) if c * r < 0.5 / T])
def test_attenuation_and_phase_are_the_transfer_functions(cutoff: float, ratio: float) -> None:
    f = ratio * cutoff
    got = sine_response(LowPass(cutoff), f)
    analytic = LowPass(cutoff).response(f, T)
    assert abs(got - analytic) < 1e-6
    continuous = abs(1.0 / (1.0 + 1j * ratio))
    if f <= 10.0:
        # well below the sample rate it is the continuous filter; the discretisation passes
        # a little more, by under 6 % of 2 pi f T (2.6 % at 5 Hz)
        assert 0.0 <= abs(got) / continuous - 1.0 < 0.06 * 2.0 * math.pi * f * T
    if ratio == 1.0 and cutoff <= 5.0:
        assert 20 * math.log10(abs(got)) == pytest.approx(-3.0, abs=0.5)  # the cut-off


def test_white_noise_variance_drops_by_a_over_2_minus_a() -> None:
    rng = np.random.default_rng(7)
    lp = LowPass(5.0)
    x = rng.normal(0.0, 1.0, (40_000, 3))
    y = np.array([lp.update(row, T).copy() for row in x])[100:]
    a = float(lp.gain(T))
    assert y.var(axis=0) == pytest.approx(np.full(3, a / (2.0 - a)), rel=0.05)
    assert a / (2.0 - a) == pytest.approx(0.305, abs=1e-3)  # 5 Hz at 50 Hz: sigma x 0.55


@settings(max_examples=50, deadline=None)
@given(spacing=st.lists(st.sampled_from([0.0, 0.004, 0.01, 0.02, 0.033, 0.1]), min_size=1,
                        max_size=60), cutoff=st.floats(0.5, 20.0))
def test_irregular_spacing_is_exact_for_a_held_step(spacing: list[float], cutoff: float
                                                    ) -> None:
    lp = LowPass(cutoff)
    lp.update(np.zeros(2), 0.0)
    for dt in spacing:
        y = lp.update(np.ones(2), dt)  # dt 0: a repeated sample, nothing moves
    expected = 1.0 - math.exp(-sum(spacing) / lp.tau)
    np.testing.assert_allclose(y, expected, rtol=1e-12, atol=1e-15)


def test_unknown_rows_pass_as_unknown_and_restart_at_their_next_sample() -> None:
    lp = LowPass(5.0)
    lp.update(np.array([[1.0, 1.0], [np.nan, np.nan]]), T)
    y = lp.update(np.array([[3.0, 3.0], [2.0, 2.0]]), np.array([T, T]))
    a = float(lp.gain(T))
    np.testing.assert_allclose(y, [[1.0 + 2.0 * a] * 2, [2.0, 2.0]])
    y = lp.update(np.array([[np.nan, np.nan], [4.0, 4.0]]), T)
    assert np.isnan(y[0]).all() and y[1] == pytest.approx(2.0 + 2.0 * a)
    with pytest.raises(ValueError, match="cut-off"):
        LowPass(0.0)


def telemetry(rng: np.random.Generator, n: int, sigma: float, time_ms: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LOCAL_POSITION_NED, ATTITUDE and HIGHRES_IMU rows of n hovering vehicles as they come
    off the wire (NED/FRD), the accelerometer with white noise sigma, m/s^2."""
    lp = np.zeros((n, 7))
    lp[:, 0] = time_ms
    lp[:, 3] = -1.5
    att = np.zeros((n, 6))
    att[:, 5] = time_ms
    imu = np.tile([0.0, 0.0, -9.81], (n, 1)) + rng.normal(0.0, sigma, (n, 3))
    return lp, att, imu


def test_noisy_imu_through_the_stations_decoding_is_filtered_and_the_hover_estimate_unbiased(
) -> None:
    """Hover, accelerometer noise 1.5 m/s^2 per axis: unfiltered, the measured acceleration
    keeps sigma; at 5 Hz its sigma drops to sqrt(a / (2 - a)) of it. The hover estimate is
    unbiased either way (its residual is linear in the specific force; a filtered ratio
    h g / f would be h sigma^2 / f^2 = +2.3 % high unfiltered)."""
    rng = np.random.default_rng(3)
    origin = GeodeticPoint(47.397742, 8.545594, 488.0)
    n, sigma, hover = 4, 1.5, 0.42
    placement = FleetPlacement(list(range(1, n + 1)),
                               {i: Placement(origin, origin) for i in range(1, n + 1)})
    filt = TelemetryFilter(5.0)
    raw_hover = FleetHoverThrust(np.full(n, hover))
    filtered_hover = FleetHoverThrust(np.full(n, hover))
    raw_acc, filtered_acc, raw_h, filtered_h = [], [], [], []
    for k in range(30_000):
        fm = placement.from_arrays(*telemetry(rng, n, sigma, 20 * k))
        ff = filt.apply(fm)
        np.testing.assert_array_equal(ff.state.position, fm.state.position)
        raw_acc.append(fm.state.acceleration.copy())
        filtered_acc.append(ff.state.acceleration.copy())
        thrust = np.full(n, hover)  # the thrust that holds the vehicle: f = g on average
        airborne = np.ones(n, dtype=bool)
        raw_hover.update(T, thrust, fm.specific_force_up, airborne)
        filtered_hover.update(T, thrust, ff.specific_force_up, airborne)
        if k >= 2000:  # the estimates' mean over 560 s: their own noise averages out
            raw_h.append(raw_hover.value.mean())
            filtered_h.append(filtered_hover.value.mean())
    raw_sd = np.std(np.array(raw_acc)[1000:], axis=0)
    filtered_sd = np.std(np.array(filtered_acc)[1000:], axis=0)
    a = float(LowPass(5.0).gain(T))
    np.testing.assert_allclose(raw_sd, sigma, rtol=0.03)
    np.testing.assert_allclose(filtered_sd / raw_sd, math.sqrt(a / (2.0 - a)), rtol=0.05)
    assert np.mean(raw_h) / hover - 1.0 == pytest.approx(0.0, abs=1e-3)
    assert np.mean(filtered_h) / hover - 1.0 == pytest.approx(0.0, abs=1e-3)


def test_complementary_filtering_keeps_the_command_and_the_steady_difference() -> None:
    """A fast manoeuvre (a 1 Hz, 2 m/s^2 sine of acceleration) flown with an attitude-lag
    offset that drifts slowly (0.3 m/s^2, 0.05 Hz) and noise: the plain 5 Hz low-pass lags
    the manoeuvre by tau (0.4 m/s^2 of error at the peaks); filtering around the command
    leaves only the filtered noise and the small lag of the slow offset."""
    rng = np.random.default_rng(11)
    origin = GeodeticPoint(47.397742, 8.545594, 488.0)
    placement = FleetPlacement([1], {1: Placement(origin, origin)})
    plain, around = TelemetryFilter(5.0), TelemetryFilter(5.0)
    sigma, err_plain, err_around, noise = 0.2, [], [], []
    for k in range(2_000):
        t = k * T
        commanded = np.array([[2.0 * math.sin(2 * math.pi * t), 0.0, 0.0]])  # ENU
        truth = commanded + np.array([[0.3 * math.sin(2 * math.pi * 0.05 * t), 0.0, 0.0]])
        lp, att, _ = telemetry(rng, 1, 0.0, 20 * k)
        # the accelerometer of a level vehicle: specific force = xi'' - g, NED/FRD
        imu = np.array([[truth[0, 1], truth[0, 0], -9.81]]) + rng.normal(0.0, sigma, (1, 3))
        fm = placement.from_arrays(lp, att, imu)
        np.testing.assert_allclose(fm.state.acceleration[0, 0] - truth[0, 0], imu[0, 1]
                                   - truth[0, 0], atol=1e-12)
        if k >= 100:
            err_plain.append(plain.apply(fm).state.acceleration[0, 0] - truth[0, 0])
            err_around.append(around.apply(fm, commanded).state.acceleration[0, 0]
                              - truth[0, 0])
            noise.append(fm.state.acceleration[0, 0] - truth[0, 0])
        else:
            plain.apply(fm)
            around.apply(fm, commanded)
    a = float(LowPass(5.0).gain(T))
    filtered_noise = sigma * math.sqrt(a / (2.0 - a))
    assert np.std(noise) == pytest.approx(sigma, rel=0.1)
    assert np.sqrt(np.mean(np.square(err_around))) == pytest.approx(filtered_noise, rel=0.15)
    lag = 2.0 * 2 * math.pi * 1.0 * (1.0 / (2 * math.pi * 5.0))  # |a'| tau at the sine's
    assert np.sqrt(np.mean(np.square(err_plain))) > 0.6 * lag / math.sqrt(2.0)
    assert np.sqrt(np.mean(np.square(err_plain))) > 2.0 * np.sqrt(np.mean(np.square(
        err_around)))


def test_the_acceleration_filter_restarts_when_the_command_first_comes() -> None:
    """The station's first measurement has no command yet (plain low-pass); from the next
    one the filter runs around the command, starting from that sample, not from the plain
    filter's state (which would offset it by the command for a few tau)."""
    origin = GeodeticPoint(47.397742, 8.545594, 488.0)
    placement = FleetPlacement([1], {1: Placement(origin, origin)})
    filt = TelemetryFilter(5.0)
    rng = np.random.default_rng(0)
    first = filt.apply(placement.from_arrays(*telemetry(rng, 1, 0.0, 0)))
    np.testing.assert_allclose(first.state.acceleration, 0.0, atol=1e-12)  # hovering
    command = np.array([[0.0, 0.0, 1.5]])  # the climb the law asks for
    second = filt.apply(placement.from_arrays(*telemetry(rng, 1, 0.0, 20)), command)
    np.testing.assert_allclose(second.state.acceleration, 0.0, atol=1e-12)  # still xi''
