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
        "acceleration and specific force; below half the outer-loop rate; null: unfiltered. "
        f"Default {DEFAULT_FILTER_HZ:g}.",
    )
