# 100 quad-rotors: the leader R1 in front, 99 followers in a 9 x 11 grid behind it (rows
# 1.5 m apart, the first 2 m behind the leader; columns 1.5 m apart), flying a wide circle in
# real time; the grid turns with the leader's heading. Leader-centred graph: every follower
# reads only the leader, so the station runs 100 independent laws per step.
name: swarm100
description: >-
  Leader R1 ahead of a 9 x 11 grid (spacing 1.5 m) on a circle of radius 20 m at 3 m, period
  240 s (0.52 m/s at the leader, 0.8 m/s at the outer rear corners); real time.

vehicles:
  # Follower of row r (0..8), column c (0..10) is R(11 r + c + 2), offset
  # (-2 - 1.5 r, 1.5 (c - 5)) in the leader's yaw frame (x ahead, y left). m(0) = (20, 0)
  # heading north (psi = pi/2): the slot of offset (dx, dy) is (20 - dy, dx); every vehicle
  # starts on the ground at its slot.
  - {id: 1, start: {x: 20.0, y: 0.0, yaw_deg: 90.0}}
  - {id: 2, start: {x: 27.5, y: -2.0, yaw_deg: 90.0}}
  - {id: 3, start: {x: 26.0, y: -2.0, yaw_deg: 90.0}}
  - {id: 4, start: {x: 24.5, y: -2.0, yaw_deg: 90.0}}
  - {id: 5, start: {x: 23.0, y: -2.0, yaw_deg: 90.0}}
  - {id: 6, start: {x: 21.5, y: -2.0, yaw_deg: 90.0}}
  - {id: 7, start: {x: 20.0, y: -2.0, yaw_deg: 90.0}}
  - {id: 8, start: {x: 18.5, y: -2.0, yaw_deg: 90.0}}
  - {id: 9, start: {x: 17.0, y: -2.0, yaw_deg: 90.0}}
  - {id: 10, start: {x: 15.5, y: -2.0, yaw_deg: 90.0}}
  - {id: 11, start: {x: 14.0, y: -2.0, yaw_deg: 90.0}}
  - {id: 12, start: {x: 12.5, y: -2.0, yaw_deg: 90.0}}
  - {id: 13, start: {x: 27.5, y: -3.5, yaw_deg: 90.0}}
  - {id: 14, start: {x: 26.0, y: -3.5, yaw_deg: 90.0}}
  - {id: 15, start: {x: 24.5, y: -3.5, yaw_deg: 90.0}}
  - {id: 16, start: {x: 23.0, y: -3.5, yaw_deg: 90.0}}
  - {id: 17, start: {x: 21.5, y: -3.5, yaw_deg: 90.0}}
  - {id: 18, start: {x: 20.0, y: -3.5, yaw_deg: 90.0}}
  - {id: 19, start: {x: 18.5, y: -3.5, yaw_deg: 90.0}}
  - {id: 20, start: {x: 17.0, y: -3.5, yaw_deg: 90.0}}
  - {id: 21, start: {x: 15.5, y: -3.5, yaw_deg: 90.0}}
  - {id: 22, start: {x: 14.0, y: -3.5, yaw_deg: 90.0}}
  - {id: 23, start: {x: 12.5, y: -3.5, yaw_deg: 90.0}}
  - {id: 24, start: {x: 27.5, y: -5.0, yaw_deg: 90.0}}
  - {id: 25, start: {x: 26.0, y: -5.0, yaw_deg: 90.0}}
  - {id: 26, start: {x: 24.5, y: -5.0, yaw_deg: 90.0}}
  - {id: 27, start: {x: 23.0, y: -5.0, yaw_deg: 90.0}}
  - {id: 28, start: {x: 21.5, y: -5.0, yaw_deg: 90.0}}
  - {id: 29, start: {x: 20.0, y: -5.0, yaw_deg: 90.0}}
  - {id: 30, start: {x: 18.5, y: -5.0, yaw_deg: 90.0}}
  - {id: 31, start: {x: 17.0, y: -5.0, yaw_deg: 90.0}}
  - {id: 32, start: {x: 15.5, y: -5.0, yaw_deg: 90.0}}
  - {id: 33, start: {x: 14.0, y: -5.0, yaw_deg: 90.0}}
  - {id: 34, start: {x: 12.5, y: -5.0, yaw_deg: 90.0}}
  - {id: 35, start: {x: 27.5, y: -6.5, yaw_deg: 90.0}}
  - {id: 36, start: {x: 26.0, y: -6.5, yaw_deg: 90.0}}
  - {id: 37, start: {x: 24.5, y: -6.5, yaw_deg: 90.0}}
  - {id: 38, start: {x: 23.0, y: -6.5, yaw_deg: 90.0}}
  - {id: 39, start: {x: 21.5, y: -6.5, yaw_deg: 90.0}}
  - {id: 40, start: {x: 20.0, y: -6.5, yaw_deg: 90.0}}
  - {id: 41, start: {x: 18.5, y: -6.5, yaw_deg: 90.0}}
  - {id: 42, start: {x: 17.0, y: -6.5, yaw_deg: 90.0}}
  - {id: 43, start: {x: 15.5, y: -6.5, yaw_deg: 90.0}}
  - {id: 44, start: {x: 14.0, y: -6.5, yaw_deg: 90.0}}
  - {id: 45, start: {x: 12.5, y: -6.5, yaw_deg: 90.0}}
  - {id: 46, start: {x: 27.5, y: -8.0, yaw_deg: 90.0}}
  - {id: 47, start: {x: 26.0, y: -8.0, yaw_deg: 90.0}}
  - {id: 48, start: {x: 24.5, y: -8.0, yaw_deg: 90.0}}
  - {id: 49, start: {x: 23.0, y: -8.0, yaw_deg: 90.0}}
  - {id: 50, start: {x: 21.5, y: -8.0, yaw_deg: 90.0}}
  - {id: 51, start: {x: 20.0, y: -8.0, yaw_deg: 90.0}}
  - {id: 52, start: {x: 18.5, y: -8.0, yaw_deg: 90.0}}
  - {id: 53, start: {x: 17.0, y: -8.0, yaw_deg: 90.0}}
  - {id: 54, start: {x: 15.5, y: -8.0, yaw_deg: 90.0}}
  - {id: 55, start: {x: 14.0, y: -8.0, yaw_deg: 90.0}}
  - {id: 56, start: {x: 12.5, y: -8.0, yaw_deg: 90.0}}
  - {id: 57, start: {x: 27.5, y: -9.5, yaw_deg: 90.0}}
  - {id: 58, start: {x: 26.0, y: -9.5, yaw_deg: 90.0}}
  - {id: 59, start: {x: 24.5, y: -9.5, yaw_deg: 90.0}}
  - {id: 60, start: {x: 23.0, y: -9.5, yaw_deg: 90.0}}
  - {id: 61, start: {x: 21.5, y: -9.5, yaw_deg: 90.0}}
  - {id: 62, start: {x: 20.0, y: -9.5, yaw_deg: 90.0}}
  - {id: 63, start: {x: 18.5, y: -9.5, yaw_deg: 90.0}}
  - {id: 64, start: {x: 17.0, y: -9.5, yaw_deg: 90.0}}
  - {id: 65, start: {x: 15.5, y: -9.5, yaw_deg: 90.0}}
  - {id: 66, start: {x: 14.0, y: -9.5, yaw_deg: 90.0}}
  - {id: 67, start: {x: 12.5, y: -9.5, yaw_deg: 90.0}}
  - {id: 68, start: {x: 27.5, y: -11.0, yaw_deg: 90.0}}
  - {id: 69, start: {x: 26.0, y: -11.0, yaw_deg: 90.0}}
  - {id: 70, start: {x: 24.5, y: -11.0, yaw_deg: 90.0}}
  - {id: 71, start: {x: 23.0, y: -11.0, yaw_deg: 90.0}}
  - {id: 72, start: {x: 21.5, y: -11.0, yaw_deg: 90.0}}
  - {id: 73, start: {x: 20.0, y: -11.0, yaw_deg: 90.0}}
  - {id: 74, start: {x: 18.5, y: -11.0, yaw_deg: 90.0}}
  - {id: 75, start: {x: 17.0, y: -11.0, yaw_deg: 90.0}}
  - {id: 76, start: {x: 15.5, y: -11.0, yaw_deg: 90.0}}
  - {id: 77, start: {x: 14.0, y: -11.0, yaw_deg: 90.0}}
  - {id: 78, start: {x: 12.5, y: -11.0, yaw_deg: 90.0}}
  - {id: 79, start: {x: 27.5, y: -12.5, yaw_deg: 90.0}}
  - {id: 80, start: {x: 26.0, y: -12.5, yaw_deg: 90.0}}
  - {id: 81, start: {x: 24.5, y: -12.5, yaw_deg: 90.0}}
  - {id: 82, start: {x: 23.0, y: -12.5, yaw_deg: 90.0}}
  - {id: 83, start: {x: 21.5, y: -12.5, yaw_deg: 90.0}}
  - {id: 84, start: {x: 20.0, y: -12.5, yaw_deg: 90.0}}
  - {id: 85, start: {x: 18.5, y: -12.5, yaw_deg: 90.0}}
  - {id: 86, start: {x: 17.0, y: -12.5, yaw_deg: 90.0}}
  - {id: 87, start: {x: 15.5, y: -12.5, yaw_deg: 90.0}}
  - {id: 88, start: {x: 14.0, y: -12.5, yaw_deg: 90.0}}
  - {id: 89, start: {x: 12.5, y: -12.5, yaw_deg: 90.0}}
  - {id: 90, start: {x: 27.5, y: -14.0, yaw_deg: 90.0}}
  - {id: 91, start: {x: 26.0, y: -14.0, yaw_deg: 90.0}}
  - {id: 92, start: {x: 24.5, y: -14.0, yaw_deg: 90.0}}
  - {id: 93, start: {x: 23.0, y: -14.0, yaw_deg: 90.0}}
  - {id: 94, start: {x: 21.5, y: -14.0, yaw_deg: 90.0}}
  - {id: 95, start: {x: 20.0, y: -14.0, yaw_deg: 90.0}}
  - {id: 96, start: {x: 18.5, y: -14.0, yaw_deg: 90.0}}
  - {id: 97, start: {x: 17.0, y: -14.0, yaw_deg: 90.0}}
  - {id: 98, start: {x: 15.5, y: -14.0, yaw_deg: 90.0}}
  - {id: 99, start: {x: 14.0, y: -14.0, yaw_deg: 90.0}}
  - {id: 100, start: {x: 12.5, y: -14.0, yaw_deg: 90.0}}
