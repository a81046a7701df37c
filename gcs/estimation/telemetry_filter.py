"""Low-pass filtering of the measured telemetry the station differentiates or divides by.

Two measured quantities enter the station's output without the position loop's own smoothing:
- the measured acceleration xi_i'' (specific force rotated to ENU, plus gravity), which the
  laws use for r_i' and hence for the feed-forward body rates (`AgentState.acceleration`):
  accelerometer noise would go straight into the rate setpoint, multiplied by k_d / g;
- the specific force along body up, which the hover-thrust estimate compares the commanded
  thrust with (`HoverThrustEstimator`, whose residual is linear in it, so noise leaves it
  unbiased; the filter lowers the estimate's noise above the cut-off only).

Where the mission asks for it (`estimation.filter_hz`, off by default: clean telemetry flies
best unfiltered), both are low-pass filtered per vehicle by a first-order filter with cut-off
f_c, tau = 1 / (2 pi f_c), discretised exactly for a
held input over each sample's own spacing dt (real-time samples are not evenly spaced):

    y_k = y_(k-1) + a (x_k - y_(k-1)),    a = 1 - exp(-dt / tau).

At a fixed period T this is H(z) = a / (1 - (1 - a) z^-1): |H| = a / |1 - (1 - a) e^(-j w T)|,
-> 1 / sqrt(1 + (f / f_c)^2) for f << 1 / T; white noise leaves with its variance times
a / (2 - a). A sample no newer than the previous one (dt <= 0) changes nothing; the first
sample of a vehicle (and one after a gap in the IMU stream, NaN) starts the filter at it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gcs.estimation.fleet_placement import FleetMeasurement


class LowPass:
    """The first-order low-pass of the module docstring, over rows of any trailing shape."""

    def __init__(self, cutoff_hz: float) -> None:
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            raise ValueError(f"cut-off: expected a frequency > 0 Hz, got {cutoff_hz}")
        self.cutoff_hz = float(cutoff_hz)
        self.tau = 1.0 / (2.0 * math.pi * self.cutoff_hz)
        """Time constant, s."""
        self.value: np.ndarray | None = None
        """The latest output (None before the first sample)."""

    def gain(self, dt: np.ndarray | float) -> np.ndarray:
        """a = 1 - exp(-dt / tau) for a spacing dt, s (0 where dt <= 0)."""
        dt = np.asarray(dt, dtype=float)
        return np.where(dt > 0.0, -np.expm1(-np.maximum(dt, 0.0) / self.tau), 0.0)

    def update(self, x: np.ndarray, dt: np.ndarray | float) -> np.ndarray:
        """The next sample x (rows first) taken dt s after the previous one (a scalar or one
        per row); returns the filtered rows. NaN rows pass through as NaN and restart."""
        x = np.asarray(x, dtype=float)
        if self.value is None:
            self.value = x.copy()
            return self.value
        a = self.gain(dt)
        a = a.reshape(a.shape + (1,) * (x.ndim - a.ndim))
        y = self.value + a * (x - self.value)
        # a row unknown before (NaN) starts again at its sample; an unknown sample stays NaN
        y = np.where(np.isnan(self.value), x, y)
        self.value = np.where(np.isnan(x), np.nan, y)
        return self.value

    def response(self, frequency_hz: float, period: float) -> complex:
        """H(e^(j 2 pi f T)) at a fixed period T, s (the analytic transfer function)."""
        a = float(self.gain(period))
        return a / (1.0 - (1.0 - a) * np.exp(-2j * math.pi * frequency_hz * period))


class TelemetryFilter:
    """Every vehicle's measured acceleration and specific force, low-pass filtered at its own
    sample spacing: HIGHRES_IMU's own time (time_usec) where known, else the position
    sample's (PX4 streams the two at different rates: each new IMU sample counts)."""

    def __init__(self, cutoff_hz: float) -> None:
        self._acceleration = LowPass(cutoff_hz)
        self._force = LowPass(cutoff_hz)
        self._time: np.ndarray | None = None
        self._around: bool | None = None  # filtering around a command (or xi'' itself)

    @property
    def cutoff_hz(self) -> float:
        return self._acceleration.cutoff_hz

    def apply(self, fm: FleetMeasurement, commanded: np.ndarray | None = None
              ) -> FleetMeasurement:
        """fm with its acceleration and specific force replaced by the filtered ones; a
        vehicle's repeated sample (same time) leaves its filter as it was.

        commanded: (N, 3) the acceleration every vehicle was last asked for (the laws' r_i,
        ENU, m/s^2), or None. Given, the acceleration is filtered complementarily: the
        command, which carries no sensor noise, plus the low-passed difference between the
        measurement and it, r + LPF(xi'' - r). The difference (attitude lag, the mapping's
        approximations, drag, a thrust error) changes far more slowly than xi'' itself, so
        the filter's lag (tau) costs little where a plain low-pass of xi'' would lag by tau;
        the noise is attenuated alike. The filter starts again at a sample where a command
        first comes (or stops coming)."""
        stamp = np.where(np.isnan(fm.imu_time), fm.time, fm.imu_time)
        dt = np.zeros_like(stamp) if self._time is None else stamp - self._time
        dt = np.where(np.isnan(dt), 0.0, dt)
        self._time = stamp.copy() if self._time is None else np.fmax(self._time, stamp)
        measured = fm.state.acceleration
        if self._around is not None and self._around != (commanded is not None):
            self._acceleration.value = None  # the filtered quantity changes: start again
        self._around = commanded is not None
        if commanded is None:
            acceleration = self._acceleration.update(measured, dt).copy()
        else:
            acceleration = commanded + self._acceleration.update(measured - commanded, dt)
        force = self._force.update(fm.specific_force_up, dt)
        state = replace(fm.state, acceleration=acceleration)
        return FleetMeasurement(fm.agents, fm.time, state, fm.roll, fm.pitch, force.copy(),
                                fm.imu_time)
