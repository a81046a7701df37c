"""The mission's ``gains:`` block: the position (17)/(23) and attitude (26) gains of every
agent, and per-agent overrides."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from gcs.control.laws import DEFAULT_INTEGRAL_LIMIT, DEFAULT_INTEGRAL_ZONE
from gcs.mission.types import Block, GainValue, IntegralGainValue

__all__ = ["AgentGains", "AttitudeGains", "GainOverride", "GainsConfig", "PositionGains",
           "PositionOverride"]


class PositionGains(Block):
    """Outer loop (17)/(23): K_P xi, K_D xi, diagonal (a number or [x, y, z]); and the
    optional integral term K_I with its anti-windup clamp (gcs/control/integral.py), an extension of
    the paper: ki 0 (default) is the paper's PD law exactly."""

    kp: GainValue = Field(
        1.0, validate_default=True,  # validated into the tuple
        description="k_p, 1/s^2, > 0. Default 1 (paper).",
    )
    kd: GainValue = Field(
        1.0, validate_default=True,  # validated into the tuple
        description="k_d, 1/s, > 0. Default 1 (paper).",
    )
    ki: IntegralGainValue = Field(
        0.0, validate_default=True,  # validated into the tuple
        description="k_i, 1/s^3, >= 0: integral of the position error (an extension of the "
        "paper; removes the steady error d / k_p a steady disturbance d leaves). Stable only "
        "below k_p k_d, which the station checks. Default 0 (the paper's PD law).",
    )
    integral_limit: GainValue = Field(
        DEFAULT_INTEGRAL_LIMIT, validate_default=True,
        description="m/s^2, > 0: anti-windup clamp, |k_i z| never exceeds it (z is also "
        f"frozen while the thrust saturates). Default {DEFAULT_INTEGRAL_LIMIT:g}.",
    )
    integral_zone: GainValue = Field(
        DEFAULT_INTEGRAL_ZONE, validate_default=True,
        description="m, > 0: anti-windup, an axis starts integrating once its error has come "
        "within this, and integrates from then on (the start-up transient, a climb from the "
        f"ground, is left to the PD part). Default {DEFAULT_INTEGRAL_ZONE:g}.",
    )
    integral_frame: Literal["world", "heading"] = Field(
        "world",
        description="Where the integral is kept: 'world' (default: the mission's axes) or "
        "'heading' (each agent's yaw frame, x ahead, y left): a disturbance fixed in the "
        "vehicle's body, such as its estimator's tilt error, then stays fixed as it turns "
        "and the integral removes it; in the world frame it turns with the heading.",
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
    """Per-agent override; a missing gain keeps the default."""

    kp: GainValue | None = Field(None, description="Replaces the default kp.")
    kd: GainValue | None = Field(None, description="Replaces the default kd.")


class PositionOverride(GainOverride):
    """Per-agent override of the position gains; a missing gain keeps the default."""

    ki: IntegralGainValue | None = Field(None, description="Replaces the default ki.")
    integral_limit: GainValue | None = Field(
        None, description="Replaces the default integral_limit.")
    integral_zone: GainValue | None = Field(
        None, description="Replaces the default integral_zone.")


class AgentGains(Block):
    position: PositionOverride = Field(default_factory=PositionOverride)
    attitude: GainOverride = Field(default_factory=GainOverride)


class GainsConfig(Block):
    """Default gains of every agent, and per-agent overrides."""

    position: PositionGains = Field(default_factory=PositionGains)
    attitude: AttitudeGains = Field(default_factory=AttitudeGains)
    per_agent: dict[int, AgentGains] = Field(
        default_factory=dict, description="Agent id -> {position: ..., attitude: ...}."
    )

