# 25 quad-rotors in a 5 x 5 grid, 1.5 m apart, the leader R13 at its centre, flying a slow
# circle: the grid turns with the leader's heading. Every follower reads only the leader
# (leader-centred graph), so the station runs 25 independent laws per step.
name: swarm25
description: >-
  5 x 5 grid (spacing 1.5 m) around leader R13 on a circle of radius 8 m at 3 m, period 160 s
  (0.31 m/s at the leader, 0.45 m/s at the outer corners).

vehicles:
  # Row r, column c (0..4) is R(5r + c + 1) with grid offset (1.5 (c - 2), 1.5 (r - 2)) in
  # the leader's yaw frame. m(0) = (8, 0) heading north (psi = pi/2): the slot of offset
  # (dx, dy) is (8 - dy, dx); each vehicle starts on the ground at its slot.
  - {id: 1, start: {x: 11.0, y: -3.0, yaw_deg: 90.0}}
  - {id: 2, start: {x: 11.0, y: -1.5, yaw_deg: 90.0}}
  - {id: 3, start: {x: 11.0, y: 0.0, yaw_deg: 90.0}}
  - {id: 4, start: {x: 11.0, y: 1.5, yaw_deg: 90.0}}
  - {id: 5, start: {x: 11.0, y: 3.0, yaw_deg: 90.0}}
  - {id: 6, start: {x: 9.5, y: -3.0, yaw_deg: 90.0}}
  - {id: 7, start: {x: 9.5, y: -1.5, yaw_deg: 90.0}}
  - {id: 8, start: {x: 9.5, y: 0.0, yaw_deg: 90.0}}
  - {id: 9, start: {x: 9.5, y: 1.5, yaw_deg: 90.0}}
  - {id: 10, start: {x: 9.5, y: 3.0, yaw_deg: 90.0}}
  - {id: 11, start: {x: 8.0, y: -3.0, yaw_deg: 90.0}}
  - {id: 12, start: {x: 8.0, y: -1.5, yaw_deg: 90.0}}
  - {id: 13, start: {x: 8.0, y: 0.0, yaw_deg: 90.0}}
  - {id: 14, start: {x: 8.0, y: 1.5, yaw_deg: 90.0}}
  - {id: 15, start: {x: 8.0, y: 3.0, yaw_deg: 90.0}}
  - {id: 16, start: {x: 6.5, y: -3.0, yaw_deg: 90.0}}
  - {id: 17, start: {x: 6.5, y: -1.5, yaw_deg: 90.0}}
  - {id: 18, start: {x: 6.5, y: 0.0, yaw_deg: 90.0}}
  - {id: 19, start: {x: 6.5, y: 1.5, yaw_deg: 90.0}}
  - {id: 20, start: {x: 6.5, y: 3.0, yaw_deg: 90.0}}
  - {id: 21, start: {x: 5.0, y: -3.0, yaw_deg: 90.0}}
  - {id: 22, start: {x: 5.0, y: -1.5, yaw_deg: 90.0}}
  - {id: 23, start: {x: 5.0, y: 0.0, yaw_deg: 90.0}}
  - {id: 24, start: {x: 5.0, y: 1.5, yaw_deg: 90.0}}
  - {id: 25, start: {x: 5.0, y: 3.0, yaw_deg: 90.0}}
leader: 13

formation:
  offsets:
    1: [-3.0, -3.0, 0.0]
    2: [-1.5, -3.0, 0.0]
    3: [0.0, -3.0, 0.0]
    4: [1.5, -3.0, 0.0]
    5: [3.0, -3.0, 0.0]
    6: [-3.0, -1.5, 0.0]
    7: [-1.5, -1.5, 0.0]
    8: [0.0, -1.5, 0.0]
    9: [1.5, -1.5, 0.0]
    10: [3.0, -1.5, 0.0]
    11: [-3.0, 0.0, 0.0]
    12: [-1.5, 0.0, 0.0]
    14: [1.5, 0.0, 0.0]
    15: [3.0, 0.0, 0.0]
    16: [-3.0, 1.5, 0.0]
    17: [-1.5, 1.5, 0.0]
    18: [0.0, 1.5, 0.0]
    19: [1.5, 1.5, 0.0]
    20: [3.0, 1.5, 0.0]
    21: [-3.0, 3.0, 0.0]
    22: [-1.5, 3.0, 0.0]
    23: [0.0, 3.0, 0.0]
    24: [1.5, 3.0, 0.0]
    25: [3.0, 3.0, 0.0]

trajectory:
  kind: circle
  radius: 8.0
  altitude: 3.0
  period: 160.0

rate_hz: 50
duration: 160.0
clock: {mode: lockstep}

# Measured in lockstep (formation run missions/swarm25.yaml; deterministic) from t = 40 s
# (settled) to the end: leader 0.008 mm, worst follower 0.009 mm max (the circle is slow:
# 0.02 m/s^2 centripetal at the leader, so the small-angle mapping costs next to nothing);
# closest pair 1.26 m (R12 and R13, t = 3.6 s, climbing; 1.5 m in the grid). Bounds: 0.1 mm,
# about 10x the measurement; separation 1 m.
expect:
  from_s: 40.0
  leader: {max_mm: 0.1}
  formation: {max_mm: 0.1}
  min_separation_m: 1.0
