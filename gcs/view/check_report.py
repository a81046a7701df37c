"""What `formation check MISSION` prints: the graph, its Laplacian (8), the gains and the
closed-loop eigenvalues of M (43)-(45); the safety rules; each agent's slot at t = 0 and how
far its start is from it; and the window and bounds the run will be judged by.

Positions are ENU, m (x east, y north, z up), in the mission's frame; yaw is counter-clockwise
from east. The slot of the leader at t = 0 is m(0); a follower's is m(0) + R(psi_n(0)) c_ni
(c_ni the sum of the labels from the leader, `FormationGraph.offsets_from_leader`).

A start is flagged when the first command it gets asks for more than `GRACEFUL_ACCEL` (0.5 g):
the first command of law (17)/(23) with every vehicle at rest at its start
(`first_commands`; per axis, the agent's gains). Measured in lockstep, the paper's mission
with follower R1 started further east (40 s of missions/paper_lemniscate.yaml each):

    start off its slot   r(0)          tilt asked (6)   R1's worst |e_z|, 2-12 s   < 5 cm from
    1.50 m (as shipped)  1.55 m/s^2      2 deg           2 mm                      5.98 s
    4.73 m               4.79 m/s^2     27 deg          35 mm                      9.74 s
    10.10 m              10.2 m/s^2     59 deg         180 mm                     10.6 s

Mapping (6) tilts by r / g rad and does not tilt-compensate the thrust: past 0.5 g the tilt
passes 27 deg and the vehicle sinks faster than the vertical loop lifts it (cos 59 deg = 0.52),
and the transient is the mapping's, not the law's. (Both far starts also swept R1 within
0.36 m of R2: a start far off is a path across the formation too.)
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from gcs.constants import G
from gcs.control.formation import FormationGraph, offset
from gcs.control.stability import check_stability
from gcs.mission.schema import Mission

__all__ = ["GRACEFUL_ACCEL", "check_lines", "first_commands", "slots_at_start"]

GRACEFUL_ACCEL = 0.5 * G
"""m/s^2: the largest first command the gains converge from gracefully (module docstring)."""


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:g}" for x in np.asarray(v, dtype=float)) + "]"


def _xyz(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:+.2f}" for x in np.asarray(v, dtype=float)) + ")"


def slots_at_start(mission: Mission, graph: FormationGraph
                   ) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Each agent's slot at t = 0: (position, velocity, acceleration), ENU m, m/s, m/s^2."""
    ref = mission.build_trajectory().sample(0.0)
    c_n = graph.offsets_from_leader()
    out = {}
    for i in graph.vertices:
        c, c1, c2 = offset(c_n[i], ref.yaw, ref.yaw_rate, ref.yaw_acceleration)
        out[i] = (ref.position + c, ref.velocity + c1, ref.acceleration + c2)
    return out


def _graph_lines(mission: Mission, graph: FormationGraph) -> Iterator[str]:
    yield (f"mission {mission.name}: {len(mission.vehicles)} vehicles, leader {graph.leader}")
    yield (f"trajectory: {mission.trajectory.kind}, duration {mission.duration:g} s, "
           f"{mission.rate_hz:g} Hz, mapping {mission.mapping}, clock {mission.clock.mode}")
    yield ("formation graph (edge j -> i: agent i follows j, label c_ji in the leader's yaw "
           "frame, ENU m):")
    for (j, i), c in sorted(graph.labels.items()):
        yield f"  {j} -> {i}: [{c[0]:+.4f}, {c[1]:+.4f}, {c[2]:+.4f}]"
    yield "Laplacian (8):"
    for row in graph.laplacian():
        yield "  " + " ".join(f"{v:+.0f}" for v in row)
    back = graph.back_edges()
    if back:
        yield ("a cycle among the followers (" + ", ".join(f"{i} reads {j}" for j, i in back)
               + ", evaluated after it): the station solves all followers together each "
               "tick, each with its neighbours' r_j of that tick")


def _gain_lines(mission: Mission, graph: FormationGraph) -> Iterator[str]:
    yield "gains (position kp, kd, ki per axis; attitude kp, kd roll/pitch/yaw):"
    integrals = 0
    for i in graph.vertices:
        pos, akp, akd = mission.gains_for(i)
        integral = ""
        if np.any(pos.ki > 0.0):
            integrals += int(np.count_nonzero(pos.ki))
            integral = f" (clamp {_vec(pos.limit)} m/s^2, zone {_vec(pos.zone)} m)"
        yield (f"  agent {i}: kp {_vec(pos.kp)} kd {_vec(pos.kd)} ki {_vec(pos.ki)}{integral}  "
               f"attitude kp {_vec(akp)} kd {_vec(akd)}")
    eig = check_stability(graph, [mission.gains_for(i)[0] for i in graph.vertices])
    uniq = np.unique(np.round(eig, 6))
    states = f", {integrals} of them integral states" if integrals else ""
    yield (f"closed-loop eigenvalues of M (43)-(45), {len(eig)} in all{states}, distinct: "
           + ", ".join(f"{z.real:+.4f}{z.imag:+.4f}j" for z in uniq))
    yield f"stable: max real part {eig.real.max():+.4f} < 0"
    ringing = eig[eig.imag > 1e-9]
    if ringing.size:
        # stable is not all: a lightly damped mode rings at its frequency whenever a
        # disturbance (an estimator's error, a gust) has some there
        damping = -ringing.real / np.abs(ringing)
        k = int(np.argmin(damping))
        yield (f"least damped mode: damping {damping[k]:.2f} at "
               f"{ringing[k].imag / (2.0 * np.pi):.3f} Hz")


