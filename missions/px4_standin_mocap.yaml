# The stand-in of missions/px4_mocap.yaml: vehicle_sim with PX4 SIH's airframe, drag, torque
# unit and PX4's attitude loop (missions/px4_standin.yaml), given the two effects that PX4 SIH
# on motion capture has and an ideal vehicle lacks: its attitude estimate, 0.6 / 0.33 deg off
# the truth (std, correlated over 2.5 s), which its attitude loop flies, and the age of the
# poses the station flies on, 45 ms. In lockstep it takes seconds where PX4 SIH takes the
# mission's 100 s and three PX4 processes; its errors came to 0.8-1.4 of PX4 SIH's
# (docs/autopilots.md).
#
#   formation run missions/px4_standin_mocap.yaml
name: px4_standin_mocap
description: >-
  Section 5 of the paper on vehicle_sim as PX4 SIH on motion capture: leader R3 tracks
  m(t) = [3 cos(2 pi t/T), 1.5 sin(4 pi t/T), 1.5], T = 50 s; R1 and R2 keep c31 and c32 in
  the leader's yaw frame. Gains k_p = 10, k_d = 7; 50 Hz; two periods; lockstep.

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

gains:
  position: {kp: 10.0, kd: 7.0}

autopilot: px4
hover_thrust: estimate   # MPC_THR_HOVER is 0.5; the airframe hovers at 0.49
estimation:
  hover_tau_s: 20.0
mapping: paper
rate_hz: 50
duration: 100.0
clock: {mode: lockstep}
end_action: land
drag_compensation: 1.0
vehicle:
  mass: 1.0
  inertia: [0.025, 0.025, 0.03]
  max_thrust: 20.0
  drag: 1.0
  attitude_loop: px4
  params: {SIM_TQ_UNIT_RP: 2.83, SIM_TQ_UNIT_Y: 0.40}
  sensors:
    # PX4 SIH's EKF attitude against SIH's truth on motion capture (roll, pitch std, deg)
    attitude_deg: [0.6, 0.33, 0.0]
    attitude_tau: 2.5
    # SIH's accelerometer noise in flight (1.2 m/s^2 a sample at 50 Hz)
    accel_noise: 0.24
    # PX4's telemetry reaches the station 45-53 ms after its stamp (p50)
    delay: 0.045
# The station judges the errors it sees, on the late poses: over 50-100 s 33 mm formation and
# 25 mm leader max (against the truth, in log.csv's true_* columns: 62 and 37 mm; PX4 SIH on
# missions/px4_mocap.yaml: 52-70 and 37-45 mm). The bounds are PX4's targets.
expect:
  leader: {max_mm: 50.0}
  formation: {max_mm: 80.0}
  min_separation_m: 1.0
