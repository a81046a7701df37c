# A chain (a tree, not a leader-centred graph): R1 follows R2, R2 follows the leader R3.
# Each follower reads only its own neighbour, and the same law (23) runs on every edge.
name: chain
description: >-
  Echelon of three on the paper's lemniscate: R2 keeps c32 = [-1.2, 0.6, 0] from the leader
  R3, and R1 keeps c21 = [-1.2, 0.6, 0] from R2 (so c31 = [-2.4, 1.2, 0] along the chain).

vehicles:
  # m(0) = (3, 0) heading north: slots m(0) + R(pi/2) c = (2.4, -1.2) and (1.8, -2.4).
  - {id: 1, start: {x: 1.8, y: -2.4, yaw_deg: 90.0}}
  - {id: 2, start: {x: 2.4, y: -1.2, yaw_deg: 90.0}}
  - {id: 3, start: {x: 3.0, y: 0.0, yaw_deg: 90.0}}
leader: 3

formation:
  edges:
    - {from: 3, to: 2, offset: [-1.2, 0.6, 0.0]}   # R2 follows R3
    - {from: 2, to: 1, offset: [-1.2, 0.6, 0.0]}   # R1 follows R2

trajectory:
  kind: lemniscate
  amplitude_x: 3.0
  amplitude_y: 1.5
  altitude: 1.5
  period: 60.0

rate_hz: 50
duration: 120.0
clock: {mode: lockstep}

# Measured in lockstep (formation run missions/chain.yaml: the flight is deterministic) over
# the second period, 60-120 s: leader 0.26 mm, worst follower 4.37 mm max (1.83 mm RMS);
# closest pair 1.11 m (R2 and R3, t = 3.6 s, climbing). Bounds: about 2-4x the measurement,
# so that a change that doubles an error fails, rounded to a plain number.
expect:
  leader: {max_mm: 1.0}
  formation: {max_mm: 10.0, rms_mm: 4.0}
  min_separation_m: 0.8
