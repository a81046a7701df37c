"""The mission's ``trajectory:`` block: the leader's reference m(t), one model per kind
(discriminated by ``kind``)."""

from __future__ import annotations

import itertools
from typing import Annotated, Literal

from pydantic import BaseModel, Field, ValidationInfo, field_validator

from gcs.mission.types import Block, Number, Positive, Vec2, Vec3

__all__ = [
    "KIND_MODELS",
    "TRAJECTORY_KINDS",
    "Circle",
    "Hover",
    "Lemniscate",
    "Line",
    "TrajectoryConfig",
    "Waypoints",
]


class _TrajectoryBase(Block):
    yaw_mode: Literal["heading", "fixed"] = Field(
        "heading",
        description="'heading' (default): psi_nd = atan2(m'_y, m'_x); 'fixed': psi = yaw.",
    )
    yaw: Number = Field(
        0.0, description="Constant yaw, rad, ENU: used in 'fixed' mode and while at rest."
    )
    min_heading_speed: Positive = Field(
        1e-3, description="Horizontal speed, m/s, below which the heading is undefined."
    )


class Lemniscate(_TrajectoryBase):
    """Gerono lemniscate m(t) = [c_x + A_x cos(wt), c_y + A_y sin(2wt), h], w = 2 pi / T."""

    kind: Literal["lemniscate"]
    amplitude_x: Positive = Field(3.0, description="A_x, m. Default 3 (paper).")
    amplitude_y: Positive = Field(1.5, description="A_y, m. Default 1.5 (paper).")
    altitude: Positive = Field(1.5, description="h, m above the origin. Default 1.5 (paper).")
    period: Positive = Field(50.0, description="T, s. Default 50 (paper).")
    center: Vec2 = Field((0.0, 0.0), description="[c_x, c_y], m ENU. Default [0, 0].")


class Circle(_TrajectoryBase):
    """Circle of radius r about `center` at altitude h, period T."""

    kind: Literal["circle"]
    radius: Positive = Field(1.0, description="r, m. Default 1.")
    altitude: Positive = Field(1.5, description="h, m. Default 1.5.")
    period: Positive = Field(20.0, description="T, s. Default 20.")
    center: Vec2 = Field((0.0, 0.0), description="[c_x, c_y], m ENU. Default [0, 0].")
    clockwise: bool = Field(False, strict=True, description="Seen from above. Default false.")
    phase: Number = Field(0.0, description="Start angle about the centre, rad. Default 0.")


class Hover(_TrajectoryBase):
    """Hold `position` with the constant yaw `yaw`."""

    kind: Literal["hover"]
    position: Vec3 = Field((0.0, 0.0, 1.5), description="m, ENU. Default [0, 0, 1.5].")


class Line(_TrajectoryBase):
    """Constant velocity m(t) = start + velocity t."""

    kind: Literal["line"]
    start: Vec3 = Field((0.0, 0.0, 1.5), description="m, ENU. Default [0, 0, 1.5].")
    velocity: Vec3 = Field((0.5, 0.0, 0.0), description="m/s, ENU. Default [0.5, 0, 0].")


class Waypoints(_TrajectoryBase):
    """Quintic spline through waypoints at times, at rest at both ends."""

    kind: Literal["waypoints"]
    waypoints: list[Vec3] = Field(min_length=2, description="Points [x, y, z], m ENU (>= 2).")
    times: list[Annotated[Number, Field(ge=0)]] = Field(
        description="Time of each waypoint, s, strictly increasing."
    )

    @field_validator("times")
    @classmethod
    def _times(cls, times: list[float], info: ValidationInfo) -> list[float]:
        waypoints = info.data.get("waypoints")
        if waypoints is not None and len(times) != len(waypoints):
            raise ValueError(
                f"expected {len(waypoints)} times (one per waypoint), got {len(times)}"
            )
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ValueError(f"must be strictly increasing, got {times}")
        return times


TrajectoryConfig = Annotated[
    Lemniscate | Circle | Hover | Line | Waypoints, Field(discriminator="kind")
]
KIND_MODELS: dict[str, type[BaseModel]] = {
    "lemniscate": Lemniscate,
    "circle": Circle,
    "hover": Hover,
    "line": Line,
    "waypoints": Waypoints,
}
TRAJECTORY_KINDS: tuple[str, ...] = tuple(KIND_MODELS)

