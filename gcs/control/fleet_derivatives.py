"""The "measured" option of the neighbour acceleration for every agent at once: backward-
Euler filtered derivatives of the measured velocity and yaw rate (`FleetDerivatives`), the
fleet twin of `gcs.control.laws.MeasuredDerivatives`."""

from __future__ import annotations

import numpy as np

from gcs.control.protocols import NeighbourDerivatives


class FleetDerivatives:
    """`MeasuredDerivatives` for every row: backward-Euler filtered derivatives y_k = (tau
    y_(k-1) + x_k - x_(k-1)) / (tau + dt), velocity -> acceleration -> jerk and yaw rate ->
    yaw acceleration; the first update only primes the filters (derivatives 0)."""

    def __init__(self, dt: float, tau: float = 0.1) -> None:
        if not dt > 0.0:
            raise ValueError(f"dt: expected > 0 s, got {dt}")
        if not tau >= 0.0:
            raise ValueError(f"tau: expected >= 0 s, got {tau}")
        self.dt, self.tau = float(dt), float(tau)
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.value: NeighbourDerivatives | None = None
        """The latest derivatives, None before the first update."""

    def _step(self, y: np.ndarray, x: np.ndarray, last: np.ndarray, dt: np.ndarray
              ) -> np.ndarray:
        d = dt if y.ndim == 1 else dt[:, None]
        return (self.tau * y + (x - last)) / (self.tau + d)

    def update(self, velocity: np.ndarray, yaw_rate: np.ndarray,
               dt: np.ndarray | None = None) -> NeighbourDerivatives:
        """Feed every row's velocity (N, 3), m/s, and yaw rate (N,), rad/s, sampled dt (N,)
        s after its previous sample (None: the nominal period). A row with dt <= 0 brings no
        new sample (a repeat): it keeps its derivatives and filter state."""
        v, w = np.array(velocity, dtype=float), np.array(yaw_rate, dtype=float)
        step = np.full(len(w), self.dt) if dt is None else np.asarray(dt, dtype=float)
        if self._last is None or self.value is None:
            acc, jerk, yaw_acc = np.zeros_like(v), np.zeros_like(v), np.zeros_like(w)
        else:
            last_v, last_acc, last_w = self._last
            fresh = step > 0.0
            safe = np.where(fresh, step, 1.0)
            acc = self._step(self.value.acceleration, v, last_v, safe)
            jerk = self._step(self.value.jerk, acc, last_acc, safe)
            yaw_acc = self._step(self.value.yaw_acceleration, w, last_w, safe)
            if not fresh.all():
                acc = np.where(fresh[:, None], acc, self.value.acceleration)
                jerk = np.where(fresh[:, None], jerk, self.value.jerk)
                yaw_acc = np.where(fresh, yaw_acc, self.value.yaw_acceleration)
                v = np.where(fresh[:, None], v, last_v)
                w = np.where(fresh, w, last_w)
        self._last = (v, acc, w)
        self.value = NeighbourDerivatives(acc, jerk, yaw_acc, np.zeros_like(w))
        return self.value
