"""The mission's ``estimation:`` block: how the station filters the telemetry it
differentiates or divides by (gcs/telemetry_filter.py)."""

from __future__ import annotations

from pydantic import Field

from gcs.mission_types import Block, Positive

__all__ = ["DEFAULT_FILTER_HZ", "Estimation"]

DEFAULT_FILTER_HZ = 5.0
"""Hz: the default cut-off of the telemetry low-pass."""


class Estimation(Block):
    """Filtering of the measured acceleration (the laws' r', hence the feed-forward body
    rates) and of the specific force the hover-thrust estimate divides by."""

    filter_hz: Positive | None = Field(
        DEFAULT_FILTER_HZ,
        description="Cut-off, Hz, of the first-order low-pass on every vehicle's measured "
        "acceleration (filtered around the law's command) and specific force; below half "
        "the outer-loop rate; null: unfiltered. Far below the attitude loop's bandwidth "
        "(about 1 Hz) the acceleration no longer shows the attitude lag the laws need "
        f"(0.05 Hz: the paper mission diverged). Default {DEFAULT_FILTER_HZ:g}.",
    )
