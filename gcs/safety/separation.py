"""How close the vehicles are to each other and to the walls of a box: the smallest distance
between any two (recorded every tick) and the checks that stop the formation before a pair
comes closer than ``safety.min_separation_m`` or a vehicle leaves ``safety.geofence``.

Positions are the mission's ENU frame (m), velocities m/s. "Before" is a prediction: every
vehicle is carried along its velocity for ``horizon`` s (the time a hold takes to stop it),
and the formation is stopped as soon as the closest approach of some pair over [0, horizon],
or some vehicle's path over it, breaks the limit. Along straight lines the relative position
of a pair is d(tau) = dp + dv tau, closest at tau* = -dp.dv / |dv|^2 clamped to the horizon;
a path leaves a box iff one of its ends is outside it (boxes are convex).

A lost vehicle is not gone: one whose link failed holds near where it was last seen (its
offboard-loss failsafe). Its last known position stays an obstacle that no vehicle may pass
closer than the minimum (`KeepOut.obstacles`), judged the same way with dv = v.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

__all__ = ["KeepOut", "closest_pair"]


def closest_pair(position: np.ndarray) -> tuple[float, int, int]:
    """(distance, row a, row b) of the closest two rows of ``position`` (N, 3), m; rows with
    NaN (vehicles without a sample) are left out; (inf, -1, -1) for fewer than two."""
    p = np.asarray(position, dtype=float)
    finite = np.isfinite(p).all(axis=1)
    if finite.all():  # every vehicle has a sample: the rows as they are
        ok, q = _rows(len(p)), p
    else:
        ok = np.flatnonzero(finite)
        q = p[ok]
    if len(ok) < 2:
        return math.inf, -1, -1
    d = _distances(q)
    k = int(np.argmin(d))
    a, b = _pairs(len(ok))
    return float(d[k]), int(ok[a[k]]), int(ok[b[k]])


@functools.cache
def _rows(n: int) -> np.ndarray:
    """0 .. n - 1."""
    return np.arange(n)


@functools.cache
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows (a, b) of every pair a < b of n rows, row by row (scipy's condensed order)."""
    a, b = np.triu_indices(n, k=1)
    return a, b


def _distances(p: np.ndarray) -> np.ndarray:
    """|p[a] - p[b]| of every pair of `_pairs` order, m, for rows of 3 coordinates.

    scipy's ``pdist``, written out: importing scipy.spatial costs about half a second of
    every start, for a few subtractions a tick. The sum is taken in pdist's order (x, then
    y, then z, from u - v with u the earlier row), so the distances are the same bits."""
    a, b = _pairs(len(p))
    d = p[a] - p[b]
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])


class KeepOut:
    """The mission's separation and geofence limits (None: unchecked) and their prediction."""

    def __init__(self, min_separation: float | None,
                 fence: tuple[Sequence[float], Sequence[float]] | None,
                 horizon: float) -> None:
        self.min_separation = min_separation
        self.low = None if fence is None else np.asarray(fence[0], dtype=float)
        self.high = None if fence is None else np.asarray(fence[1], dtype=float)
        self.horizon = float(horizon)
        self.obstacles: dict[int, np.ndarray] = {}
        """Lost vehicles' last known positions, ENU m (module docstring)."""

    def _closest(self, dp: np.ndarray, dv: np.ndarray
                 ) -> tuple[int, float, float, float] | None:
        """The row whose relative path dp + dv tau comes closest over the horizon, if under
        the minimum: (row, distance now, closest distance, when), m, m, s."""
        assert self.min_separation is not None
        speed2 = np.einsum("ij,ij->i", dv, dv)
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = np.clip(-np.einsum("ij,ij->i", dp, dv) / speed2, 0.0, self.horizon)
        tau = np.where(speed2 > 0.0, tau, 0.0)
        d = np.linalg.norm(dp + dv * tau[:, None], axis=1)
        d = np.where(np.isfinite(d), d, math.inf)
        k = int(np.argmin(d)) if len(d) else -1
        if k < 0 or d[k] >= self.min_separation:
            return None
        return k, float(np.linalg.norm(dp[k])), float(d[k]), float(tau[k])

    @property
    def active(self) -> bool:
        return self.min_separation is not None or self.low is not None

    def check(self, agents: Sequence[int], position: np.ndarray, velocity: np.ndarray
              ) -> str | None:
        """None while every limit holds over the horizon, else the one-line reason to stop."""
        p, v = np.asarray(position, dtype=float), np.asarray(velocity, dtype=float)
        if self.min_separation is not None and len(agents) > 1:
            # only pairs that could close in within the horizon (one vectorised pass)
            fastest = float(np.nanmax(np.linalg.norm(v, axis=1)))
            reach = self.min_separation + 2.0 * fastest * self.horizon
            near = np.flatnonzero(_distances(p) < reach)
            a, b = (rows[near] for rows in _pairs(len(agents)))
            pair = self._closest(p[b] - p[a], v[b] - v[a])
            if pair is not None:
                k, now, d, tau = pair
                return (f"vehicles {agents[a[k]]} and {agents[b[k]]} {now:.3f} m apart would "
                        f"come within {d:.3f} m in {tau:.2f} s (min separation "
                        f"{self.min_separation:g} m)")
        if self.min_separation is not None:
            for lost, o in self.obstacles.items():
                dp = p - o
                reason = self._closest(dp, v)
                if reason is not None:
                    k, now, d, tau = reason
                    return (f"vehicle {agents[k]} {now:.3f} m from where vehicle {lost} was "
                            f"lost would come within {d:.3f} m in {tau:.2f} s (min "
                            f"separation {self.min_separation:g} m)")
        if self.low is not None and self.high is not None:
            ahead = p + v * self.horizon
            for where, q in (("is", p), ("would be", ahead)):
                out = (q < self.low) | (q > self.high)  # NaN compares False: not judged
                if out.any():
                    k = int(np.flatnonzero(out.any(axis=1))[0])
                    walls = ", ".join(f"{axis} {q[k, n]:+.3f}" for n, axis in enumerate("xyz")
                                      if out[k, n])
                    when = "" if where == "is" else f" in {self.horizon:g} s"
                    return (f"vehicle {agents[k]} {where} outside the geofence{when} "
                            f"({walls} m; box {self.low.tolist()} to {self.high.tolist()})")
        return None
