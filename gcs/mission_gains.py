"""The mission's ``gains:`` block: the position (17)/(23) and attitude (26) gains of every
agent, and per-agent overrides."""

from __future__ import annotations

from pydantic import Field

from gcs.mission_types import Block, GainValue

__all__ = ["AgentGains", "AttitudeGains", "GainOverride", "GainsConfig", "PositionGains"]


class PositionGains(Block):
    """Outer loop (17)/(23): K_P xi, K_D xi, diagonal (a number or [x, y, z])."""

    kp: GainValue = Field(
        1.0, validate_default=True,  # validated into the tuple
        description="k_p, 1/s^2, > 0. Default 1 (paper).",
    )
    kd: GainValue = Field(
        1.0, validate_default=True,  # validated into the tuple
        description="k_d, 1/s, > 0. Default 1 (paper).",
    )


class AttitudeGains(Block):
    """Vehicle attitude loop (26): K_P eta, K_D eta for roll, pitch, yaw."""

    kp: GainValue = Field(
        2.0, validate_default=True,  # validated into the tuple
        description="k_p, 1/s^2, > 0. Default 2 (paper).",
    )
    kd: GainValue = Field(
        3.0, validate_default=True,  # validated into the tuple
        description="k_d, 1/s, > 0. Default 3 (paper).",
    )


class GainOverride(Block):
    """Per-agent override; a missing kp or kd keeps the default."""

    kp: GainValue | None = Field(None, description="Replaces the default kp.")
    kd: GainValue | None = Field(None, description="Replaces the default kd.")


class AgentGains(Block):
    position: GainOverride = Field(default_factory=GainOverride)
    attitude: GainOverride = Field(default_factory=GainOverride)


class GainsConfig(Block):
    """Default gains of every agent, and per-agent overrides."""

    position: PositionGains = Field(default_factory=PositionGains)
    attitude: AttitudeGains = Field(default_factory=AttitudeGains)
    per_agent: dict[int, AgentGains] = Field(
        default_factory=dict, description="Agent id -> {position: ..., attitude: ...}."
    )

