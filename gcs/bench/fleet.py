"""Benchmark: the station's per-tick work for N agents, per agent (before) and fleet (after).

    python -m gcs.bench.fleet [--sizes 3 25 100 200] [--runs 7] [--ticks 50]

For each size and graph (leader-centred; a binary tree, log2 N levels deep) it times the
stages of one tick on pymavlink telemetry messages and prints the median over runs of each
run's median tick, in microseconds:
- place: telemetry -> ENU state (`Placement.measure` per vehicle vs `FleetPlacement`);
- control: laws (17)/(23) and the mapping (6) to attitude targets (the per-agent classes with
  `attitude_from_acceleration` vs `FormationFleet` with `attitude_targets`);
- record: `RunRecorder.log` of the tick's samples (AgentSample by agent vs one SampleTable);
- tick: place + control + samples + record, as the station's tick runs them.
Times are the thread's CPU time (what the tick costs; other processes' load on a shared
machine inflates wall time, not this) and, in a second table, wall time.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from collections.abc import Callable, Mapping
from functools import partial
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs.constants import DEFAULT_HOME
from gcs.control.fleet import FleetCommand, FormationFleet
from gcs.control.fleet_mapping import FleetAttitudeTargets, attitude_targets
from gcs.control.formation import FormationGraph
from gcs.control.laws import (
    PAPER_GAINS,
    Command,
    FollowerFormation,
    LeaderTracking,
    NeighbourState,
)
from gcs.control.mapping import AttitudeTarget, attitude_from_acceleration
from gcs.control.trajectory import Lemniscate
from gcs.estimation.fleet_placement import FleetMeasurement, FleetPlacement
from gcs.estimation.placement import GeodeticPoint, Measurement, Placement
from gcs.record.recorder import RunRecorder
from gcs.record.samples import AgentSample, SampleTable

ORIGIN = GeodeticPoint(*DEFAULT_HOME)


def graph_of(kind: str, n: int) -> FormationGraph:
    """Agents 1..n, leader 1: all following the leader, or a binary tree (i follows i // 2)."""
    if kind == "centred":
        return FormationGraph.leader_centred(1, {i: [1.5 * (i % 10), 1.5 * (i // 10), 0.0]
                                                 for i in range(2, n + 1)})
    return FormationGraph.tree(1, {i: (i // 2, [-1.0, 0.5 * (-1) ** i, 0.0])
                                   for i in range(2, n + 1)})


def telemetry(n: int, rng: np.random.Generator) -> list[dict[str, object]]:
    out = []
    for _ in range(n):
        p, v = rng.normal(0.0, 5.0, 3), rng.normal(0.0, 1.0, 3)
        out.append({
            "LOCAL_POSITION_NED": mavlink.MAVLink_local_position_ned_message(1000, *p, *v),
            "ATTITUDE": mavlink.MAVLink_attitude_message(1000, *rng.normal(0.0, 0.1, 3),
                                                         *rng.normal(0.0, 0.1, 3)),
            "HIGHRES_IMU": mavlink.MAVLink_highres_imu_message(
                0, *rng.normal(0.0, 0.5, 2), -9.81, *np.zeros(6), 1013.0, 0.0, 488.0, 20.0, 0),
        })
    return out


class Case:
    """One fleet: its graph, laws and telemetry, and the two ways of running a tick."""

    def __init__(self, kind: str, n: int) -> None:
        rng = np.random.default_rng(n)
        self.graph = graph_of(kind, n)
        self.order = self.graph.order()
        self.laws: dict[int, LeaderTracking | FollowerFormation] = {
            1: LeaderTracking(Lemniscate(), PAPER_GAINS)}
        for i in self.graph.followers:
            self.laws[i] = FollowerFormation(
                {j: self.graph.label(j, i) for j in self.graph.neighbours(i)}, PAPER_GAINS)
        self.latest = telemetry(n, rng)
        self.placement = {a: Placement(ORIGIN, ORIGIN) for a in self.order}
        self.neighbours = {i: self.graph.neighbours(i) for i in self.order}
        self.fleet = FormationFleet(self.order, self.laws)
        self.fleet_placement = FleetPlacement(self.order, self.placement)
        self.hover = np.full(n, 0.5)
        self._dir = tempfile.TemporaryDirectory()
        self.recorders = [RunRecorder(Path(self._dir.name) / name, sorted(self.order), 1, 1.0)
                          for name in ("before", "after")]
        self._t = 0.0

    def close(self) -> None:
        for rec in self.recorders:
            rec.close("finished", {}, [])
        self._dir.cleanup()

    def record(self, which: int, samples: Mapping[int, AgentSample]) -> None:
        self._t += 0.02
        self.recorders[which].log(self._t, samples)

    # -- before -------------------------------------------------------------------------
    def place_before(self) -> dict[int, Measurement]:
        return {a: self.placement[a].measure(m["LOCAL_POSITION_NED"], m["ATTITUDE"],
                                             m.get("HIGHRES_IMU"))
                for a, m in zip(self.order, self.latest, strict=True)}

    def control_before(self, meas: dict[int, Measurement]
                       ) -> tuple[dict[int, Command], dict[int, AttitudeTarget]]:
        commands: dict[int, Command] = {}
        targets: dict[int, AttitudeTarget] = {}
        for i in self.order:
            law, m = self.laws[i], meas[i]
            if isinstance(law, LeaderTracking):
                cmd = law.command(1.0, m.state)
            else:
                nbs: dict[int, NeighbourState] = {}
                for j in self.neighbours[i]:
                    c = commands[j]
                    nbs[j] = NeighbourState(meas[j].state, c.r, c.r_dot, c.yaw_acceleration,
                                            c.yaw_jerk)
                cmd = law.command(1.0, m.state, nbs)
            commands[i] = cmd
            targets[i] = attitude_from_acceleration(cmd.r, cmd.r_dot, cmd.yaw, cmd.yaw_rate,
                                                    0.5, "paper")
        return commands, targets

    def total_before(self) -> dict[int, AgentSample]:
        meas = self.place_before()
        commands, targets = self.control_before(meas)
        samples: dict[int, AgentSample] = {}
        for i in self.order:
            m, cmd, t = meas[i], commands[i], targets[i]
            samples[i] = AgentSample(m.state.position, m.state.velocity,
                                     np.array([m.roll, m.pitch, m.state.yaw]),
                                     np.array([t.roll, t.pitch, t.yaw]),
                                     m.state.position - cmd.error, cmd.error, cmd.r, t.thrust)
        return samples

    # -- after --------------------------------------------------------------------------
    def place_after(self) -> FleetMeasurement:
        return self.fleet_placement.measure(self.latest)

    def control_after(self, fm: FleetMeasurement
                      ) -> tuple[FleetCommand, FleetAttitudeTargets]:
        cmd = self.fleet.command(1.0, fm.state)
        return cmd, attitude_targets(cmd.r, cmd.r_dot, cmd.yaw, cmd.yaw_rate, self.hover)

    def total_after(self) -> SampleTable:
        fm = self.place_after()
        cmd, t = self.control_after(fm)
        s = fm.state
        return SampleTable.of(self.order, s.position, s.velocity,
                              np.column_stack([fm.roll, fm.pitch, s.yaw]),
                              np.column_stack([t.roll, t.pitch, t.yaw]),
                              s.position - cmd.error, cmd.error, cmd.r, t.thrust)

    def tick_before(self) -> None:
        self.record(0, self.total_before())

    def tick_after(self) -> None:
        self.record(1, self.total_after())


def median_tick(fn: Callable[[], object], ticks: int, runs: int) -> tuple[float, float]:
    """Median over runs of the median tick: (thread CPU time, wall time), s."""
    fn()  # warm caches (first trajectory sample, numpy dispatch)
    cpu, wall = [], []
    for _ in range(runs):
        c_times, w_times = [], []
        for _ in range(ticks):
            c0, w0 = time.thread_time(), time.perf_counter()
            fn()
            w_times.append(time.perf_counter() - w0)
            c_times.append(time.thread_time() - c0)
        cpu.append(statistics.median(c_times))
        wall.append(statistics.median(w_times))
    return statistics.median(cpu), statistics.median(wall)


STAGES = ("place", "control", "record", "tick")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[3, 25, 100, 200])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--ticks", type=int, default=50)
    args = parser.parse_args(argv)
    rows: list[tuple[str, int, int, list[tuple[float, float]]]] = []
    for kind in ("centred", "tree"):
        for n in args.sizes:
            c = Case(kind, n)
            meas, fm = c.place_before(), c.place_after()
            before_samples, after_samples = c.total_before(), c.total_after()
            fns: list[Callable[[], object]] = [
                c.place_before, c.place_after,
                partial(c.control_before, meas), partial(c.control_after, fm),
                partial(c.record, 0, before_samples), partial(c.record, 1, after_samples),
                c.tick_before, c.tick_after]
            rows.append((kind, n, 1 + len(c.fleet.levels),
                         [median_tick(f, args.ticks, args.runs) for f in fns]))
            c.close()
    for title, which in (("thread CPU time", 0), ("wall time", 1)):
        print(f"\nper tick, {title}, us (median of {args.runs} runs x {args.ticks} ticks); "
              "before = per agent, after = fleet")
        head = " | ".join(f"{s} before | {s} after" for s in STAGES)
        print(f"| graph | N | levels | {head} | tick speed-up |")
        print("| --- | ---: | ---: |" + " ---: |" * (2 * len(STAGES) + 1))
        for kind, n, depth, times in rows:
            v = [t[which] for t in times]
            cells = " | ".join(f"{1e6 * x:,.0f}" for x in v)
            print(f"| {kind} | {n} | {depth} | {cells} | {v[6] / v[7]:.0f}x |")
    print(f"\nlevels: the leader's plus the followers' (tree: ceil(log2(N + 1)) = "
          f"{math.ceil(math.log2(args.sizes[-1] + 1))} at N = {args.sizes[-1]})")


if __name__ == "__main__":
    main()
