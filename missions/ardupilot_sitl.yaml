# The paper's triangle flown by three ArduCopter SITL instances (real ArduPilot firmware,
# GUIDED_NOGPS, attitude and thrust setpoints), each spawned by the runner at its start:
#
#   formation run missions/ardupilot_sitl.yaml --ardupilot PATH/TO/arducopter
#
# (or set ARDUPILOT_SITL=PATH/TO/arducopter, or give vehicle.binary below). The binary is
# ArduPilot's `arducopter` built for SITL (./waf configure --board sitl && ./waf copter);
# ArduPilot's Tools/autotest/default_params/copter.parm beside it is used as its defaults.
# Each instance runs in runs/<name>/ardupilot/<id>/ on free TCP ports (5760 + 10 N) and stops
# when the run ends. Boot to EKF origin and GPS takes about 40 s of vehicle time; arming
# follows once the pre-arm checks pass. Each instance reports its own EKF origin (its home,
# under its start); the station places every vehicle in this mission's ENU frame from it.
#
# Against instances started by hand instead (arducopter -I N --sysid N+1 --home LAT,LON,ALT,HDG
# ...), give each vehicle `connection: tcp:127.0.0.1:<5760 + 10 N>` and fly with formation gcs.
name: ardupilot_sitl
description: >-
  Three ArduCopter SITL quad-rotors: leader R1 on a lemniscate (amplitudes 4 m and 2 m,
  2.5 m up, period 60 s), R2 and R3 in a triangle 2 m behind it, in real time, hover thrust
  estimated in flight, each an ArduCopter SITL process spawned at its start.

vehicles:
  # On the ground under their slots at t = 0: the leader heads north (yaw 90 deg) then.
  - {id: 1, start: {x: 0.0, y: 0.0, yaw_deg: 90.0}}
  - {id: 2, start: {x: -2.0, y: -2.0, yaw_deg: 90.0}}
  - {id: 3, start: {x: 2.0, y: -2.0, yaw_deg: 90.0}}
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

# The paper's gains (k_p = k_d = 1), and for the leader an integral in its yaw frame: each
# ArduCopter's EKF attitude sits 0.06 deg (roll and pitch) off SITL's own, the same in every
# flight, so the vehicle flies g sin(0.06 deg) = 0.01 m/s^2 fixed in its body beside the
# setpoint; turning with the leader's heading along the lemniscate that was 27 mm RMS of its
# error. The followers feed the leader's r forward, which carries its correction (their own
# EKFs are off alike), and need none (docs/autopilots.md).
gains:
  position: {kp: 1.0, kd: 1.0, integral_frame: heading}
  per_agent:
    1: {position: {ki: 0.5}}

autopilot: ardupilot
# MOT_THST_HOVER is not learned while flown by attitude targets and can be several percent
# off: estimate the hover thrust from commanded thrust against measured specific force.
hover_thrust: estimate
# Rotor drag (about 0.25 /s on ArduCopter's SITL quad) would leave c |v| / k_p of error.
rotor_drag: estimate
# ArduPilot follows the attitude target 120-180 ms late, and the followers' slots turn with the
# leader: the attitude asked 0.15 s ahead halves their error. The EKFs' tilt also makes the
# station read g sin(0.06 deg) of acceleration that is not there (fed forward as rates): that
# bias is estimated in each vehicle's yaw frame against its velocity and flown out
# (docs/autopilots.md). Measured with both (two runs, 60-120 s): leader 6.6-6.8 / 15.4-15.9 mm
# RMS / max, followers 16.7-18.0 / 33.5-38.8 mm, against 8.1 / 19.0 and 32.5-33.1 / 72.1-76.0
# without.
attitude_lead_s: 0.15
estimation: {bias_tau_s: 5.0}
rate_hz: 50
duration: 120.0
clock: {mode: realtime, speed: 1}
vehicle: {simulator: ardupilot}
# ArduPilot's 50 Hz streams run on its own scheduler, out of phase with the station's ticks: a
# sample is up to a period old before it leaves (ages measured: median 21 ms, max 53 ms).
safety: {max_telemetry_age_s: 0.1}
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
