# Six agents on the vertices of a regular hexagon (circumradius 1.5 m): the leader at the
# front vertex and five followers on the same circle behind it, flying a circle of
# radius 4 m with the hexagon turning with the leader's heading.
name: hexagon_circle
description: >-
  Leader R1 on a circle of radius 4 m at 2 m, period 40 s, counter-clockwise; followers R2-R6
  on the other vertices of a hexagon of circumradius 1.5 m centred 1.5 m behind the leader.

vehicles:
  # m(0) = (4, 0) heading north (psi = pi/2); followers near their slots m(0) + R(pi/2) c1i.
  - {id: 1, start: {x: 4.0, y: 0.0, yaw_deg: 90.0}}
  - {id: 2, start: {x: 2.7, y: -0.75, yaw_deg: 90.0}}
  - {id: 3, start: {x: 2.7, y: -2.25, yaw_deg: 90.0}}
  - {id: 4, start: {x: 4.0, y: -3.0, yaw_deg: 90.0}}
  - {id: 5, start: {x: 5.3, y: -2.25, yaw_deg: 90.0}}
  - {id: 6, start: {x: 5.3, y: -0.75, yaw_deg: 90.0}}
leader: 1

formation:
  # Vertex k at angle 60k deg about the centre (-1.5, 0): c1i = 1.5 [cos(60k) - 1, sin(60k), 0]
  offsets:
    2: [-0.75, 1.29903810567666, 0.0]    # k = 1
    3: [-2.25, 1.29903810567666, 0.0]    # k = 2
    4: [-3.0, 0.0, 0.0]                  # k = 3, straight behind
    5: [-2.25, -1.29903810567666, 0.0]   # k = 4
    6: [-0.75, -1.29903810567666, 0.0]   # k = 5

trajectory:
  kind: circle
  radius: 4.0
  altitude: 2.0
  period: 40.0

rate_hz: 50
duration: 80.0
clock: {mode: lockstep}

# Measured in lockstep (formation run missions/hexagon_circle.yaml; deterministic) over the
# second period, 40-80 s: leader 0.50 mm, worst follower 0.53 mm max; closest pair 1.26 m
# (R1 and R6, t = 2.8 s, climbing; 1.5 m apart in formation). Bounds: about 4x the
# measurement, rounded.
expect:
  leader: {max_mm: 2.0}
  formation: {max_mm: 2.0}
  min_separation_m: 1.0
