# Monte Carlo under wind and sensor noise: the paper's mission flown 200 times with a wind
# of random speed and direction and the simulated sensors' noise, each run with its own
# seeds. Needs the mission's environment: block (wind and sensor noise of vehicle_sim);
# until the mission schema has it, `formation campaign --check` says so in one line.
name: monte_carlo_wind
description: >-
  Paper mission in a 0-3 m/s wind from any direction with noisy sensors, distinct seeds.
mission: ../missions/paper_lemniscate.yaml
runs: 200
seed: 9
random:
  environment.wind.speed: {uniform: [0.0, 3.0]}
  environment.wind.direction_deg: {uniform: [0.0, 360.0]}
  environment.seed: {seed: true}
  vehicles[0].start.x: {normal: [0.0, 0.05], relative: true}
  vehicles[1].start.x: {normal: [0.0, 0.05], relative: true}
report:
  metric: formation_max_mm
