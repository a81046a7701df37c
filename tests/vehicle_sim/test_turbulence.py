"""Dryden turbulence as a frozen field of sinusoids: its variance, spectrum, along-wind
correlation and lateral correlation, measured from the field as vehicles sample it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, signal

from vehicle_sim.turbulence import FOOT, KNOT, Dryden, _cdf, _quantile, modes
from vehicle_sim.world_kernel import W_SIZE, W_WIND, fleet_wind

DRYDEN = Dryden.low_altitude("moderate", 1.5)
WIND = (3.0, 0.0, 0.0)  # north, m/s


def _world(mean: tuple[float, float, float]) -> np.ndarray:
    w = np.zeros(W_SIZE)
    w[W_WIND:W_WIND + 3] = mean
    return w


def _series(seed: int, t: np.ndarray, at: tuple[float, float, float] = (0.0, 0.0, -1.5),
            count: int = 64) -> np.ndarray:
    """(len(t), 3) gust (wind minus the mean), NED, at a fixed point."""
    m = modes(DRYDEN, WIND, count, seed)
    w = _world(WIND)
    out = np.empty((len(t), 3))
    p = np.array([at])
    for k, tk in enumerate(t):
        out[k] = fleet_wind(p, float(tk), w, m)[0]
    return out - np.array(WIND)


def test_low_altitude_intensities_and_scales_follow_mil_f_8785c() -> None:
    # at 10 ft (the floor): L_w = 10 ft, L_u = 10 / 0.18523^1.2 ft, sigma_w = 3 kt
    s = 0.177 + 0.000823 * 10
    assert DRYDEN.length[2] == pytest.approx(10 * FOOT)
    assert DRYDEN.length[0] == pytest.approx(10 / s**1.2 * FOOT)
    assert DRYDEN.sigma[2] == pytest.approx(3 * KNOT)
    assert DRYDEN.sigma[0] == pytest.approx(3 * KNOT / s**0.4)


@pytest.mark.parametrize("component", [0, 1, 2])
def test_spectra_integrate_to_the_variance_and_the_quantiles_invert(component: int) -> None:
    ell = DRYDEN.length[component]
    total, _ = integrate.quad(lambda om: float(DRYDEN.spectrum(component, om)), 0, np.inf)
    assert total == pytest.approx(DRYDEN.sigma[component] ** 2, rel=1e-6)
    for x in (0.1, 1.0, 7.0):
        part, _ = integrate.quad(lambda om: float(DRYDEN.spectrum(component, om)), 0, x / ell)
        assert part / total == pytest.approx(float(_cdf(component, np.array(x))), rel=1e-6)
    p = np.array([0.05, 0.5, 0.95])
    np.testing.assert_allclose(_cdf(component, _quantile(component, p)), p, rtol=1e-9)


def test_variance_and_spectrum_at_a_hovering_vehicle_are_drydens() -> None:
    """Seen from a fixed point, the frozen field moves past at the mean wind speed U: the
    gust's time spectrum is Phi(2 pi f / U) 2 pi / U per Hz (one-sided), its variance
    sigma^2. Welch's estimate, integrated over octave bands, against Dryden's."""
    fs, duration = 32.0, 3000.0  # well above the bands: nothing aliases into them
    t = np.arange(0.0, duration, 1.0 / fs)
    gust = _series(1, t, count=256)
    speed = math.hypot(*WIND)
    for component in range(3):
        x = gust[:, component]
        sigma = DRYDEN.sigma[component]
        print("component", component, "sigma", x.std(), "expected", sigma)
        assert x.std() == pytest.approx(sigma, rel=0.1)
        f, pxx = signal.welch(x, fs=fs, nperseg=16384)
        ell = DRYDEN.length[component]
        corner = speed / (2 * math.pi * ell)  # Hz
        for lo in corner * np.array([0.5, 1.0, 2.0, 4.0, 8.0]):
            band = (f >= lo) & (f < 2 * lo)
            measured = np.trapezoid(pxx[band], f[band])
            expected, _ = integrate.quad(
                lambda fr, c=component: float(DRYDEN.spectrum(c, 2 * math.pi * fr / speed))
                * 2 * math.pi / speed, f[band][0], f[band][-1])
            print(f"  band {lo:.3f}-{2 * lo:.3f} Hz: {measured:.4f} vs {expected:.4f}")
            assert measured == pytest.approx(expected, rel=0.25)


def test_correlation_along_and_across_the_wind() -> None:
    """Along the wind the longitudinal gust decorrelates as exp(-xi / L_u) (Dryden's
    correlation); across it, neighbours a tenth of L_u apart see nearly the same gusts and
    ones several L_u apart nearly independent ones. Averaged over seeds and times."""
    ell = DRYDEN.length[0]
    t = np.arange(0.0, 400.0, 0.5)
    lags = {"along L": (ell, 0.0), "across 0.1 L": (0.0, 0.1 * ell),
            "across 3 L": (0.0, 3.0 * ell)}
    corr: dict[str, list[float]] = {k: [] for k in lags}
    for seed in range(8):
        base = _series(seed, t)[:, 0]
        for name, (dn, de) in lags.items():
            other = _series(seed, t, at=(dn, de, -1.5))[:, 0]
            corr[name].append(float(np.mean(base * other) / DRYDEN.sigma[0] ** 2))
    mean = {k: float(np.mean(v)) for k, v in corr.items()}
    print(mean)
    assert mean["along L"] == pytest.approx(math.exp(-1.0), abs=0.12)
    assert mean["across 0.1 L"] > 0.8
    assert abs(mean["across 3 L"]) < 0.25


def test_the_field_is_fixed_by_its_seed() -> None:
    a, b, c = modes(DRYDEN, WIND, 16, 5), modes(DRYDEN, WIND, 16, 5), modes(DRYDEN, WIND, 16, 6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
