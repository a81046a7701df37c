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
