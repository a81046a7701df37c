# The paper's triangle hovering at 1.5 m in a steady 3 m/s wind from the west, on the paper
# airframe with its rotor and frame drag: d / m = 1.569 m/s^2 at hover. The paper's PD law
# (ki: 0) stands d / (m k_p) = 1.58 m downwind; the integral term (an extension of the paper,
# gcs/control/integral.py) removes it. Measured in lockstep (formation run of this file): every error
# under 7 mm over 30-40 s (leader 0.9 mm); with ki: 0, 1583 mm. The integral ends holding
# -K_I z = -1.583 m/s^2 along the wind (the drag) and +0.374 m/s^2 up (events.log).
#
#   formation run missions/hover_wind.yaml
name: hover_wind
description: >-
  Three quad-rotors hold the paper's triangle at 1.5 m in a steady 3 m/s east-going wind with
  rotor and frame drag; k_p = k_d = 1 with the integral term k_i = 0.3 (s^3 + s^2 + s + 0.3,
  slowest root -0.39 /s).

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
  # integral_limit (2 m/s^2) and integral_zone (1 m) at their defaults
  position: {kp: 1.0, kd: 1.0, ki: 0.3}

# measured neighbour accelerations: every follower, not only the leader, feels the wind (with
# the commanded ones a follower takes the leader's r_j, correction included)
neighbour_acceleration: measured
rate_hz: 50
duration: 40.0
clock: {mode: lockstep}
vehicle: {mass: 0.42, aerodynamics: true}
environment: {wind: [3.0, 0.0, 0.0]}

# about twice what it measured (over 30-40 s: followers 6.9 mm, leader 0.9 mm max; closest
# pair 1.03 m, at 6.5 s while the gust of the first seconds is taken up; 1.4 m in formation)
expect:
  from_s: 30.0
  leader: {max_mm: 2.0}
  formation: {max_mm: 15.0}
  min_separation_m: 0.8
