# PX4 SIH's vehicles, simulated by vehicle_sim: the paper's mission (section 5) on SIH's airframe
# (1 kg, J = diag(0.025, 0.025, 0.03) kg m^2, 4 x 5 N of thrust, linear drag 1 N per m/s) with
# PX4's own attitude loop as PX4 runs an attitude setpoint (attitude_loop: px4: the setpoint
# held, roll/pitch rates ignored, MC_ROLL_P/MC_PITCH_P 6.5, rate limits 220 deg/s, rate PID).
# MPC_THR_HOVER stays 0.5 while the airframe hovers at 0.49, as on PX4 SIH. What it does not
# have is PX4's estimator noise (see px4_sitl.yaml), so it flies far closer than PX4 SIH does.
#
#   formation run missions/px4_standin.yaml
name: px4_standin
description: >-
  Section 5 of the paper on vehicle_sim with PX4 SIH's airframe and PX4's attitude loop:
  leader R3 tracks m(t) = [3 cos(2 pi t/T), 1.5 sin(4 pi t/T), 1.5], T = 50 s; R1 and R2
  keep c31 and c32 in the leader's yaw frame.
  Gains k_p = k_d = 1; 50 Hz; two periods; lockstep.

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
  position: {kp: 1.0, kd: 1.0}

autopilot: px4
hover_thrust: param      # MPC_THR_HOVER 0.5 (the airframe hovers at 0.49)
mapping: paper
rate_hz: 50
duration: 100.0
clock: {mode: lockstep}
end_action: land
# SIH's drag, SIH_KDV / SIH_MASS = 1 N s/m / 1 kg: fed forward by the station (r + c v), else
# the law's PD alone leaves about c |v| / k_p of error (0.5 m at the paper's 0.5 m/s).
drag_compensation: 1.0
vehicle:
  mass: 1.0
  inertia: [0.025, 0.025, 0.03]
  max_thrust: 20.0
  drag: 1.0
  attitude_loop: px4
  # PX4's rate loop outputs a normalised torque; SIH's control allocation turns 1 of it into
  # 2.83 N m of roll or pitch and 0.40 N m of yaw (rotors at 0.2 m, SIH_T_MAX 5 N, SIH_Q_MAX
  # 0.1 N m), about 2.4 and 1.6 times this airframe's torque limits, which the rate gains
  # would otherwise be scaled by. With it the stand-in's loop keeps SIH's margin: it flies
  # k_p 6, k_d 5 without the drag feed-forward as PX4 SIH does (docs/autopilots.md).
  params: {SIM_TQ_UNIT_RP: 2.83, SIM_TQ_UNIT_Y: 0.40}
# the paper's bounds do not hold on this airframe (drag, a 2 % hover-thrust belief error, a
# slower attitude loop); these are about twice what it measured (formation 77 mm, leader 184 mm
# max over 50-100 s, most of the leader's a steady 18 cm of altitude from MPC_THR_HOVER).
expect:
  leader: {max_mm: 400.0}
  formation: {max_mm: 160.0}
  min_separation_m: 1.0
