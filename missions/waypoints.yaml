# The paper's triangle along a waypoint path: a quintic spline through the points at the
# given times, at rest at both ends, then a hover at the last point.
name: waypoints
description: >-
  Leader R3 climbs and flies a 4 m square at 1.5-2 m through five waypoints in 40 s, then
  holds; R1 and R2 keep the paper's c31 and c32.

vehicles:
  # The spline leaves (0, 0) heading psi_n(0) = -10.5 deg (it bends toward the later points,
  # so slightly south of east): slots R(psi_n(0)) c3i = (-0.79, 1.15) and (-1.15, -0.79).
  - {id: 1, start: {x: -0.8, y: 1.15, yaw_deg: -10.5}}
  - {id: 2, start: {x: -1.15, y: -0.8, yaw_deg: -10.5}}
  - {id: 3, start: {x: 0.0, y: 0.0, yaw_deg: -10.5}}
leader: 3

formation:
  offsets:
    1: [-0.98994949366117, 0.98994949366117, 0.0]    # c31 of the paper
    2: [-0.98994949366117, -0.98994949366117, 0.0]   # c32 of the paper

trajectory:
  kind: waypoints
  waypoints:
    - [0.0, 0.0, 1.5]
    - [4.0, 0.0, 2.0]
    - [4.0, 4.0, 2.0]
    - [0.0, 4.0, 2.0]
    - [0.0, 0.0, 1.5]
  times: [0.0, 10.0, 20.0, 30.0, 40.0]

rate_hz: 50
duration: 50.0
clock: {mode: lockstep}

# Measured in lockstep (formation run missions/waypoints.yaml; deterministic) over the last
# 10 s (40-50 s, the hover after the path): leader 0.48 mm, worst follower 14.5 mm max and
# 6.7 mm RMS (R2, still settling from the last corner at 41.5 s); closest pair 1.40 m (R2
# and R3, t = 5.8 s). Bounds: about 2x the measurement, rounded.
expect:
  leader: {max_mm: 1.0}
  formation: {max_mm: 30.0, rms_mm: 15.0}
  min_separation_m: 1.0
