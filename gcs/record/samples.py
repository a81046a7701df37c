"""One control instant of the fleet as the record takes it: an agent's sample
(:class:`AgentSample`) and every agent's at once (:class:`SampleTable`), in the column order
of log.csv (:data:`AGENT_COLUMNS`)."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from gcs.record.columns import AGENT_FIELDS

__all__ = ["AGENT_COLUMNS", "AgentSample", "SampleTable"]

#: Column suffixes of one agent's group in log.csv, in order (units, frames and meanings:
#: `gcs.record.columns.AGENT_FIELDS`, which they are taken from).
AGENT_COLUMNS: tuple[str, ...] = tuple(c.name for c in AGENT_FIELDS)


@dataclass
class AgentSample:
    """One agent at one control instant, ENU world / FLU body."""

    position: np.ndarray
    """Position xi_i in ENU, m."""
    velocity: np.ndarray
    """Velocity in ENU, m/s."""
    euler: np.ndarray
    """Measured roll, pitch, yaw (ZYX, FLU body in ENU), rad."""
    euler_d: np.ndarray
    """Desired roll, pitch, yaw, rad."""
    reference: np.ndarray
    """Where the law wants the agent: m(t) (leader) or xi_j + C_ji(t) (follower), ENU, m."""
    error: np.ndarray
    """Error e_n = xi_n - m(t) (35) or e_i = xi_i - xi_j - C_ji(t) (36), ENU, m."""
    r: np.ndarray
    """Commanded acceleration r_i, ENU, m/s^2."""
    thrust: float
    """Normalised collective thrust sent, 0..1."""

    def row(self) -> list[float]:
        """The 22 values of this sample in AGENT_COLUMNS order."""
        parts = (
            self.position, self.velocity, self.euler, self.euler_d,
            self.reference, self.error, self.r,
        )  # fmt: skip
        values = [float(v) for part in parts for v in np.asarray(part, dtype=float).reshape(3)]
        values.append(float(self.thrust))
        return values


class SampleTable(Mapping[int, AgentSample]):
    """Every agent's sample of one control instant as one table: row k is agent agents[k],
    its 22 columns in AGENT_COLUMNS order (m, m/s, rad, m/s^2; thrust 0..1). It reads as a
    mapping agent -> AgentSample (views of the row, built on access); the recorder formats
    and judges the table as a whole."""

    def __init__(self, agents: Sequence[int], table: np.ndarray) -> None:
        if table.shape != (len(agents), len(AGENT_COLUMNS)):
            raise ValueError(f"sample table: expected shape ({len(agents)}, "
                             f"{len(AGENT_COLUMNS)}), got {table.shape}")
        self.agents = list(agents)
        self.table = table
        self._row = {a: k for k, a in enumerate(self.agents)}

    @classmethod
    def of(cls, agents: Sequence[int], position: np.ndarray, velocity: np.ndarray,
           euler: np.ndarray, euler_d: np.ndarray, reference: np.ndarray, error: np.ndarray,
           r: np.ndarray, thrust: np.ndarray) -> SampleTable:
        """From (N, 3) columns of AgentSample's fields and (N,) thrusts, rows in agents order."""
        return cls(agents, np.concatenate([position, velocity, euler, euler_d, reference,
                                           error, r, thrust[:, None]], axis=1))

    def __getitem__(self, agent: int) -> AgentSample:
        row = self.table[self._row[agent]]
        return AgentSample(position=row[0:3], velocity=row[3:6], euler=row[6:9],
                           euler_d=row[9:12], reference=row[12:15], error=row[15:18],
                           r=row[18:21], thrust=float(row[21]))

    def __iter__(self) -> Iterator[int]:
        return iter(self.agents)

    def __len__(self) -> int:
        return len(self.agents)
