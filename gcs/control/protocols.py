"""The two plug-in points of the control core and the values that cross them: a reference
trajectory m(t) (`Trajectory`) and an outer-loop formation law for the whole fleet
(`FormationLaw`).

Frames and units, everywhere: ENU world (x east, y north, z up), metres, seconds, radians;
yaw psi counter-clockwise from east; body rates in FLU. Time t is mission time, s, on the
leader's clock (0 at the start of the formation flight).

A *kind* is what a mission file names, and builds one of these (`gcs.control.kinds`):

- a trajectory kind (``trajectory: {kind: ..., <parameters>}``) is called with the block's
  parameters as keywords (every key but ``kind``, as YAML gives them) and returns a
  `Trajectory`. Shipped: lemniscate, circle, hover, line, waypoints (`gcs.control.trajectory`);
  a user's own by dotted path, ``kind: mypackage.traj:MyTrajectory``;
- a law kind (``law: ...``) is called with one `gcs.control.kinds.FormationSetup` (the graph,
  the rows' order, the leader's trajectory, every agent's gains) and returns a
  `FormationLaw`. Shipped: ``paper``, laws (17) and (23) in one vectorised pass
  (`gcs.control.fleet.FormationFleet`); a user's own by ``law: mypackage.laws:MyLaw``.

Call timing. Once per outer-loop tick (``rate_hz``, 50 Hz by default) the station samples
every vehicle, calls ``law.command(t, state, measured, times)`` exactly once, maps the r_i it
returns to attitude and thrust (6) with the feed-forward terms, and sends the setpoints. The
law samples the trajectory itself, at whatever times it needs, so `Trajectory.sample` must be
a pure function of t. With the station's latency prediction on, ``law.errors`` is called once
more per tick on the measured state, and must leave the law as it was. After a vehicle is
lost the station builds a fresh law of the same kind for the repaired graph
(`gcs.safety.graph_repair`); its memory starts again.

Copyable working examples: `gcs.control.templates`; every implementation passes the
contracts of ``tests/control/test_contracts.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from gcs.control.integral import PositionIntegral


@dataclass(frozen=True)
class FlatOutput:
    """One sample of a reference trajectory, ENU world, SI units."""

    position: np.ndarray
    """m(t), (3,), m."""
    velocity: np.ndarray
    """m'(t), (3,), m/s."""
    acceleration: np.ndarray
    """m''(t), (3,), m/s^2."""
    jerk: np.ndarray
    """m'''(t), (3,), m/s^3."""
    snap: np.ndarray
    """m''''(t), (3,), m/s^4."""
    yaw: float
    """psi_nd, rad, ENU (counter-clockwise from east), in (-pi, pi]."""
    yaw_rate: float
    """psi_nd', rad/s."""
    yaw_acceleration: float
    """psi_nd'', rad/s^2."""
    yaw_jerk: float = 0.0
    """psi_nd''', rad/s^3 (for the time derivative of C'' in the follower feed-forward)."""


@runtime_checkable
class Trajectory(Protocol):
    """The leader's reference m(t) with its analytic derivatives: any object with `sample`.

    The paper's leader law (17) uses m, m', m''; the attitude-rate feed-forward m'''; a
    heading-following yaw's acceleration m''' and its derivative m''''. Each derivative must
    be the time derivative of the one before (the contract tests compare them with central
    differences), and the yaw and its three derivatives likewise."""

    def sample(self, t: float) -> FlatOutput:
        """The flat output at mission time t, s. Called at any t (also before 0 and past the
        flight's end), repeatedly and in any order: a pure function of t."""
        ...


@dataclass(frozen=True)
class Command:
    """Output of a law for one agent (a row of `FleetCommand`)."""

    r: np.ndarray
    """Auxiliary acceleration r_i, ENU, m/s^2 (eq. 7: xi_i'' = r_i)."""
    r_dot: np.ndarray
    """r_i', ENU, m/s^3 (for the attitude-rate feed-forward)."""
    yaw: float
    """psi_id, rad, ENU, unwrapped (continuous from one command to the next)."""
    yaw_rate: float
    """psi_id', rad/s."""
    yaw_acceleration: float
    """psi_id'', rad/s^2."""
    yaw_jerk: float = 0.0
    """psi_id''', rad/s^3 (lets a follower of this agent form C''' exactly)."""
    error: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Position error e_i of (35)/(36), ENU, m (mean over the edges for several neighbours)."""
    error_rate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """e_i', ENU, m/s."""


