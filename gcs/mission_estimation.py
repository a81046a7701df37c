"""The mission's ``estimation:`` block: how the station filters the telemetry it
differentiates or divides by (gcs/telemetry_filter.py)."""

from __future__ import annotations

from pydantic import Field

from gcs.mission_types import Block, Positive

__all__ = ["NOISY_IMU_FILTER_HZ", "Estimation"]

NOISY_IMU_FILTER_HZ = 5.0
"""Hz: the cut-off measured for a noisy accelerometer (README, Telemetry filter)."""


class Estimation(Block):
    """Filtering of the measured acceleration (the laws' r', hence the feed-forward body
    rates) and of the specific force the hover-thrust estimate divides by."""

    filter_hz: Positive | None = Field(
        None,
        description="Cut-off, Hz, of the first-order low-pass on every vehicle's measured "
        "acceleration (filtered around the law's command) and specific force; below half "
        "the outer-loop rate. Default null: unfiltered, which flies clean telemetry best "
        "(with 30 Hz positions in real time the filter doubled the followers' error); "
        f"{NOISY_IMU_FILTER_HZ:g} for a noisy accelerometer. Far below the attitude loop's "
        "bandwidth (about 1 Hz) the acceleration no longer shows the attitude lag the laws "
        "need (0.05 Hz: the paper mission diverged).",
    )
