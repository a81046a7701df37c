"""Template of a formation law kind: every agent tracks its own slot of the formation. Copy
this file into your own package, rename the class, change `command`.

A mission names the class by dotted path:

    law: gcs.control.templates.law_template:SlotTracking

The law: agent i's slot is xi_i* = m(t) + R(psi_m(t)) c_ni, where c_ni is its place relative
to the leader (m, leader-yaw frame; 0 for the leader) and psi_m the reference's yaw. A PD on
the slot error with the slot's acceleration fed forward,

    r_i  = -K_D (xi_i' - xi_i*') - K_P (xi_i - xi_i*) + xi_i*'',
    r_i' = -K_D (xi_i'' - xi_i*'') - K_P (xi_i' - xi_i*') + xi_i*'''

(xi_i'' as measured, else r_i by (7)), is the paper's (17) for the leader; a follower reads
the reference instead of its neighbours (unlike (23)): a virtual structure, which keeps the
shape around m(t) but does not move aside with a neighbour pushed off its slot.

The protocol (`gcs.control.protocols.FormationLaw`), in short: built once from a
`FormationSetup` (graph, rows' order, m(t), gains); ``command`` once per tick with the fleet's
state, rows in ``setup.agents`` order, ENU, SI units; returns a `FleetCommand`; ``errors``
gives command's e_i without changing anything; ``integral`` is the station's anti-windup hook.
"""

from __future__ import annotations

import numpy as np

from gcs.control.formation import offset, offset_jerk
from gcs.control.integral import PositionIntegral
from gcs.control.kinds import FormationSetup
from gcs.control.protocols import FleetCommand, FleetState, NeighbourDerivatives
from gcs.control.trajectory import unwrap


class SlotTracking:
    """Each row tracks its slot m(t) + R(psi_m) c_ni with its own gains (module docstring)."""

    def __init__(self, setup: FormationSetup) -> None:
        # everything the law needs, in row order (setup.agents: the leader first)
        self.trajectory = setup.trajectory
        offsets = setup.offsets()  # agent -> c_ni, m, leader-yaw frame
        self.c = [offsets[a] for a in setup.agents]
        self.kp = np.array([setup.gains[a].kp for a in setup.agents])  # (N, 3), 1/s^2
        self.kd = np.array([setup.gains[a].kd for a in setup.agents])  # (N, 3), 1/s
        n = len(setup.agents)
        # this law has no integral term (the mission's ki is ignored): an inactive state
        # keeps the station's anti-windup hold a no-op
        self.integral = PositionIntegral.inactive(n)
        self._last_yaw = np.full(n, np.nan)  # psi_d of the last command, for unwrapping

    def _slots(self, t: float, times: np.ndarray | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every row's slot at its own sample time: position, velocity, acceleration, jerk
        (N, 3), and (N, 4) the reference yaw with three derivatives."""
        n = len(self.c)
        out = [np.empty((n, 3)) for _ in range(4)]
        yaw = np.empty((n, 4))
        for k, c in enumerate(self.c):
            # in real time each row's sample has its own instant: its slot is taken there
            m = self.trajectory.sample(t if times is None else float(times[k]))
            big_c, big_c1, big_c2 = offset(c, m.yaw, m.yaw_rate, m.yaw_acceleration)
            big_c3 = offset_jerk(c, m.yaw, m.yaw_rate, m.yaw_acceleration, m.yaw_jerk)
            out[0][k] = m.position + big_c
            out[1][k] = m.velocity + big_c1
            out[2][k] = m.acceleration + big_c2
            out[3][k] = m.jerk + big_c3
            yaw[k] = (m.yaw, m.yaw_rate, m.yaw_acceleration, m.yaw_jerk)
        return out[0], out[1], out[2], out[3], yaw

    def command(self, t: float, state: FleetState,
                measured: NeighbourDerivatives | None = None,
                times: np.ndarray | None = None) -> FleetCommand:
        # measured (the neighbours' filtered derivatives) is of no use: no neighbour is read
        pos, vel, acc, jerk, yaw = self._slots(t, times)
        e = state.position - pos  # slot error, m
        e_dot = state.velocity - vel  # m/s
        r = -self.kd * e_dot - self.kp * e + acc
        own = state.own_acceleration(slice(None), r)  # xi_i'': measured, else r_i (7)
        r_dot = -self.kd * (own - acc) - self.kp * e_dot + jerk
        # psi_d continuous from tick to tick: unwrapped to the last one (first: the agent's)
        previous = np.where(np.isnan(self._last_yaw), state.yaw, self._last_yaw)
        psi = np.array([unwrap(p, y) for p, y in zip(previous, yaw[:, 0], strict=True)])
        self._last_yaw = psi
        return FleetCommand(r=r, r_dot=r_dot, yaw=psi, yaw_rate=yaw[:, 1].copy(),
                            yaw_acceleration=yaw[:, 2].copy(), yaw_jerk=yaw[:, 3].copy(),
                            error=e, error_rate=e_dot)

    def errors(self, t: float, state: FleetState,
               measured: NeighbourDerivatives | None = None,
               times: np.ndarray | None = None) -> np.ndarray:
        # command's e_i, without touching the yaw memory (the only state this law keeps)
        return state.position - self._slots(t, times)[0]
