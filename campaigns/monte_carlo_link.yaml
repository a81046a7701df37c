# Monte Carlo over the radio: the paper's mission flown 100 times with a lossy, jittery
# link, a distinct seed of the radio's random streams per run, and perturbed starts.
# Percentiles of the formation error are in the report (report/report.md). In real time:
# lockstep waits for every grant's acknowledgement and cannot fly a link that drops one
# (100 runs of 100 s on 2 workers take about 85 min).
name: monte_carlo_link
description: >-
  Paper mission under 0-10 % loss and 0-10 ms jitter each way, a fresh radio seed per run.
mission: ../missions/paper_lemniscate.yaml
runs: 100
seed: 5
set:
  clock.mode: realtime
  link.delay_ms: 5.0
random:
  link.loss: {uniform: [0.0, 0.1]}
  link.jitter_ms: {uniform: [0.0, 10.0]}
  link.seed: {seed: true}
  vehicles[0].start.x: {normal: [0.0, 0.05], relative: true}
  vehicles[1].start.x: {normal: [0.0, 0.05], relative: true}
report:
  metric: formation_max_mm