@dataclass(frozen=True)
class FleetState:
    """What the station knows of every agent, one row each, ENU world (AgentState by rows)."""

    position: np.ndarray
    """(N, 3) xi_i, m."""
    velocity: np.ndarray
    """(N, 3) xi_i', m/s."""
    yaw: np.ndarray
    """(N,) psi_i, rad, counter-clockwise from east."""
    yaw_rate: np.ndarray
    """(N,) psi_i', rad/s."""
    acceleration: np.ndarray
    """(N, 3) xi_i'' as measured, m/s^2; a row of NaN where unknown (then r_i' assumes
    xi_i'' = r_i (7), see `AgentState.acceleration`)."""

    def own_acceleration(self, rows: slice, r: np.ndarray) -> np.ndarray:
        """xi_i'' for r_i' on `rows`: the measured one where known, else r_i."""
        a = self.acceleration[rows]
        return np.where(np.isnan(a), r, a)


@dataclass(frozen=True)
class FleetCommand:
    """A law's output for every agent (Command by rows)."""

    r: np.ndarray
    """(N, 3) auxiliary acceleration r_i, ENU, m/s^2."""
    r_dot: np.ndarray
    """(N, 3) r_i', m/s^3."""
    yaw: np.ndarray
    """(N,) psi_id, rad, unwrapped."""
    yaw_rate: np.ndarray
    """(N,) psi_id', rad/s."""
    yaw_acceleration: np.ndarray
    """(N,) psi_id'', rad/s^2."""
    yaw_jerk: np.ndarray
    """(N,) psi_id''', rad/s^3."""
    error: np.ndarray
    """(N, 3) e_i of (35)/(36), m (mean over the edges)."""
    error_rate: np.ndarray
    """(N, 3) e_i', m/s."""

    def command(self, k: int) -> Command:
        """Row k as the per-agent Command."""
        return Command(self.r[k], self.r_dot[k], float(self.yaw[k]), float(self.yaw_rate[k]),
                       float(self.yaw_acceleration[k]), float(self.yaw_jerk[k]),
                       self.error[k], self.error_rate[k])


@dataclass(frozen=True)
class NeighbourDerivatives:
    """What each agent offers its followers beyond its measured state: xi_j'' (N, 3), xi_j'''
    (N, 3), psi_j'' (N,) and psi_j''' (N,) - the "measured" option's filtered derivatives."""

    acceleration: np.ndarray
    jerk: np.ndarray
    yaw_acceleration: np.ndarray
    yaw_jerk: np.ndarray


@runtime_checkable
class FormationLaw(Protocol):
    """The outer position loop of every agent at once. Built by its kind from a
    `gcs.control.kinds.FormationSetup`; rows of every array in and out are the setup's
    ``agents`` (the graph's evaluation order, the leader in row 0), N of them."""

    integral: PositionIntegral
    """Each row's integral state (`gcs.control.integral`). Every tick the station sets
    ``integral.hold`` ((N,) bool) True on rows whose thrust saturated (anti-windup), and at
    the end of the flight reports ``-integral.ki * integral.z`` when ``integral.active``. A law
    without an integral term keeps ``PositionIntegral.inactive(N)``."""

    def command(self, t: float, state: FleetState,
                measured: NeighbourDerivatives | None = None,
                times: np.ndarray | None = None) -> FleetCommand:
        """Every agent's command for this tick; called once per tick, t increasing.

        t: mission time, s, of the leader's sample (the paper samples m(t) there).
        state: every row's measured (or, with prediction, predicted) state, ENU.
        measured: filtered derivatives of every row's telemetry when the mission sets
        ``neighbour_acceleration: measured``, else None (use the commanded ones).
        times: (N,) each row's own sample time, s, on the same clock, or None when the
        samples are simultaneous (lockstep).

        Returns r_i (m/s^2) with r_i' (m/s^3) for the rate feed-forward, the desired yaw
        psi_id (rad, unwrapped: continuous from tick to tick) with three derivatives, and the
        formation error e_i (m) with its rate (m/s), the error the record logs. Every value
        finite, shapes as in `FleetCommand`."""
        ...

    def errors(self, t: float, state: FleetState,
               measured: NeighbourDerivatives | None = None,
               times: np.ndarray | None = None) -> np.ndarray:
        """(N, 3) the e_i, m, that `command` would return for these arguments, leaving the
        law unchanged (memory, integral): the record's error of the measured state when the
        station flew the law on a predicted one."""
        ...
