# The paper's simulation (section 5) flown by three real PX4 SITL instances (PX4's own SIH
# quad-rotor model), started by `formation run` itself: one instance per vehicle at its start,
# each in its own folder inside the run folder, all stopped at the end.
#
#   formation run missions/px4_sitl.yaml --px4 PX4_DIR
#
# (PX4_DIR, or $PX4_SITL: a PX4 SITL build holding bin/px4 and etc/; docs/autopilots.md
# says how to build one). Vehicle id i is PX4 instance i-1:
# MAVLink sysid i, offboard link on UDP 14580+i-1 -> 14540+i-1, where the station listens.
# PX4 runs its own attitude loop (MC_ROLL_P, MC_PITCH_P, rate PID), so the attitude gains and
# the airframe keys of the vehicle block do not apply; its SIH airframe is 1 kg with a linear
# drag of 1 N per m/s (SIH_KDV), which the paper's law does not model (docs/autopilots.md).
name: px4_sitl
description: >-
  Section 5 of the paper on PX4 SIH: leader R3 tracks m(t) = [3 cos(2 pi t/T),
  1.5 sin(4 pi t/T), 1.5], T = 50 s; R1 and R2 keep c31 and c32 in the leader's yaw frame.
  Gains k_p = k_d = 1; 50 Hz; two periods; real time.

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
hover_thrust: estimate   # MPC_THR_HOVER is 0.5; SIH hovers at 1 kg g / 20 N = 0.49
# SIH's accelerometer reads 1.0-1.2 m/s^2 of noise per sample in flight (HIGHRES_IMU): with
# the default 2 s the estimate's own noise (about 0.9 % of hover) flies as 10-15 cm of slow
# altitude error; 20 s leaves a third of that.
estimation: {hover_tau_s: 20.0}
mapping: paper
rate_hz: 50
duration: 100.0
clock: {mode: realtime}
end_action: land
# SIH's drag, SIH_KDV / SIH_MASS = 1 N s/m / 1 kg: fed forward by the station (r + c v), else
# the law's PD alone leaves about c |v| / k_p of error (0.5 m at the paper's 0.5 m/s).
drag_compensation: 1.0
vehicle: {simulator: px4}
# What PX4 SIH achieves is bounded by its own estimator, not by the laws: each vehicle's EKF
# (SIH's GPS: white noise 0.2 m horizontal, 0.5 m vertical, at 8 Hz) is 12-17 cm (horizontal)
# and 26-34 cm (vertical) off the truth (std, measured against SIH's ground truth), so the
# station flies two independent estimates about 25-45 cm apart. Measured over 50-100 s:
# formation max 558-763 mm, leader max 572 mm (README). The bounds are twice that; the
# separation is the slots' closest approach (1.4 m) less the estimators' spread.
# PX4's telemetry arrives older than vehicle_sim's: its LOCAL_POSITION_NED stamps lag their
# arrival by 44 ms (median; p99 57 ms, max 83 ms, one flight on the shared 2-core machine),
# over the default bound of 3 ticks (60 ms); 150 ms still stops a stalled link in 0.5 s.
safety: {max_telemetry_age_s: 0.15}
expect:
  leader: {max_mm: 1500.0}
  formation: {max_mm: 1500.0}
  min_separation_m: 0.5
