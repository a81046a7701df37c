# The paper's triangle flown by three ArduCopter SITL instances (GUIDED_NOGPS, attitude and
# thrust setpoints).
#
# Start the simulators first, from an ArduPilot checkout (Tools/autotest on the PATH):
#
#   sim_vehicle.py -v ArduCopter --count 3 --auto-sysid --no-mavproxy \
#       --custom-location=47.397742,8.545594,488,0 --auto-offset-line 90,2
#
# Instance i (0-based) gets SYSID_THISMAV i+1 (--auto-sysid) and serves MAVLink on TCP
# 5760+10i (add --speedup N to run faster than real time). With MAVProxy in front of one
# vehicle instead, point it at udpin:127.0.0.1:14550. Arming waits until the EKF uses GPS
# (tens of seconds after boot). Each instance reports its own home; the station places every
# vehicle in this mission's ENU frame from those origins, so the starts below are where the
# vehicles are expected, not where they are put.
name: ardupilot_sitl
description: >-
  Three ArduCopter SITL quad-rotors: leader R1 on a lemniscate (amplitudes 4 m and 2 m,
  2.5 m up, period 60 s), R2 and R3 in a triangle 2 m behind it, in real time, hover thrust
  estimated in flight.

vehicles:
  - {id: 1, connection: "tcp:127.0.0.1:5760", start: {x: 0.0, y: 0.0}}
  - {id: 2, connection: "tcp:127.0.0.1:5770", start: {x: 2.0, y: 0.0}}
  - {id: 3, connection: "tcp:127.0.0.1:5780", start: {x: 4.0, y: 0.0}}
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

autopilot: ardupilot
# MOT_THST_HOVER is not learned while flown by attitude targets and can be several percent
# off: estimate the hover thrust from commanded thrust against measured specific force.
hover_thrust: estimate
rate_hz: 50
duration: 120.0
clock: {mode: realtime}
end_action: land

# Not measured here: these are external ArduCopter SITL vehicles (their own attitude loops,
# airframe and estimator), not vehicle_sim, so a lockstep measurement would not say what they
# do. The bounds are the formation's geometry instead, over the second period (60-120 s): the
# leader within 0.5 m of m(t), each follower within 0.5 m of its slot (a quarter of the 2 m
# spacing), and no two vehicles closer than 1 m (2 m apart in formation).
expect:
  leader: {max_mm: 500.0}
  formation: {max_mm: 500.0}
  min_separation_m: 1.0
