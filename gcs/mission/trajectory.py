"""The mission's ``trajectory:`` block: the leader's reference m(t), one model per shipped
kind (discriminated by ``kind``), and `CustomTrajectoryConfig` for a user's own kind named by
dotted path (``kind: mypackage.traj:MyTrajectory``; `gcs.control.kinds`). Positions m, ENU;
times s; angles rad.

The models are named ``...Config``: `gcs.control.trajectory.Circle` is the trajectory itself,
`CircleConfig` the block of a file that asks for one."""

from __future__ import annotations

import itertools
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationInfo,
    field_validator,
)

from gcs.control.kinds import DOTTED
from gcs.mission.types import Block, Number, Positive, Vec2, Vec3

__all__ = [
    "DOTTED_TAG",
    "KIND_MODELS",
    "TRAJECTORY_KINDS",
    "CircleConfig",
    "CustomTrajectoryConfig",
    "HoverConfig",
    "LemniscateConfig",
    "LineConfig",
    "TrajectoryConfig",
    "WaypointsConfig",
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


class LemniscateConfig(_TrajectoryBase):
    """Gerono lemniscate m(t) = [c_x + A_x cos(wt), c_y + A_y sin(2wt), h], w = 2 pi / T."""

    kind: Literal["lemniscate"]
    amplitude_x: Positive = Field(3.0, description="A_x, m. Default 3 (paper).")
    amplitude_y: Positive = Field(1.5, description="A_y, m. Default 1.5 (paper).")
    altitude: Positive = Field(1.5, description="h, m above the origin. Default 1.5 (paper).")
    period: Positive = Field(50.0, description="T, s. Default 50 (paper).")
    center: Vec2 = Field((0.0, 0.0), description="[c_x, c_y], m ENU. Default [0, 0].")


class CircleConfig(_TrajectoryBase):
    """Circle of radius r about `center` at altitude h, period T."""

    kind: Literal["circle"]
    radius: Positive = Field(1.0, description="r, m. Default 1.")
    altitude: Positive = Field(1.5, description="h, m. Default 1.5.")
    period: Positive = Field(20.0, description="T, s. Default 20.")
    center: Vec2 = Field((0.0, 0.0), description="[c_x, c_y], m ENU. Default [0, 0].")
    clockwise: bool = Field(False, strict=True, description="Seen from above. Default false.")
    phase: Number = Field(0.0, description="Start angle about the centre, rad. Default 0.")


class HoverConfig(_TrajectoryBase):
    """Hold `position` with the constant yaw `yaw`."""

    kind: Literal["hover"]
    position: Vec3 = Field((0.0, 0.0, 1.5), description="m, ENU. Default [0, 0, 1.5].")


class LineConfig(_TrajectoryBase):
    """Constant velocity m(t) = start + velocity t."""

    kind: Literal["line"]
    start: Vec3 = Field((0.0, 0.0, 1.5), description="m, ENU. Default [0, 0, 1.5].")
    velocity: Vec3 = Field((0.5, 0.0, 0.0), description="m/s, ENU. Default [0.5, 0, 0].")


class WaypointsConfig(_TrajectoryBase):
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


class CustomTrajectoryConfig(Block):
    """A user's trajectory kind: ``kind: module:Class``; every other key goes to it as a
    keyword parameter, as YAML gives it. The class checks its own parameters when the mission
    loads (`gcs.control.kinds.build_trajectory`)."""

    model_config = ConfigDict(extra="allow")

    kind: str = Field(
        description="Dotted path 'module:Class' of a gcs.control.protocols.Trajectory kind.",
        json_schema_extra={"pattern": DOTTED.pattern},
    )

    @field_validator("kind")
    @classmethod
    def _dotted(cls, kind: str) -> str:
        if not DOTTED.fullmatch(kind):
            raise ValueError(f"expected a dotted path 'module:Class', got {kind!r}")
        return kind

    def params(self) -> dict[str, Any]:
        """The keyword parameters: every key of the block but ``kind``."""
        return dict(self.model_extra or {})


KIND_MODELS: dict[str, type[BaseModel]] = {
    "lemniscate": LemniscateConfig,
    "circle": CircleConfig,
    "hover": HoverConfig,
    "line": LineConfig,
    "waypoints": WaypointsConfig,
}
TRAJECTORY_KINDS: tuple[str, ...] = tuple(KIND_MODELS)
DOTTED_TAG = "module:Class"
"""The union's tag of a dotted kind (the model's place in a validation error's path)."""


def _tag(block: Any) -> str | None:
    """The union member a block is: its shipped kind, `DOTTED_TAG` for a kind with a colon,
    the first kind for what is not a mapping (so the error says it must be one)."""
    if isinstance(block, BaseModel):
        block = block.model_dump()
    if not isinstance(block, dict):
        return TRAJECTORY_KINDS[0]
    if "kind" not in block:
        return None
    kind = block["kind"]
    if isinstance(kind, str) and ":" in kind:
        return DOTTED_TAG
    return kind if isinstance(kind, str) else repr(kind)


TrajectoryConfig = Annotated[
    Annotated[LemniscateConfig, Tag("lemniscate")]
    | Annotated[CircleConfig, Tag("circle")]
    | Annotated[HoverConfig, Tag("hover")]
    | Annotated[LineConfig, Tag("line")]
    | Annotated[WaypointsConfig, Tag("waypoints")]
    | Annotated[CustomTrajectoryConfig, Tag(DOTTED_TAG)],
    Discriminator(_tag),
]