leader: 1

formation:
  offsets:
    2: [-2.0, -7.5, 0.0]
    3: [-2.0, -6.0, 0.0]
    4: [-2.0, -4.5, 0.0]
    5: [-2.0, -3.0, 0.0]
    6: [-2.0, -1.5, 0.0]
    7: [-2.0, 0.0, 0.0]
    8: [-2.0, 1.5, 0.0]
    9: [-2.0, 3.0, 0.0]
    10: [-2.0, 4.5, 0.0]
    11: [-2.0, 6.0, 0.0]
    12: [-2.0, 7.5, 0.0]
    13: [-3.5, -7.5, 0.0]
    14: [-3.5, -6.0, 0.0]
    15: [-3.5, -4.5, 0.0]
    16: [-3.5, -3.0, 0.0]
    17: [-3.5, -1.5, 0.0]
    18: [-3.5, 0.0, 0.0]
    19: [-3.5, 1.5, 0.0]
    20: [-3.5, 3.0, 0.0]
    21: [-3.5, 4.5, 0.0]
    22: [-3.5, 6.0, 0.0]
    23: [-3.5, 7.5, 0.0]
    24: [-5.0, -7.5, 0.0]
    25: [-5.0, -6.0, 0.0]
    26: [-5.0, -4.5, 0.0]
    27: [-5.0, -3.0, 0.0]
    28: [-5.0, -1.5, 0.0]
    29: [-5.0, 0.0, 0.0]
    30: [-5.0, 1.5, 0.0]
    31: [-5.0, 3.0, 0.0]
    32: [-5.0, 4.5, 0.0]
    33: [-5.0, 6.0, 0.0]
    34: [-5.0, 7.5, 0.0]
    35: [-6.5, -7.5, 0.0]
    36: [-6.5, -6.0, 0.0]
    37: [-6.5, -4.5, 0.0]
    38: [-6.5, -3.0, 0.0]
    39: [-6.5, -1.5, 0.0]
    40: [-6.5, 0.0, 0.0]
    41: [-6.5, 1.5, 0.0]
    42: [-6.5, 3.0, 0.0]
    43: [-6.5, 4.5, 0.0]
    44: [-6.5, 6.0, 0.0]
    45: [-6.5, 7.5, 0.0]
    46: [-8.0, -7.5, 0.0]
    47: [-8.0, -6.0, 0.0]
    48: [-8.0, -4.5, 0.0]
    49: [-8.0, -3.0, 0.0]
    50: [-8.0, -1.5, 0.0]
    51: [-8.0, 0.0, 0.0]
    52: [-8.0, 1.5, 0.0]
    53: [-8.0, 3.0, 0.0]
    54: [-8.0, 4.5, 0.0]
    55: [-8.0, 6.0, 0.0]
    56: [-8.0, 7.5, 0.0]
    57: [-9.5, -7.5, 0.0]
    58: [-9.5, -6.0, 0.0]
    59: [-9.5, -4.5, 0.0]
    60: [-9.5, -3.0, 0.0]
    61: [-9.5, -1.5, 0.0]
    62: [-9.5, 0.0, 0.0]
    63: [-9.5, 1.5, 0.0]
    64: [-9.5, 3.0, 0.0]
    65: [-9.5, 4.5, 0.0]
    66: [-9.5, 6.0, 0.0]
    67: [-9.5, 7.5, 0.0]
    68: [-11.0, -7.5, 0.0]
    69: [-11.0, -6.0, 0.0]
    70: [-11.0, -4.5, 0.0]
    71: [-11.0, -3.0, 0.0]
    72: [-11.0, -1.5, 0.0]
    73: [-11.0, 0.0, 0.0]
    74: [-11.0, 1.5, 0.0]
    75: [-11.0, 3.0, 0.0]
    76: [-11.0, 4.5, 0.0]
    77: [-11.0, 6.0, 0.0]
    78: [-11.0, 7.5, 0.0]
    79: [-12.5, -7.5, 0.0]
    80: [-12.5, -6.0, 0.0]
    81: [-12.5, -4.5, 0.0]
    82: [-12.5, -3.0, 0.0]
    83: [-12.5, -1.5, 0.0]
    84: [-12.5, 0.0, 0.0]
    85: [-12.5, 1.5, 0.0]
    86: [-12.5, 3.0, 0.0]
    87: [-12.5, 4.5, 0.0]
    88: [-12.5, 6.0, 0.0]
    89: [-12.5, 7.5, 0.0]
    90: [-14.0, -7.5, 0.0]
    91: [-14.0, -6.0, 0.0]
    92: [-14.0, -4.5, 0.0]
    93: [-14.0, -3.0, 0.0]
    94: [-14.0, -1.5, 0.0]
    95: [-14.0, 0.0, 0.0]
    96: [-14.0, 1.5, 0.0]
    97: [-14.0, 3.0, 0.0]
    98: [-14.0, 4.5, 0.0]
    99: [-14.0, 6.0, 0.0]
    100: [-14.0, 7.5, 0.0]

trajectory:
  kind: circle
  radius: 20.0
  altitude: 3.0
  period: 240.0

rate_hz: 50
duration: 120.0
clock: {mode: realtime}

# Measured from t = 60 s (settled) to the end. In lockstep (formation run --clock lockstep;
# deterministic): leader 0.010 mm, worst follower 0.014 mm max; closest pair 1.50 m. In real
# time, simulator and station on one loaded 2-core machine (load average about 8; one run):
# leader 0.013 mm, worst follower 17.5 mm max and 4.3 mm RMS (R88, telemetry age and tick
# jitter, not the law), closest pair 1.19 m (R25 and R36 at 4.5 s, climbing). The mission flies
# in real time, so the bounds are set on the real-time figures with about 3x margin.
expect:
  from_s: 60.0
  leader: {max_mm: 1.0}
  formation: {max_mm: 50.0, rms_mm: 15.0}
  min_separation_m: 1.0
