# The paper's simulation (section 5) flown by three real PX4 SITL instances (PX4's own SIH
# quad-rotor model) in a motion-capture lab: each vehicle's EKF fuses SIH's ground truth as
# external vision (MAVLink ODOMETRY), with GPS and baro off, and the station flies on the same
# poses, as indoor formation flight is flown (gcs/sitl/px4_mocap.py). Everything else is
# missions/px4_sitl.yaml.
#
#   formation run missions/px4_mocap.yaml --px4 PX4_DIR
#
# Without GPS or baro, PX4's EKF keeps its altitude reference at 0 m: the lab's origin is at
# sea level (origin.alt 0), so that the EKF origin PX4 reports and SIH's ground agree.
name: px4_mocap
description: >-
  Section 5 of the paper on PX4 SIH on motion capture: leader R3 tracks m(t) = [3 cos(2 pi t/T),
  1.5 sin(4 pi t/T), 1.5], T = 50 s; R1 and R2 keep c31 and c32 in the leader's yaw frame.
  Gains k_p = 10, k_d = 7; the laws on the motion capture; 50 Hz; two periods; real time.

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
  kind: lemniscate
  amplitude_x: 3.0
  amplitude_y: 1.5
  altitude: 1.5
  period: 50.0

# Stiffer than the paper's k_p = k_d = 1: what is left on motion capture is PX4's own attitude
# estimate, 0.3-0.75 deg (std) off SIH's truth and slower than the k_p = 1 loop, which PX4
# flies beside the setpoint; k_p = 6, k_d = 5 attenuates it (PX4's attitude loop flies it
# stably; the stand-in diverges at k_p = 8, k_d = 6, and PX4 SIH flew k_p = 9 worse).
# PX4's attitude estimate, which its attitude loop flies, is 0.3-0.7 deg off SIH's truth and
# mostly slower than the position loop: a stiffer loop takes more of it out. On PX4 SIH
# k_p 10, k_d 7 left the leader 37-45 mm off m(t) at the max where 6 / 5 left 52-56 mm
# (three flights each); 14 / 9 still flew (docs/autopilots.md).
gains:
  position: {kp: 10.0, kd: 7.0}

autopilot: px4
hover_thrust: estimate   # MPC_THR_HOVER is 0.5; SIH hovers at 1 kg g / 20 N = 0.49
# SIH's accelerometer reads 1.0-1.2 m/s^2 of noise per sample in flight (HIGHRES_IMU): with
# the default 2 s the estimate's own noise (about 0.9 % of hover) flies as 10-15 cm of slow
# altitude error; 20 s leaves a third of that.
estimation:
  hover_tau_s: 20.0
  # The laws fly on the motion capture's poses, not on the EKFs' estimates: fed the same
  # poses, each EKF is still 2-5 cm (std) off them (its attitude error flown), which the
  # formation's relative positions would carry twice (docs/autopilots.md).
  position: mocap
mapping: paper
rate_hz: 50
duration: 100.0
clock: {mode: realtime}
end_action: land
# SIH's drag, SIH_KDV / SIH_MASS = 1 N s/m / 1 kg: fed forward by the station (r + c v), else
# the law's PD alone leaves about c |v| / k_p of error (0.5 m at the paper's 0.5 m/s).
drag_compensation: 1.0
# SIH adds accelerometer noise of sigma 0.5 / 1.7 / 1.4 m/s^2 and gyro noise of 0.14 / 0.07 /
# 0.03 rad/s per sample while its rotors thrust; EKF2's defaults assume 0.35 and 0.015. The
# largest values PX4 accepts halve the EKF's part of the error (docs/autopilots.md, the budget).
vehicle:
  simulator: px4
  positioning: mocap
  params: {EKF2_ACC_NOISE: 1.0, EKF2_GYR_NOISE: 0.1}
origin: {lat: 47.397742, lon: 8.545594, alt: 0.0}
# With motion capture each EKF is 2-5 cm (std) off SIH's truth, against 12-17 cm on SIH's GPS.
# Measured over 50-100 s against SIH's truth, five flights: formation max 46, 77, 65 and 50 mm
# (11-21 / 16-25 / 7-9 mm RMS per axis; the fifth ended degraded at 91 s, PX4's telemetry
# 178 ms old), leader max 49, 50, 61 and 49 mm. The laws on the EKFs' estimates at k_p = k_d = 4
# (the mission before): formation 109-171 mm, leader 128-206 mm. The bounds are far above
# that: the expect block guards the flight, the numbers are in docs/autopilots.md.
# PX4's telemetry arrives older than vehicle_sim's: its LOCAL_POSITION_NED stamps lag their
# arrival by 46-97 ms (medians of eight flights on the shared 2-core machine; p99 57-165 ms,
# max 61-229 ms), over the default bound of 3 ticks (60 ms); three of those flights went over
# 150 ms for 0.5 s and ended degraded. 250 ms still stops a stalled link within 0.75 s.
safety: {max_telemetry_age_s: 0.25}
expect:
  leader: {max_mm: 200.0}
  formation: {max_mm: 200.0}
  min_separation_m: 0.5
