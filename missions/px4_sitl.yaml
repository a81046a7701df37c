# The paper's triangle flown by three external PX4 SITL instances (OFFBOARD attitude setpoints).
#
# Start the simulators first, from a PX4-Autopilot checkout built with `make px4_sitl`, one
# terminal per instance i = 0, 1, 2 (instance i is MAVLink sysid i+1 and sends its offboard
# link to UDP 14540+i, where the station listens). The first instance starts Gazebo:
#
#   PX4_SYS_AUTOSTART=4001 PX4_SIM_MODEL=gz_x500 PX4_GZ_MODEL_POSE="0,0" \
#       ./build/px4_sitl_default/bin/px4 -i 0
#   PX4_SYS_AUTOSTART=4001 PX4_SIM_MODEL=gz_x500 PX4_GZ_MODEL_POSE="-2,-2" \
#       ./build/px4_sitl_default/bin/px4 -i 1
#   PX4_SYS_AUTOSTART=4001 PX4_SIM_MODEL=gz_x500 PX4_GZ_MODEL_POSE="2,-2" \
#       ./build/px4_sitl_default/bin/px4 -i 2
#
# Gazebo poses are ENU x,y in m (yaw 0 = east), like the starts below. Each instance reports
# its own EKF origin; the station places every vehicle in this mission's ENU frame from them.
# PX4 runs its own attitude loop, so the attitude gains and the vehicle block do not apply.
name: px4_sitl
description: >-
  Three PX4 SITL x500 quad-rotors: leader R1 on a lemniscate (amplitudes 4 m and 2 m, 2.5 m
  up, period 60 s), R2 and R3 in a triangle 2 m behind it, in real time.

vehicles:
  - {id: 1, connection: "udpin:127.0.0.1:14540", start: {x: 0.0, y: 0.0}}
  # m(0) = (0, 0) heading north: the slots R(pi/2) c1i are (-2, -2) and (2, -2).
  - {id: 2, connection: "udpin:127.0.0.1:14541", start: {x: -2.0, y: -2.0}}
  - {id: 3, connection: "udpin:127.0.0.1:14542", start: {x: 2.0, y: -2.0}}
leader: 1

formation:
  offsets:
    # 2 m behind the leader and 2 m to either side, in its yaw frame (x ahead, y left).
    2: [-2.0, 2.0, 0.0]
    3: [-2.0, -2.0, 0.0]

trajectory:
  kind: lemniscate
  amplitude_x: 4.0
  amplitude_y: 2.0
  altitude: 2.5
  period: 60.0
  center: [-4.0, 0.0]   # so that m(0) = (0, 0, 2.5) is straight above the leader's start

gains:
  position: {kp: 1.0, kd: 1.0}

autopilot: px4
hover_thrust: param          # MPC_THR_HOVER, read from each vehicle
rate_hz: 50
duration: 120.0
clock: {mode: realtime}
end_action: land

# Not measured here: these are external PX4 SITL vehicles (their own rate loops, airframe and
# estimator), not vehicle_sim, so a lockstep measurement would not say what they do. The
# bounds are the formation's geometry instead, over the second period (60-120 s): the leader
# within 0.5 m of m(t), each follower within 0.5 m of its slot (a quarter of the 2 m
# spacing), and no two vehicles closer than 1 m (2 m apart in formation).
expect:
  leader: {max_mm: 500.0}
  formation: {max_mm: 500.0}
  min_separation_m: 1.0
