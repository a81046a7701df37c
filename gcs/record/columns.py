"""log.csv's columns described: for every column its name, unit, frame and meaning, in column
order. The header the recorder writes and the Table Schema of the run folder's
datapackage.json (`gcs.record.datapackage`) are both built from these definitions, so the two
cannot disagree.

Frames: ``ENU`` is the mission's world frame (east, north, up, metres about the mission
origin); attitudes are ZYX Euler angles of the FLU body (forward, left, up) in ENU, in
radians; ``mission time`` is s from the instant the formation starts to fly; ``station
clock`` is the ground station's monotonic clock. Every column is a number; an empty cell is a
missing value (a lost vehicle, a real-time figure in lockstep, the truth of a simulator that
sends none).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from gcs.estimation.truth import TRUTH_COLUMNS

__all__ = [
    "AGENT_FIELDS",
    "SEPARATION_FIELDS",
    "TIME_FIELD",
    "TIMING_FIELDS",
    "TRUTH_FIELDS",
    "Column",
    "log_columns",
]

_ENU = "ENU"
_BODY = "FLU body in ENU, ZYX Euler"
_STATION = "station clock"


@dataclass(frozen=True)
class Column:
    """One column of log.csv. For an agent's column ``name`` is the suffix after ``a<id>_``
    and ``meaning`` has ``{agent}`` where the agent's id goes."""

    name: str
    unit: str
    """SI unit as written (``m``, ``m/s``, ``m/s^2``, ``rad``, ``s``, ``ms``; ``1``: a pure
    number)."""
    frame: str
    meaning: str

    def of_agent(self, agent: int) -> Column:
        """This agent column as agent ``agent``'s: ``a<agent>_<name>``, its id in the
        meaning."""
        return Column(f"a{agent}_{self.name}", self.unit, self.frame,
                      self.meaning.format(agent=agent))


def _xyz(names: tuple[str, str, str], unit: str, what: str,
         note: str = "") -> tuple[Column, ...]:
    """Three ENU columns of an agent: ``what`` along x (east), y (north), z (up)."""
    tail = f": {note}" if note else ""
    return tuple(Column(n, unit, _ENU, f"agent {{agent}} {what} {axis}{tail}")
                 for n, axis in zip(names, ("x (east)", "y (north)", "z (up)"), strict=True))


def _euler(names: tuple[str, str, str], what: str, note: str = "") -> tuple[Column, ...]:
    """Three attitude columns of an agent: ``what`` roll, pitch, yaw."""
    tail = f": {note}" if note else ""
    return tuple(Column(n, "rad", _BODY, f"agent {{agent}} {what} {angle}{tail}")
                 for n, angle in zip(names, ("roll", "pitch", "yaw"), strict=True))


TIME_FIELD = Column("t", "s", "mission time",
                    "mission time of the instant, 0 when the formation starts to fly")
"""The first column."""

#: One agent's group of columns, in order (each log.csv column is ``a<id>_<name>``).
AGENT_FIELDS: tuple[Column, ...] = (
    *_xyz(("x", "y", "z"), "m", "position", "xi_i about the mission origin"),
    *_xyz(("vx", "vy", "vz"), "m/s", "velocity"),
    *_euler(("roll", "pitch", "yaw"), "measured", "yaw in (-pi, pi]"),
    *_euler(("roll_d", "pitch_d", "yaw_d"), "desired",
            "the attitude sent, yaw unwrapped (it may differ from the measured by whole turns)"),
    *_xyz(("ref_x", "ref_y", "ref_z"), "m", "reference",
          "where the law wants it, m(t) for the leader, xi_j + C_ji(t) for a follower of j"),
    *_xyz(("ex", "ey", "ez"), "m", "error",
          "e_n = xi_n - m(t) (35) for the leader, e_i = xi_i - xi_j - C_ji(t) (36) for a "
          "follower of j"),
    *_xyz(("rx", "ry", "rz"), "m/s^2", "commanded acceleration r_i"),
    Column("thrust", "1", "FLU body z",
           "agent {agent} normalised collective thrust sent, 0 (none) to 1 (full)"),
)

#: The station's deadlines at the tick, after the agents' columns (empty in lockstep).
TIMING_FIELDS: tuple[Column, ...] = (
    Column("tick_late_ms", "ms", _STATION,
           "real time: how long after its deadline the tick started; empty in lockstep"),
    Column("telemetry_age_ms", "ms", _STATION,
           "real time: the age of the oldest sample the tick flew on "
           "(gcs.timing.deadlines); empty in lockstep"),
    Column("compute_ms", "ms", _STATION,
           "real time: from the tick's start to this row; empty in lockstep"),
)

#: After them, the closest pair of the instant.
SEPARATION_FIELDS: tuple[Column, ...] = (
    Column("min_separation_m", "m", _ENU,
           "smallest distance between any two vehicles at this instant (lost vehicles left "
           "out); empty with fewer than two"),
)

_TRUTH_MEANINGS: dict[str, tuple[str, str]] = {
    "true_x": ("m", "true position x (east)"),
    "true_y": ("m", "true position y (north)"),
    "true_z": ("m", "true position z (up)"),
    "true_vx": ("m/s", "true velocity x (east)"),
    "true_vy": ("m/s", "true velocity y (north)"),
    "true_vz": ("m/s", "true velocity z (up)"),
}

#: Per agent, with the truth on, last: the simulator's truth (`gcs.estimation.truth`), in
#: TRUTH_COLUMNS order (a truth column without a meaning here fails at import).
TRUTH_FIELDS: tuple[Column, ...] = tuple(
    Column(name, _TRUTH_MEANINGS[name][0], _ENU,
           f"agent {{agent}} {_TRUTH_MEANINGS[name][1]} from the simulator (SIM_STATE or "
           "HIL_STATE_QUATERNION); empty without one")
    for name in TRUTH_COLUMNS
)


def log_columns(agents: Sequence[int], truth: bool = False) -> list[Column]:
    """Every column of log.csv for these agents, in column order (``truth``: with the
    truth columns)."""
    columns = [TIME_FIELD]
    columns += [c.of_agent(a) for a in agents for c in AGENT_FIELDS]
    columns += [*TIMING_FIELDS, *SEPARATION_FIELDS]
    if truth:
        columns += [c.of_agent(a) for a in agents for c in TRUTH_FIELDS]
    return columns
