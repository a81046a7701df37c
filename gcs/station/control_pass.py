"""One tick's computation, from the fleet's measurement to every vehicle's setpoint: no sockets.

Rows are agents in the graph's evaluation order (`FormationGraph.order()`, the leader first):
the order of the `FormationLaw` flown. Per tick:

1. `measure`: every vehicle's latest telemetry (LOCAL_POSITION_NED, ATTITUDE, HIGHRES_IMU;
   NED/FRD) placed in the mission's ENU frame (`gcs.estimation.fleet_placement`), low-passed
   where the mission asks for it (`gcs.estimation.telemetry_filter`);
2. `compute`: the laws level by level from the leader, (17) and (23)
   (`gcs.control.fleet`), at each row's own sample time on the mission clock (s), or, with the
   prediction, at the instant each setpoint will be flown (`gcs.estimation.prediction`); the
   rotor drag fed forward (`gcs.estimation.drag`), a vehicle back from an outage handed over
   from its own attitude (`gcs.control.handover`), the attitude lead (`gcs.control.lead`); then
   the mapping (6) or the exact thrust vector from r_i (ENU, m/s^2) and r_i' to attitude,
   feed-forward body rates (FRD, rad/s) and normalised thrust (`gcs.control.fleet_mapping`);
   the result is the tick's `SampleTable` (the record's row) and `targets`, what is sent;
3. `update_estimates`: the next tick's filtered derivatives (the "measured" neighbour
   option), hover-thrust and rotor-drag estimates from the new samples.

`refly` flies another fleet (a repaired graph) from the next tick on, the hover estimates
carried over by sysid.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from gcs.control.fleet import AgentRows, FleetCommand, FleetState
from gcs.control.fleet_derivatives import FleetDerivatives
from gcs.control.fleet_mapping import (
    FleetAttitudeTargets,
    FleetHoverThrust,
    TargetRows,
    attitude_targets,
    thrust_saturated,
)
from gcs.control.handover import Handover
from gcs.control.laws import Command
from gcs.control.lead import AttitudeLead
from gcs.control.mapping import AttitudeTarget
from gcs.control.protocols import FormationLaw
from gcs.estimation.acceleration_bias import AccelerationBias
from gcs.estimation.drag import drag_feed_forward
from gcs.estimation.fleet_placement import FleetMeasurement, FleetPlacement
from gcs.estimation.placement import Measurement
from gcs.estimation.prediction import FleetPrediction
from gcs.estimation.telemetry_filter import TelemetryFilter
from gcs.record.samples import SampleTable
from gcs.station.config import StationConfig
from gcs.station.vehicles import VehicleSetup
from gcs.timing.deadlines import VehicleClock
from gcs.timing.timesync import RoundTrip

__all__ = ["ControlPass"]

Latest = Sequence[Mapping[str, Any]]
"""Every row's latest MAVLink message per type, rows in the order flown."""


