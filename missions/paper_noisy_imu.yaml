# The paper's mission (paper_lemniscate.yaml) with a noisy accelerometer: white noise of
# 0.3 m/s^2/sqrt(Hz), 1.5 m/s^2 rms at the 50 Hz HIGHRES_IMU (vibration; a good IMU's density is
# 0.004), and the station's telemetry filter at 5 Hz (estimation.filter_hz) keeping it out of
# the feed-forward body rates; 60 s. Measured in lockstep (formation run of this file), over
# 10-60 s: followers 365 mm RMS, 736 mm max, leader 389 mm max, the roll and pitch rate
# setpoints changing by 0.106 rad/s rms from one SET_ATTITUDE_TARGET to the next; with
# estimation.filter_hz: null 2199 mm RMS, 4704 mm max, leader 1229 mm, 0.281 rad/s. Without
# the noise (no vehicle.sensors), filtered: 1.91 mm RMS, 6.11 mm max, leader 8.67 mm.
#
#   formation run missions/paper_noisy_imu.yaml
name: paper_noisy_imu
description: >-
  Section 5 of the paper (leader R3 on the lemniscate, R1 and R2 in the triangle) with white
  noise of 0.3 m/s^2/sqrt(Hz) on every accelerometer and the telemetry low-pass at 5 Hz.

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
duration: 60.0
clock: {mode: lockstep}
vehicle:
  mass: 0.42
  # white noise on every accelerometer as reported over MAVLink, m/s^2/sqrt(Hz)
  sensors: {accel_noise: 0.3}
# the telemetry low-pass on every vehicle's measured acceleration and specific force
estimation: {filter_hz: 5.0}


# about twice what it measured over 10-60 s (followers 736 mm, leader 389 mm max; closest pair
# 0.76 m, at 7.0 s while climbing); unfiltered, the same flight breaks the formation bound.
expect:
  from_s: 10.0
  leader: {max_mm: 800.0}
  formation: {max_mm: 1500.0}
  min_separation_m: 0.5
