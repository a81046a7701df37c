# hover_wind.yaml under the paper's PD law (no integral term): the paper's triangle hovering
# at 1.5 m in a steady 3 m/s wind from the west, on the paper airframe with its rotor and
# frame drag, d / m = 1.569 m/s^2 at hover. Theorem 1's error system with a constant
# disturbance settles e = d / (m k_p) downwind: 1.57 m at k_p = 1, for every agent (the
# followers take their neighbour's measured acceleration, so they feel the wind too).
# Measured in lockstep (formation run of this file): every agent settled by 20 s at 1626 mm
# from its reference, 1583 mm downwind and 374 mm low, moving less than 3 um over 20-40 s;
# closest pair 1.05 m, at 2.1 s. hover_wind.yaml is this flight with the integral term.
#
#   formation run missions/hover_wind_pd.yaml
name: hover_wind_pd
description: >-
  Three quad-rotors hold the paper's triangle at 1.5 m in a steady 3 m/s east-going wind with
  rotor and frame drag under the paper's PD law (k_p = k_d = 1, no integral term): every agent
  stands d / (m k_p) downwind.

vehicles:
  - {id: 1, start: {x: 2.0, y: -1.0, yaw_deg: 90.0}}
  - {id: 2, start: {x: 4.0, y: -1.0, yaw_deg: 90.0}}
  - {id: 3, start: {x: 3.0, y: 0.0, yaw_deg: 90.0}}
leader: 3

formation:
  offsets:
    1: [-0.98994949366117, 0.98994949366117, 0.0]
    2: [-0.98994949366117, -0.98994949366117, 0.0]

trajectory:
  kind: hover
  position: [3.0, 0.0, 1.5]
  yaw: 1.5707963267948966

gains:
  position: {kp: 1.0, kd: 1.0}

# measured neighbour accelerations: every follower, not only the leader, feels the wind (with
# the commanded ones a follower takes the leader's r_j, correction included)
neighbour_acceleration: measured
rate_hz: 50
duration: 40.0
clock: {mode: lockstep}
vehicle: {mass: 0.42, aerodynamics: true}
environment: {wind: [3.0, 0.0, 0.0]}

# about 5 % above what it measured over 20-40 s (every agent 1626 mm; closest pair 1.05 m)
expect:
  from_s: 20.0
  leader: {max_mm: 1700.0}
  formation: {max_mm: 1700.0}
  min_separation_m: 0.8
