# The paper's mission flown 200 times: a 5 x 5 grid of the position gains k_p, k_d (0 is
# outside Theorem 1: those 9 points are refused by the mission loader and not flown), 8 runs
# per point, every vehicle's start drawn around the mission's (5 cm, 1 sigma, east and
# north). Each flight is the full 100 s; the mission's own expect block judges it (leader
# under 1 mm and formation under 10 mm over 50-100 s, 1 m between agents).
name: paper_gains
description: >-
  k_p x k_d grid over the paper's mission with perturbed starts; which gains keep the
  paper's centimetre formation, and does the closed-loop verdict of formation check agree.
mission: ../missions/paper_lemniscate.yaml
runs: 200
seed: 1
grid:
  gains.position.kp: [0.0, 0.5, 1.0, 2.0, 4.0]
  gains.position.kd: [0.0, 0.5, 1.0, 2.0, 4.0]
random:
  vehicles[0].start.x: {normal: [0.0, 0.05], relative: true}
  vehicles[0].start.y: {normal: [0.0, 0.05], relative: true}
  vehicles[1].start.x: {normal: [0.0, 0.05], relative: true}
  vehicles[1].start.y: {normal: [0.0, 0.05], relative: true}
  vehicles[2].start.x: {normal: [0.0, 0.05], relative: true}
  vehicles[2].start.y: {normal: [0.0, 0.05], relative: true}
report:
  metric: formation_max_mm
