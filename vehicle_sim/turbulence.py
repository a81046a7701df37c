"""Dryden turbulence (MIL-F-8785C) as a frozen field of random sinusoids, the same for every
vehicle.

The spectra (one-sided, over the spatial frequency Omega in rad/m; sigma in m/s, L in m) of
the longitudinal (along the mean wind), lateral and vertical components:

    Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
    Phi_v(Omega) = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2

(Phi_w as Phi_v with L_w, sigma_w); each integrates to sigma^2 over 0..inf. Low altitude
(below 1000 ft), with h the height in ft and W20 the wind speed at 20 ft: L_w = h,
L_u = L_v = h / (0.177 + 0.000823 h)^1.2, sigma_w = 0.1 W20, sigma_u = sigma_v =
sigma_w / (0.177 + 0.000823 h)^0.4; W20 is 15 kt for light turbulence, 30 kt moderate,
45 kt severe. Heights below 10 ft use 10 ft (where the low-altitude formulas stop).

The field: each component is a sum of ``modes`` cosines a_m cos(k_m . x + phi_m). The
along-wind wavenumbers split the spectrum into bands of equal variance (the band edges are
quantiles of the spectrum, in closed form through the spectrum's integral
F(x) = 2 atan x for u, 2 atan x - x / (1 + x^2) for v and w, x = L Omega), one mode per band
at a frequency drawn within it (by the same closed form), so the variance is sigma^2 exactly
and the spectrum along the wind is Dryden's. Across the wind each wave vector gets
components k_1 (g_2, g_3), g normal with unit variance: an eddy of size 1/k_1 is about as wide
as long, so neighbours closer than the length scale see correlated gusts and those further
apart independent ones. Frozen (Taylor): the field moves with the mean wind U,
w(p, t) = U + u(p - U t); with no mean wind it stands still and a vehicle meets it only by
moving through it. The seed fixes the field: the same mission gives the same gusts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KNOT = 0.514444
"""m/s."""
FOOT = 0.3048
"""m."""
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
"""Wind speed at 20 ft by turbulence intensity, kt (MIL-F-8785C)."""
MIN_HEIGHT_FT = 10.0


@dataclass(frozen=True)
class Dryden:
    """Intensities (sigma_u, sigma_v, sigma_w) m/s and length scales (L_u, L_v, L_w) m."""

    sigma: tuple[float, float, float]
    length: tuple[float, float, float]

    @classmethod
    def low_altitude(cls, intensity: str, height_m: float) -> Dryden:
        """MIL-F-8785C's low-altitude model at ``height_m`` (module docstring)."""
        if intensity not in W20_KT:
            raise ValueError(f"intensity: expected one of {', '.join(W20_KT)}, got "
                             f"{intensity!r}")
        h = max(height_m / FOOT, MIN_HEIGHT_FT)
        s = 0.177 + 0.000823 * h
        sigma_w = 0.1 * W20_KT[intensity] * KNOT
        sigma_uv = sigma_w / s**0.4
        l_uv = h / s**1.2 * FOOT
        return cls((sigma_uv, sigma_uv, sigma_w), (l_uv, l_uv, h * FOOT))

    def spectrum(self, component: int, omega: np.ndarray) -> np.ndarray:
        """Phi of component 0 (u), 1 (v) or 2 (w) at spatial frequencies omega rad/m,
        (m/s)^2 per (rad/m)."""
        s, ell = self.sigma[component], self.length[component]
        x = ell * np.asarray(omega, dtype=float)
        if component == 0:
            return s * s * (2.0 * ell / math.pi) / (1.0 + x * x)
        return s * s * (ell / math.pi) * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


def _cdf(component: int, x: np.ndarray) -> np.ndarray:
    """Share of the variance below x = L Omega (0 at 0, 1 at infinity)."""
    if component == 0:
        return 2.0 * np.arctan(x) / math.pi
    return (2.0 * np.arctan(x) - x / (1.0 + x * x)) / math.pi


def _quantile(component: int, p: np.ndarray) -> np.ndarray:
    """x = L Omega with share p of the variance below (inverse of `_cdf`)."""
    p = np.asarray(p, dtype=float)
    if component == 0:
        return np.tan(0.5 * math.pi * p)
    # F is monotone: bisection on the closed form (60 halvings: exact to double precision)
    lo = np.zeros_like(p)
    hi = np.full_like(p, 1.0)
    while np.any(_cdf(component, hi) < p) and hi.max() < 1e12:
        hi = np.where(_cdf(component, hi) < p, hi * 10.0, hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = _cdf(component, mid) < p
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def modes(dryden: Dryden, mean_wind_ned: tuple[float, float, float], count: int,
          seed: int) -> np.ndarray:
    """(3 count, 8) modes [k_n, k_e, k_d rad/m, amplitude m/s, phase rad, unit direction
    NED of the velocity they add] for `world_kernel.wind_at` (module docstring).

    The longitudinal axis is the mean wind's horizontal direction (north when there is
    none), the lateral one horizontal to its right, the vertical one down."""
    if count < 1:
        raise ValueError(f"modes: expected at least 1, got {count}")
    rng = np.random.default_rng(seed)
    un, ue = mean_wind_ned[0], mean_wind_ned[1]
    speed = math.hypot(un, ue)
    along = np.array([un / speed, ue / speed, 0.0]) if speed > 0 else np.array([1.0, 0, 0])
    right = np.array([-along[1], along[0], 0.0])
    down = np.array([0.0, 0.0, 1.0])
    axes = (along, right, down)
    out = np.zeros((3 * count, 8))
    edges = np.linspace(0.0, 1.0, count + 1)
    for c in range(3):
        p = edges[:-1] + rng.random(count) * (edges[1:] - edges[:-1])
        k1 = _quantile(c, p) / dryden.length[c]
        g = rng.standard_normal((count, 2))
        k = (np.outer(k1, along) + np.outer(k1 * g[:, 0], right)
             + np.outer(k1 * g[:, 1], down))
        rows = slice(c * count, (c + 1) * count)
        out[rows, 0:3] = k
        out[rows, 3] = dryden.sigma[c] * math.sqrt(2.0 / count)
        out[rows, 4] = rng.uniform(0.0, 2.0 * math.pi, count)
        out[rows, 5:8] = axes[c]
    return out