class ControlPass:
    """The fleet's computation of one tick (module docstring)."""

    def __init__(self, config: StationConfig, fleet: FormationLaw, setup: VehicleSetup,
                 handover: Handover | None = None,
                 clocks: Mapping[int, VehicleClock] | None = None,
                 round_trips: Mapping[int, RoundTrip] | None = None, *,
                 order: Sequence[int]) -> None:
        """order: the fleet's rows (the graph's evaluation order, leader first); setup: the
        vehicles' placements, hover thrusts and estimators (read at each tick:
        filled at bring-up); handover: the vehicles back from an outage (None: none ever);
        clocks, round_trips: every vehicle's, for the prediction (``config.predict``)."""
        self.cfg = config
        self.setup = setup
        self.handover = Handover() if handover is None else handover
        self.clocks: Mapping[int, VehicleClock] = {} if clocks is None else clocks
        self.round_trips: Mapping[int, RoundTrip] = {} if round_trips is None else round_trips
        self.dt = 1.0 / config.rate_hz
        self.lead = AttitudeLead(config.attitude_lead)
        self._filter = None if config.filter_hz is None else TelemetryFilter(config.filter_hz)
        # realtime, for autopilots that ignore the setpoint's stamp: the laws at the instant
        # each setpoint is flown (gcs.estimation.prediction); its stamps, ms, per vehicle
        self.prediction = FleetPrediction(config.speed) if config.predict else None
        self.stamp_ms: dict[int, int] = {}
        self.commanded: FleetCommand | None = None
        """The laws' latest output (rows in the order flown)."""
        self.commands: Mapping[int, Command] = {}
        self.targets: Mapping[int, AttitudeTarget] = {}
        """The latest setpoint of every agent."""
        self._fleet_hover: FleetHoverThrust | None = None
        self._start(fleet, order)

    def _start(self, fleet: FormationLaw, order: Sequence[int]) -> None:
        """Every per-row cache for ``fleet``'s rows (``order``), from nothing."""
        self.fleet = fleet
        self.order = [int(a) for a in order]
        self._placement: FleetPlacement | None = None
        tau = self.cfg.bias_tau
        self.bias = None if tau is None else AccelerationBias(len(self.order), tau)
        """The acceleration's slow biases (``bias_tau``), None when off (carried over a
        refly by `refly`)."""
        self._derivatives = FleetDerivatives(self.dt)
        self.fleet_targets: FleetAttitudeTargets | None = None

    def refly(self, fleet: FormationLaw, order: Sequence[int]) -> None:
        """Fly ``fleet`` from the next tick on: every per-row cache rebuilt in its order, the
        hover and acceleration-bias estimates carried over."""
        hover = dict(zip(self.order, self.hover_thrust().tolist(), strict=True))
        bias = (None if self.bias is None
                else dict(zip(self.order, self.bias.value.tolist(), strict=True)))
        self._start(fleet, order)
        if bias is not None and self.bias is not None:  # each vehicle keeps its own
            self.bias = AccelerationBias(len(self.order), self.bias.tau,
                                         value=np.array([bias.get(s, [0.0, 0.0])
                                                         for s in self.order]))
        if self._fleet_hover is not None:
            self._fleet_hover = FleetHoverThrust([hover[s] for s in self.order],
                                                 self._fleet_hover.tau, self._fleet_hover.g)

    # -- measurement ----------------------------------------------------------------------

    def measure(self, latest: Latest) -> FleetMeasurement:
        """Every row's latest telemetry placed in the mission ENU frame, filtered where asked
        (also a mapping sysid -> Measurement)."""
        if self._placement is None:
            self._placement = FleetPlacement(self.order, self.setup.placement,
                                             self.cfg.velocity_hz,
                                             mocap=self.cfg.position_source == "mocap")
        fm = self._placement.measure(latest)
        if self._filter is not None:
            fm = self._filter.apply(fm, None if self.commanded is None else self.commanded.r)
        if self.bias is None:
            return fm
        s = fm.state
        state = replace(s, acceleration=self.bias.correct(s.acceleration, s.yaw))
        return FleetMeasurement(fm.agents, fm.time, state, fm.roll, fm.pitch,
                                fm.specific_force_up, fm.imu_time)

    def in_order(self, meas: Mapping[int, Measurement], latest: Latest) -> FleetMeasurement:
        """``meas`` as arrays in the order flown (a measurement of `measure` already is; one
        taken before a refly is gathered again, its specific force from ``latest``)."""
        if isinstance(meas, FleetMeasurement) and meas.agents == self.order:
            return meas
        imus = [m.get("HIGHRES_IMU") for m in latest]
        return FleetMeasurement.from_measurements(
            self.order, meas, [np.nan if i is None else -i.zacc for i in imus])

    # -- the laws and the mapping -----------------------------------------------------------

    def compute(self, fm: FleetMeasurement, times: np.ndarray) -> SampleTable:
        """All agents' commands for one tick: the laws level by level from the leader, then
        the mapping, for the whole fleet at once. ``fm`` in the order flown; ``times`` (N,)
        each row's sample time on the mission clock, s."""
        # each row's sample time on the mission clock: the leader's is its reference time,
        # and a follower's law (23) moves its neighbours' states to its own sample time
        cfg = self.cfg
        measured = None
        if cfg.neighbour_acceleration == "measured":
            measured = self._derivatives.value  # None until the first estimate
        state, flown_at = fm.state, times
        if self.prediction is not None:
            state, h = self._predict(fm)
            flown_at = times + h
        cmd = self.commanded = self.fleet.command(float(flown_at[0]), state, measured, flown_at)
        r, r_dot = drag_feed_forward(cmd.r, cmd.r_dot, state.velocity, cfg.drag_compensation,
                                     [self.setup.drag.get(s) for s in self.order])
        if self.bias is not None:  # what each vehicle flies short of, sent on top
            r, r_dot = self.bias.compensate(r, r_dot, fm.state.yaw, fm.state.yaw_rate)
        # a vehicle back from an outage: from its own attitude into the law's
        r, r_dot = self.handover.apply(float(times[0]), self.order, r, r_dot,
                                       fm.roll, fm.pitch, cmd.yaw, cfg.mapping)
        r = self.lead(r, r_dot, 1.0 / cfg.rate_hz)
        targets = attitude_targets(r, r_dot, cmd.yaw, cmd.yaw_rate, self.hover_thrust(),
                                   cfg.mapping)
        self.fleet_targets = targets
        self.fleet.integral.hold[:] = thrust_saturated(targets.thrust)  # anti-windup
        self.commands = AgentRows(self.order, cmd.command)
        self.targets = TargetRows(self.order, targets)
        s = fm.state
        # the law's error is the paper's (35)/(36), with the measured neighbour yaw; the
        # record's is the measured state's at its own time, also when the laws flew ahead
        error = cmd.error if self.prediction is None else self.fleet.errors(
            float(times[0]), s, measured, times)
        return SampleTable.of(self.order, s.position, s.velocity,
                              np.column_stack([fm.roll, fm.pitch, s.yaw]),
                              np.column_stack([targets.roll, targets.pitch, targets.yaw]),
                              s.position - error, error, cmd.r, targets.thrust)

    def _predict(self, fm: FleetMeasurement) -> tuple[FleetState, np.ndarray]:
        """Every row's state at the instant its setpoint will be flown, and the horizons, s;
        the setpoints are stamped with that instant (gcs.estimation.prediction)."""
        assert self.prediction is not None
        placement = self._placement
        yaw_acc = (np.zeros(len(self.order)) if placement is None
                   else -placement.yaw_acceleration.value)  # NED psi'' -> ENU
        state, h = self.prediction.predict(self.order, fm.time, fm.state, time.monotonic(),
                                           self.clocks, self.round_trips, self.commanded,
                                           yaw_acc)
        ms = np.round(1e3 * fm.time).astype(int) + np.round(1e3 * h).astype(int)
        self.stamp_ms = dict(zip(self.order, ms.tolist(), strict=True))
        return state, h

    def hover_thrust(self) -> np.ndarray:
        """Every row's normalised hover thrust: the in-flight estimate or the parameter."""
        setup = self.setup
        if self.cfg.hover_thrust == "estimate" and setup.estimators:
            if self._fleet_hover is None:
                ests = [setup.estimators[s] for s in self.order]
                self._fleet_hover = FleetHoverThrust([e.value for e in ests], ests[0].tau,
                                                     ests[0].g)
            return self._fleet_hover.value
        return np.array([setup.hover[s] for s in self.order])

    # -- the estimates ----------------------------------------------------------------------

    def update_estimates(self, fm: FleetMeasurement, spacing: Mapping[int, float],
                         latest: Latest) -> None:
        """Filtered derivatives of every agent's telemetry (the "measured" neighbour option)
        and the hover-thrust estimates from the thrust last sent, each row fed its new
        sample with its real spacing (vehicle s since the previous one); a repeated sample
        (spacing 0) changes nothing. ``latest`` gives the rotor-drag estimates their
        accelerometer samples (HIGHRES_IMU, FRD, m/s^2)."""
        dt = np.array([spacing[s] for s in self.order])
        if self.cfg.neighbour_acceleration == "measured":
            self._derivatives.update(fm.state.velocity, fm.state.yaw_rate, dt)
        if self.fleet_targets is not None and self.cfg.hover_thrust == "estimate":
            self.hover_thrust()  # the estimates start from the estimators' initial values
            if self._fleet_hover is not None:
                airborne = fm.state.position[:, 2] > 0.2
                self._fleet_hover.update(dt, self.fleet_targets.thrust,
                                         fm.specific_force_up, airborne)
        if self.bias is not None:
            self.bias.update(dt, fm.state.velocity, fm.state.yaw, fm.state.position[:, 2] > 0.2)
        drags = self.setup.drag
        for k, sysid in enumerate(self.order if drags else ()):
            drag = drags.get(sysid)
            imu = latest[k].get("HIGHRES_IMU")
            if drag is not None and imu is not None and dt[k] > 0.0:
                f_flu = np.array([imu.xacc, -imu.yacc, -imu.zacc])
                drag.update(float(dt[k]), f_flu, fm.state.velocity[k], float(fm.roll[k]),
                            float(fm.pitch[k]), float(fm.state.yaw[k]),
                            bool(fm.state.position[k, 2] > 0.2))

    def describe_estimates(self) -> list[str]:
        """The record's lines on what the flight estimated: every vehicle's hover thrust and
        rotor drag, and the integral terms -K_I z (ENU, m/s^2) when the integral is on."""
        hover = dict(zip(self.order, self.hover_thrust().tolist(), strict=True))
        drag = self.setup.drag
        lines = ["station: in-flight estimates: " + ", ".join(
            f"vehicle {s} hover thrust {hover[s]:.4f}"
            + (f" rotor drag {drag[s].value:.3f}/s" if s in drag else "")
            for s in self.order)]  # fmt: skip
        if self.bias is not None:  # yaw frame: x ahead, y to the left
            b = self.bias
            lines.append("station: acceleration biases (yaw frame, m/s^2): " + ", ".join(
                f"vehicle {s} [{b.value[k, 0]:+.4f}, {b.value[k, 1]:+.4f}]"
                for k, s in enumerate(self.order)))
        integral = self.fleet.integral
        if integral.active:  # -K_I z: what the integral holds against
            terms = -integral.ki * integral.z
            lines.append("station: integral terms -K_I z (ENU, m/s^2): " + ", ".join(
                f"vehicle {s} [{', '.join(f'{v:+.4f}' for v in terms[k])}]"
                for k, s in enumerate(self.order)))
        return lines
