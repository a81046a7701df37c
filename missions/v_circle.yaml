# Five agents in a V (a leader and two followers on each arm, 1 m apart along the arm at
# 45 deg behind it), flying a circle; the V turns with the leader's heading.
name: v_circle
description: >-
  Leader R1 on a circle of radius 5 m at 2.5 m, period 60 s, counter-clockwise; R2, R3 on the
  left arm and R4, R5 on the right arm of a V opening backwards at 45 degrees.

vehicles:
  # m(0) = (5, 0) heading north (psi = pi/2): a follower's slot is m(0) + R(pi/2) c1i, i.e.
  # (5 - c_y, c_x); they start on the ground a few centimetres off those slots.
  - {id: 1, start: {x: 5.0, y: 0.0, yaw_deg: 90.0}}
  - {id: 2, start: {x: 4.3, y: -0.7, yaw_deg: 90.0}}
  - {id: 3, start: {x: 3.6, y: -1.4, yaw_deg: 90.0}}
  - {id: 4, start: {x: 5.7, y: -0.7, yaw_deg: 90.0}}
  - {id: 5, start: {x: 6.4, y: -1.4, yaw_deg: 90.0}}
leader: 1

formation:
  # c1i = k [-cos(45 deg), +-sin(45 deg), 0], k = 1, 2 m (x ahead, y left, leader's yaw frame)
  offsets:
    2: [-0.70710678118655, 0.70710678118655, 0.0]
    3: [-1.41421356237310, 1.41421356237310, 0.0]
    4: [-0.70710678118655, -0.70710678118655, 0.0]
    5: [-1.41421356237310, -1.41421356237310, 0.0]

trajectory:
  kind: circle
  radius: 5.0
  altitude: 2.5
  period: 60.0

gains:
  position: {kp: 1.0, kd: 1.0}
  attitude: {kp: 2.0, kd: 3.0}

mapping: exact
rate_hz: 50
duration: 60.0
clock: {mode: lockstep}

# Measured in lockstep (formation run missions/v_circle.yaml; deterministic) over 30-60 s,
# after half a period to settle: leader 0.001 mm, worst follower 0.0012 mm max (the exact
# mapping leaves only numerical error); closest pair 0.79 m (R1 and R4, t = 3.0 s, climbing;
# 1 m apart in the V). Bounds: 0.05 mm still catches any mismatch between the mapping and the
# vehicle (the paper's mapping (6) gives millimetres here); separation with 0.19 m to spare.
expect:
  from_s: 30.0
  leader: {max_mm: 0.05}
  formation: {max_mm: 0.05}
  min_separation_m: 0.6
