# A short gain sweep of the paper's mission, small enough for CI: 6 grid points of the
# position gains (k_p = 0 is outside Theorem 1: refused, not flown), two runs each with the
# starts drawn around the mission's. 20 s flights (the tests cut them to 14 s with
# --duration); the error bounds are judged from 10 s, after the climb, and loosened to 6 cm
# (the paper's 1 mm and 1 cm hold only once the formation has settled).
name: paper_gains_short
description: >-
  k_p x k_d grid over the paper's mission, starts perturbed by 2 cm (1 sigma); the flights
  are cut at 20 s and the error bounds judged from 10 s.
mission: ../missions/paper_lemniscate.yaml
runs: 12
seed: 3
duration: 20.0
set:
  expect.from_s: 10.0
  expect.formation.max_mm: 60.0
  expect.leader.max_mm: 60.0
grid:
  gains.position.kp: [0.0, 1.0, 3.0]
  gains.position.kd: [0.5, 2.0]
random:
  vehicles[0].start.x: {normal: [0.0, 0.02], relative: true}
  vehicles[0].start.y: {normal: [0.0, 0.02], relative: true}
  vehicles[1].start.x: {normal: [0.0, 0.02], relative: true}
  vehicles[1].start.y: {normal: [0.0, 0.02], relative: true}
collect:
  r1_climb_5cm_s: per_agent.1.convergence_time_5cm_s
  r1_link_rx: link_stats.1.rx
report:
  metric: expect_formation_max_mm