def _safety_line(mission: Mission) -> str:
    sf = mission.safety
    order = sf.promotion_order or [i for i in mission.ids if i != mission.leader]
    fence = sf.geofence
    promote = f" (order {', '.join(map(str, order))})" if sf.leader_loss == "promote" else ""
    separation = f"{sf.min_separation_m:g} m" if sf.min_separation_m else "not enforced"
    where = f"{list(fence.min)} to {list(fence.max)} m" if fence else "none"
    ahead = f" (looking {sf.stop_horizon_s:g} s ahead)" if sf.min_separation_m or fence else ""
    return (f"on loss: a vehicle silent {sf.vehicle_timeout_s:g} s is lost; leader loss "
            f"{sf.leader_loss}{promote}; min separation {separation}; geofence {where}{ahead}")


def first_commands(mission: Mission, graph: FormationGraph) -> dict[int, np.ndarray]:
    """r_i(0), m/s^2 ENU: the first command of law (17) / (23) with every vehicle at rest at
    its start (velocity and yaw rate 0, yaw as started; a neighbour's acceleration is its
    command, the default ``neighbour_acceleration``). The leader's is m''(0) + kd m'(0) +
    kp (m(0) - start); a follower's the mean over its neighbours j of r_j(0) +
    kp (start_j + R(psi_j) c_ji - start_i)."""
    ref = mission.build_trajectory().sample(0.0)
    start = {v.id: np.array([v.start.x, v.start.y, v.start.z]) for v in mission.vehicles}
    yaw = {v.id: float(np.radians(v.start.yaw_deg)) for v in mission.vehicles}
    r: dict[int, np.ndarray] = {}
    for i in graph.order():
        gains = mission.gains_for(i)[0]
        if i == graph.leader:
            r[i] = ref.acceleration + gains.kd * ref.velocity + gains.kp * (
                ref.position - start[i])
            continue
        terms = [r.get(j, np.zeros(3)) + gains.kp * (
            start[j] + offset(graph.labels[(j, i)], yaw[j], 0.0, 0.0)[0] - start[i])
            for j in graph.neighbours(i)]
        r[i] = np.mean(terms, axis=0)
    return r


def _start_lines(mission: Mission, graph: FormationGraph) -> Iterator[str]:
    slots = slots_at_start(mission, graph)
    first = first_commands(mission, graph)
    climb = (f"; a {mission.takeoff.altitude:g} m climb comes first"
             if mission.takeoff is not None else "")
    yield (f"slots at t = 0 (ENU m) and the first command r(0) of the law, every vehicle at "
           f"rest at its start{climb}:")
    warnings = []
    for v in mission.vehicles:
        slot = slots[v.id][0]
        start = np.array([v.start.x, v.start.y, v.start.z])
        r0 = float(np.linalg.norm(first[v.id]))
        role = "leader m(0)" if v.id == graph.leader else "m(0) + R(psi_n(0)) c_ni"
        distance = float(np.linalg.norm(slot - start))
        yield (f"  agent {v.id}: slot {_xyz(slot)} ({role}), start {_xyz(start)}: "
               f"{distance:.2f} m off, r(0) {r0:.2f} m/s^2")
        if r0 > GRACEFUL_ACCEL:
            tilt = np.degrees(np.linalg.norm(first[v.id][:2]) / G)  # mapping (6): r_h / g rad
            warnings.append(
                f"warning: agent {v.id} starts {distance:.2f} m from its slot and is first asked "
                f"for {r0:.1f} m/s^2 ({r0 / G:.2f} g > {GRACEFUL_ACCEL / G:.1f} g, a {tilt:.0f} "
                "deg tilt in (6)): a transient it does not converge from gracefully; start it "
                "nearer its slot")
    yield from warnings


def _expect_lines(mission: Mission) -> Iterator[str]:
    expect = mission.expect
    if expect is None:
        yield "no expectations: the run will not be judged"
        return
    start = mission.expectation_start()
    yield (f"judged: errors over {start:g}-{mission.duration:g} s (mission time); "
           f"separation over the whole flight")
    for role, bound in (("leader", expect.leader), ("formation", expect.formation)):
        for kind, value in (("max_mm", bound.max_mm), ("rms_mm", bound.rms_mm)):
            if value is not None:
                yield f"  expect {role}.{kind} <= {value:g} mm"
    if expect.min_separation_m is not None:
        yield (f"  expect min_separation_m >= {expect.min_separation_m:g} m (while both are "
               f"more than {expect.airborne_above_m:g} m above their starts)")


def check_lines(mission: Mission) -> list[str]:
    """Every line of `formation check` for a mission that loaded (`gcs.run.missions`)."""
    graph = mission.graph()
    return [*_graph_lines(mission, graph), *_gain_lines(mission, graph), _safety_line(mission),
            *_start_lines(mission, graph), *_expect_lines(mission)]
