"""The compiled telemetry sees one memory layout from warm-up to the end of a flight: a new
layout is a compilation of its own, seconds of wall time after the clock has started (in
lockstep longer than the station waits for an acknowledgement)."""

from __future__ import annotations

import dataclasses

import numpy as np

from vehicle_sim.airframes import airframe
from vehicle_sim.batch import BatchPhysics
from vehicle_sim.clock import StepTime
from vehicle_sim.fleet_frames import hot_frames
from vehicle_sim.origins import VehicleOrigins
from vehicle_sim.snapshot import Snapshot
from vehicle_sim.telemetry_kernel import target_telemetry

RATE = 500
N = 3


def _telemetry(physics: BatchPhysics, origins: VehicleOrigins, k: int) -> None:
    """Everything the emitter frames at step ``k`` (every hot stream of every vehicle)."""
    f = physics.fleet
    snap = Snapshot(k, StepTime(RATE), f.position, f.velocity, f.quaternion, f.rates,
                    f.specific_force, f.landed, origins, physics.command)
    snap.hot_blocks([(1 << 10) - 1] * N, [0] * N, [1, 2, 3], 1, [1] * N)
    _ = snap.target_quaternion


def test_land_and_disarm_on_the_numpy_step_path_compiles_nothing_new() -> None:
    """PX4's attitude loop with drag (the numpy step path): fly a second on setpoints, then
    disarm every vehicle; the telemetry's compiled functions gain no signature after the
    first step's telemetry (what warm-up compiles)."""
    params = dataclasses.replace(airframe("paper"), drag=1.0)
    physics = BatchPhysics(params, N, RATE)
    spawn = np.array([[0.0, 2.0 * i, 0.0] for i in range(N)])
    physics.fleet.reset(slice(None), spawn, np.zeros(N))
    origins = VehicleOrigins((47.0, 8.0, 400.0), spawn, False)
    _telemetry(physics, origins, 0)
    compiled = (len(hot_frames.signatures), len(target_telemetry.signatures))
    physics.use_px4[:] = True
    physics.flies_setpoints[:] = True
    hover = params.mass * params.gravity / params.max_thrust
    for i in range(N):
        physics.setpoints.update(i, 0.0, [1.0, 0.0, 0.0, 0.0], None, 1.2 * hover, 0)
    physics.step_many(0, RATE)
    _telemetry(physics, origins, RATE)
    assert (physics.fleet.position[:, 2] < -0.05).all()  # it flew: climbing at 0.2 g
    physics.flies_setpoints[:] = False
    physics.step_many(RATE, 10)
    _telemetry(physics, origins, RATE + 10)
    assert (len(hot_frames.signatures), len(target_telemetry.signatures)) == compiled
