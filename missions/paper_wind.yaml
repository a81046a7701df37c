# The paper's mission (paper_lemniscate.yaml) in a steady wind with drag: the simulated world
# pushes back, and the formation laws' steady error shows.
name: paper_wind
description: >-
  The paper's section 5 flight in a steady 3 m/s wind with rotor and frame drag.
  Section 5 of the paper: leader R3 tracks m(t) = [3 cos(2 pi t/T), 1.5 sin(4 pi t/T), 1.5],
  T = 50 s; R1 and R2 keep c31 and c32 in the leader's yaw frame. Gains k_p = k_d = 1
  (position), 2 and 3 (attitude); m = 0.42 kg; 50 Hz; two periods.

vehicles:
  # m(0) = (3, 0) with heading psi_n(0) = atan2(m'_y, m'_x) = pi/2 (north). The followers'
  # slots at t = 0 are m(0) + R(pi/2) c3i = (2.01, -0.99) and (3.99, -0.99); they start on
  # the ground a few centimetres off them, so the convergence is visible in the errors.
  - id: 1
    start: {x: 2.0, y: -1.0, z: 0.0, yaw_deg: 90.0}
  - id: 2
    start: {x: 4.0, y: -1.0, z: 0.0, yaw_deg: 90.0}
  - id: 3
    start: {x: 3.0, y: 0.0, z: 0.0, yaw_deg: 90.0}
leader: 3

formation:
  offsets:
    # c31 = [-1.4 sin(pi/4), 1.4 cos(pi/4), 0]: behind and to the left of the leader
    1: [-0.98994949366117, 0.98994949366117, 0.0]
    # c32 = [-1.4 sin(pi/4), -1.4 cos(pi/4), 0]: behind and to the right of the leader
    2: [-0.98994949366117, -0.98994949366117, 0.0]

trajectory:
  kind: lemniscate
  amplitude_x: 3.0
  amplitude_y: 1.5
  altitude: 1.5
  period: 50.0

gains:
  position: {kp: 1.0, kd: 1.0}
  attitude: {kp: 2.0, kd: 3.0}

mapping: paper
rate_hz: 50
duration: 100.0
clock: {mode: lockstep}
vehicle: {mass: 0.42, aerodynamics: true}

# A steady 3 m/s wind toward east on the airframe's rotor and frame drag (RotorPy's
# Hummingbird coefficients): the PD laws keep a steady error d / (m k_p), about 1.57 m
# downwind for the leader at hover (tests/vehicle_sim/test_world.py); an integral term removes it.
environment: {wind: [3.0, 0.0, 0.0]}

# What the flight must show; measured in lockstep (`formation budget
# missions/paper_lemniscate.yaml --only "wind 3 m/s + drag"`): over the second period the
# leader 1645 mm RMS, 1879 mm max (the steady error d / (m k_p) = 1.57 m and the drag of its
# own motion), the followers 2843 mm max; closest pair 0.49 m (the followers are blown off
# their slots). The bounds are what the PD laws leave, with a
# margin: an integral term should come in far under them.
expect:
  leader: {max_mm: 2500.0}
  formation: {max_mm: 3500.0}
  min_separation_m: 0.3
