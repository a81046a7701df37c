"""The mission's ``formation:`` block: the formation graph as leader-centred offsets or as
labelled edges (Definition 1)."""

from __future__ import annotations

from pydantic import Field, model_validator

from gcs.mission.types import Block, Vec3

__all__ = ["Edge", "Formation"]


class Edge(Block):
    """Edge (R_j R_i) of the formation graph: agent i (`to`) follows agent j (`from`)."""

    from_: int = Field(alias="from", strict=True, description="j: the agent being followed.")
    to: int = Field(strict=True, description="i: the follower.")
    offset: Vec3 = Field(
        description="c_ji = R_i - R_j, m, in the leader's yaw frame (x ahead, y left, z up)."
    )


class Formation(Block):
    """The formation graph (Definition 1): give exactly one of `offsets` or `edges`."""

    offsets: dict[int, Vec3] | None = Field(
        None,
        description="Leader-centred graph (Fig. 2): follower id -> c_ni, m, in the leader's "
        "yaw frame (x ahead, y left, z up).",
    )
    edges: list[Edge] | None = Field(
        None,
        description="General graph: edges {from: j, to: i, offset: c_ji}. Trees (a follower "
        "following a follower) and extra edges whose labels are consistent are allowed.",
    )

    @model_validator(mode="after")
    def _one_form(self) -> Formation:
        if (self.offsets is None) == (self.edges is None):
            raise ValueError("give exactly one of 'offsets' (leader-centred) or 'edges'")
        return self
